"""HPR visibility: a sphere seen from outside, frustum culling, caching, Qhull guards."""

import numpy as np
import pytest

import leafnbv.planner.visibility as pv
from leafnbv.planner.hpr import VisibilityError, hpr_visible
from leafnbv.planner.views import View, look_at_rotation, matrix_to_quat
from leafnbv.planner.visibility import Frustum, HPRVisibility


def sphere(n=4000, r=0.05, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return r * v / np.linalg.norm(v, axis=1, keepdims=True)


def view_at(pos, target=(0, 0, 0)):
    pos = np.asarray(pos, float)
    return View(0, pos, matrix_to_quat(look_at_rotation(pos, np.asarray(target, float))), 0.0, 0, 0)


def test_sphere_near_side_is_visible():
    pts = sphere()
    cam = np.array([0.3, 0, 0])
    idx = hpr_visible(pts, cam)
    facing = (pts @ (cam / 0.3)) / 0.05  # cos of angle between normal and direction to camera
    assert np.all(facing[idx] > -0.05)  # nothing from the far side
    # the visible cap from 0.3 m: cos > r/d = 1/6; HPR finds most of it
    cap = facing > 1 / 6
    assert np.mean(np.isin(np.flatnonzero(cap), idx)) > 0.9


def test_frustum_culling_is_a_subset_and_respects_range():
    pts = np.vstack([sphere(), sphere() + [0.0, 0.0, 1.0]])  # a second sphere far above the first
    v = view_at([0.3, 0, 0])
    full = HPRVisibility(pts, cache_dir=False).visible(v)
    culled = HPRVisibility(pts, frustum=Frustum(far=0.5), cache_dir=False).visible(v)
    assert set(culled) <= set(np.arange(len(pts)))
    assert np.all(culled < 4000)  # the far sphere is out of range
    assert len(culled) <= len(full)
    inside = Frustum(far=0.5).contains(pts, v)
    assert inside[:4000].mean() > 0.4 and not inside[4000:].any()


def test_disk_cache_is_reused(tmp_path, monkeypatch):
    pts = sphere(500)
    v = view_at([0.2, 0.1, 0.05])
    first = HPRVisibility(pts, cache_dir=tmp_path).visible(v)

    def fail(*a, **k):
        raise AssertionError("recomputed despite the cache")

    monkeypatch.setattr(pv, "hpr_visible", fail)
    again = HPRVisibility(pts, cache_dir=tmp_path).visible(v)
    assert np.array_equal(first, again)
    with pytest.raises(AssertionError):
        HPRVisibility(pts, radius=5.0, cache_dir=tmp_path).visible(v)  # other parameters: other key


def test_qhull_guards():
    assert hpr_visible(np.zeros((0, 3)), np.ones(3)).size == 0
    assert hpr_visible(np.eye(3), np.array([5.0, 5, 5])).tolist() == [0, 1, 2]
    flat = np.c_[np.random.default_rng(0).random((50, 2)), np.zeros(50)]
    with pytest.raises(VisibilityError, match="coplanar"):
        hpr_visible(flat, np.array([0.5, 0.5, 0.0]))
    with pytest.raises(VisibilityError, match="radius"):
        hpr_visible(sphere(10), np.ones(3), radius=0)


def test_hpr_of_many_views_on_threads_is_the_same_as_one_by_one():
    """visible_all spreads HPR over threads; every view's set must equal the serial one, in order."""
    from leafnbv.planner.views import quarter_cylinder
    from leafnbv.planner.visibility import HPRVisibility

    rng = np.random.default_rng(3)
    pts = rng.normal(0, 0.05, size=(3000, 3)) + [0, 0, 0.2]
    cands = quarter_cylinder(pts.min(0), pts.max(0))
    serial = [HPRVisibility(pts, cache_dir=False).visible(v) for v in cands.views]
    threaded = HPRVisibility(pts, cache_dir=False).visible_all(cands.views, workers=3)
    assert len(threaded) == len(serial) == len(cands)
    assert all(np.array_equal(a, b) for a, b in zip(serial, threaded))
    assert len({len(a) for a in serial}) > 1  # views differ: an order mix-up would show


@pytest.mark.parametrize("cut", [0, 10, -8])
def test_a_damaged_disk_cache_entry_is_discarded_with_a_warning_and_rebuilt(tmp_path, cut):
    """Regression (issue 22, item 10): an empty entry raised EOFError on every rerun."""
    from leafnbv.cachefile import CacheWarning

    pts = sphere(500)
    v = view_at([0.2, 0.1, 0.05])
    first = HPRVisibility(pts, cache_dir=tmp_path).visible(v)
    (entry,) = tmp_path.glob("*.npy")
    entry.write_bytes(entry.read_bytes()[:cut])
    with pytest.warns(CacheWarning, match="damaged cache entry"):
        again = HPRVisibility(pts, cache_dir=tmp_path).visible(v)
    assert np.array_equal(first, again) and np.array_equal(np.load(entry), first)
