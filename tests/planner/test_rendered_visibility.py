"""RenderedVisibility against a fake renderer: a wall at a known depth hides what is behind it."""

import numpy as np

from leafnbv.planner.views import View, look_at_rotation, matrix_to_quat
from leafnbv.planner.visibility import RenderedVisibility, project_visible


class Frame:
    def __init__(self, depth, cam_to_world, f=100.0):
        self.depth, self.cam_to_world = depth, cam_to_world
        self.fx = self.fy = f
        self.cx, self.cy = depth.shape[1] / 2, depth.shape[0] / 2


class WallRenderer:
    """Camera at the origin looking along +x; a wall at x = 0.3 fills the left half of the image."""

    key = "wall"

    def __init__(self):
        self.calls = 0

    def render_view(self, view):
        self.calls += 1
        depth = np.full((60, 80), np.nan)
        depth[:, :40] = 0.3
        return Frame(depth, view.cam_to_world())


def origin_view():
    r = look_at_rotation(np.zeros(3), np.array([1.0, 0, 0]))
    return View(0, np.zeros(3), matrix_to_quat(r), 0.0, 0, 0)


def test_points_on_the_wall_visible_behind_or_outside_not():
    v = origin_view()
    # camera right is world -y: the left half of the image is world +y
    pts = np.array([
        [0.3, 0.05, 0.0],    # on the wall, left half: visible
        [0.302, 0.05, 0.01],  # 2 mm behind: within tolerance
        [0.4, 0.05, 0.0],    # behind the wall: hidden
        [0.3, -0.05, 0.0],   # right half: nothing rendered there
        [-0.3, 0.05, 0.0],   # behind the camera
        [0.3, 2.0, 0.0],     # outside the image
    ])
    vis = RenderedVisibility(pts, WallRenderer(), tolerance=0.004, cache_dir=False)
    assert vis.visible(v).tolist() == [0, 1]
    frame = WallRenderer().render_view(v)
    assert project_visible(pts, frame, 0.001).tolist() == [0]


def test_cache_renders_once(tmp_path):
    r = WallRenderer()
    pts = np.array([[0.3, 0.05, 0.0]])
    a = RenderedVisibility(pts, r, cache_dir=tmp_path)
    a.visible(origin_view())
    a.visible(origin_view())
    assert r.calls == 1
    RenderedVisibility(pts, r, cache_dir=tmp_path).visible(origin_view())
    assert r.calls == 1  # from disk
