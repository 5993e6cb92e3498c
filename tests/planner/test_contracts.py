"""Contract tests: every implementation of a swappable part keeps the Protocol's promises."""

import numpy as np
import pytest

from leafnbv.planner.gains import CentroidGain, CountGain
from leafnbv.planner.state import ObservationState
from leafnbv.planner.views import View, look_at_rotation, matrix_to_quat
from leafnbv.planner.visibility import HPRVisibility, RenderedVisibility


class PlaneRenderer:
    """A wall at x = 0.3 in front of a camera at the origin looking along +x."""

    key = "plane"

    def render_view(self, view):
        class F:
            pass

        f = F()
        f.depth = np.full((40, 60), 0.3)
        f.cam_to_world, f.fx, f.fy, f.cx, f.cy = view.cam_to_world(), 50.0, 50.0, 30.0, 20.0
        return f


def cloud(n=800, seed=0):
    rng = np.random.default_rng(seed)
    return np.c_[np.full(n, 0.3) + rng.normal(0, 0.001, n), rng.uniform(-0.2, 0.2, n), rng.uniform(-0.15, 0.15, n)]


def view():
    return View(0, np.zeros(3), matrix_to_quat(look_at_rotation(np.zeros(3), np.array([1.0, 0, 0]))), 0.0, 0, 0)


@pytest.mark.parametrize("make", [lambda p: HPRVisibility(p, cache_dir=False),
                                  lambda p: RenderedVisibility(p, PlaneRenderer(), cache_dir=False)],
                         ids=["hpr", "rendered"])
def test_visibility_models_return_sorted_unique_indices_in_range(make):
    pts = cloud()
    idx = make(pts).visible(view())
    assert idx.dtype == np.int64 and idx.ndim == 1
    assert np.all(np.diff(idx) > 0) and (len(idx) == 0 or (idx[0] >= 0 and idx[-1] < len(pts)))
    assert len(idx) > 0.3 * len(pts)  # a wall facing the camera is mostly visible to both


@pytest.mark.parametrize("gain", [CountGain(), CentroidGain()], ids=["count", "cig"])
def test_gains_are_non_negative_zero_on_nothing_and_monotone_in_the_set(gain):
    rng = np.random.default_rng(1)
    pts = rng.random((200, 3))
    leaf = rng.integers(-1, 4, 200)
    state = ObservationState.empty(pts, leaf).add(np.arange(0, 50))
    assert gain.score(np.zeros(0, np.int64), state) == 0.0
    small, big = np.arange(50, 90), np.arange(50, 150)
    assert 0.0 <= gain.score(small, state) <= gain.score(big, state)
