"""Per-leaf meshing: a curved synthetic leaf, degenerate leaves, double-siding, cache."""

import dataclasses

import numpy as np
import pytest

from leafnbv.sim.plant import organs
from leafnbv.sim.plant.mesh_cache import mesh_leaf_cached, mesh_plant
from leafnbv.sim.plant.meshing import MeshParams, double_sided, mesh_leaf
from leafnbv.sim.plant.obj import read_obj, write_obj
from leafnbv.sim.plant.cloud import PlantCloud


def curved_leaf(seed=0):
    """A cupped, folded leaflet 8 cm long sampled every ~1 mm, and its true area (m^2)."""
    m = organs.leaflet(0.08, 0.06, fold_deg=15, cup=0.06, bend=-0.08, n_teeth=10, tooth_depth=0.07)
    rng = np.random.default_rng(seed)
    return organs.sample_surface(m, 0.001, rng), organs.mesh_area(m)


def test_the_render_mesh_of_a_curled_leaf_is_chart_sheets_on_its_own_points():
    """The world's mesh of a scanned leaf: sheets on its points, within 10 % of the true area and 2 mm of a
    point, every triangle no bigger than Poisson's cap."""
    pts, area = curved_leaf()
    m = mesh_leaf(pts, MeshParams.render())
    assert m.method == "charts", m.note
    assert m.surface_to_points_p95 < 0.002 and m.points_to_surface_p95 < 0.001
    assert abs(m.area - area) / area < 0.10
    assert 0 < m.n_triangles <= MeshParams().max_triangles


def test_a_leaf_folded_past_a_plane_is_covered_by_later_rounds():
    """A leaflet folded 80 degrees does not project onto one plane: one round leaves a third of its points
    out; the rounds on the patches left over take in all but 1 %."""
    from leafnbv.sim.plant.meshing import chart_sheets, thin

    m = organs.leaflet(0.08, 0.06, fold_deg=80, cup=0.2, bend=-0.5, n_teeth=10, tooth_depth=0.07)
    pts = thin(organs.sample_surface(m, 0.001, np.random.default_rng(0)), 0.001)
    _, one_plane = chart_sheets(pts, max_rounds=1)
    tri, rounds = chart_sheets(pts)
    assert one_plane < 0.8 and rounds >= 0.99
    assert len(np.unique(np.sort(tri, axis=1), axis=0)) == len(tri)  # no triangle laid twice


def test_chart_sheets_that_leave_points_out_fall_back_to_poisson():
    pts, _ = curved_leaf()
    m = mesh_leaf(pts, dataclasses.replace(MeshParams.render(), charts_min_cover=1.01))
    assert m.method == "poisson" and "sheets used" in m.note


def test_curved_leaf_mesh_hugs_points():
    pts, area = curved_leaf()
    m = mesh_leaf(pts)
    assert m.method == "poisson"
    assert m.surface_to_points_p95 < 0.003  # about 2 mm at 1 mm spacing
    assert m.points_to_surface_p95 < 0.002
    assert abs(m.area - area) / area < 0.15
    assert 0 < m.n_triangles <= MeshParams().max_triangles


def test_paper_setting_keeps_the_bubble_rim():
    pts, area = curved_leaf()
    hug, paper = mesh_leaf(pts), mesh_leaf(pts, MeshParams.paper())
    assert paper.surface_to_points_p95 > hug.surface_to_points_p95
    assert paper.area > hug.area


def test_single_point_leaf_is_unmeshable_not_a_crash():
    m = mesh_leaf(np.array([[0.0, 0.0, 0.0]]))
    assert m.method == "none" and m.n_triangles == 0 and "1 distinct point" in m.note
    assert np.isnan(m.surface_to_points_p95)


def test_collinear_leaf_is_unmeshable():
    pts = np.linspace([0, 0, 0], [0.01, 0, 0], 12)
    assert mesh_leaf(pts).method == "none"


def test_small_leaf_falls_back_to_delaunay_sheet():
    rng = np.random.default_rng(1)
    pts = np.c_[rng.random((12, 2)) * 0.01, np.zeros(12)]
    m = mesh_leaf(pts)
    assert m.method == "delaunay" and m.n_triangles > 0
    assert m.points_to_surface_p95 < 1e-6  # the sheet passes through its points


def test_double_sided_reverses_each_triangle():
    tri = np.array([[0, 1, 2], [2, 1, 3]])
    assert double_sided(None, tri).tolist() == [[0, 1, 2], [2, 1, 3], [2, 1, 0], [3, 1, 2]]


def test_obj_round_trip(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.5]])
    f = np.array([[0, 1, 2]])
    rv, rf = read_obj(write_obj(tmp_path / "m.obj", v, f, two_sided=True))
    np.testing.assert_allclose(rv, v)
    assert rf.tolist() == [[0, 1, 2], [2, 1, 0]]


def test_cache_reuses_meshes(tmp_path, monkeypatch):
    pts, _ = curved_leaf(2)
    first = mesh_leaf_cached(pts, cache_dir=tmp_path)
    import leafnbv.sim.plant.mesh_cache as sm

    def fail(*a, **k):
        raise AssertionError("cache miss: mesh_leaf was called again")

    monkeypatch.setattr(sm, "mesh_leaf", fail)
    second = mesh_leaf_cached(pts, cache_dir=tmp_path)
    np.testing.assert_allclose(second.vertices, first.vertices, atol=1e-6)
    assert np.array_equal(second.triangles, first.triangles)
    with pytest.raises(AssertionError, match="cache miss"):
        mesh_leaf_cached(pts, MeshParams(depth=8), cache_dir=tmp_path)


def test_mesh_plant_one_per_leaf(tmp_path):
    a, _ = curved_leaf(3)
    pts = np.vstack([a, [[1.0, 1.0, 1.0]]])
    cls = np.r_[np.ones(len(a), int), 9]
    c = PlantCloud(pts, np.zeros((len(pts), 3)), cls, np.zeros(len(pts), int))
    meshes = mesh_plant(c, cache_dir=tmp_path)
    assert [m.method for m in meshes] == ["poisson", "none"]


@pytest.mark.parametrize("points, why", [
    (np.tile([[0.1, 0.2, 0.3]], (200, 1)), "1 distinct point"),
    (np.array([[0, 0, 0], [0.01, 0, 0]] * 40, float), "2 distinct point"),
    (np.c_[np.linspace(0, 0.05, 200), np.zeros(200), np.zeros(200)], "collinear"),
    (np.random.default_rng(0).random((200, 3)) * [1e-5, 1e-5, 0], "too small to mesh"),
    (np.array([[0, 0, np.nan]] * 50), "not finite"),
], ids=["coincident", "two-points", "collinear", "tiny", "nan"])
def test_degenerate_leaves_are_unmeshable_before_poisson_sees_them(points, why):
    """Regression: Poisson segfaulted (exit 139) on a leaf whose points all coincide."""
    m = mesh_leaf(points)
    assert m.method == "none" and why in m.note and m.n_triangles == 0


def test_render_depth_follows_the_point_spacing():
    """About one Poisson cell per point spacing: denser leaves get deeper octrees, the paper's stays at 9."""
    from leafnbv.sim.plant.meshing import point_spacing, poisson_depth

    m = organs.leaflet(0.08, 0.06, fold_deg=15, cup=0.06, bend=-0.08, n_teeth=10, tooth_depth=0.07)
    depths = []
    for spacing in (0.004, 0.002, 0.001, 0.0005):
        pts = organs.sample_surface(m, spacing, np.random.default_rng(0))
        assert abs(point_spacing(pts) - spacing) < 0.35 * spacing
        depths.append(poisson_depth(pts))
    assert depths == sorted(depths) and depths[0] < depths[-1] and depths[-1] <= 10
    assert MeshParams.render().depth is None and MeshParams.paper().depth == 9


@pytest.mark.slow
def test_leaves_are_meshed_in_parallel_into_the_same_cache(tmp_path):
    from leafnbv.sim.plant.mesh_cache import mesh_leaves

    leaves = [curved_leaf(s)[0] for s in range(5)]
    # the pool serves Poisson only; depth 6 is enough to tell two pools' meshes apart (depth 9 took 4x longer)
    poisson = dataclasses.replace(MeshParams.render(), method="poisson", depth=6)
    par = mesh_leaves(leaves, poisson, tmp_path / "a", workers=2)
    one = mesh_leaves(leaves, poisson, tmp_path / "b", workers=1)
    for x, y in zip(par, one):
        assert x.method == y.method == "poisson" and np.array_equal(x.triangles, y.triangles)
        np.testing.assert_allclose(x.vertices, y.vertices, atol=1e-6)


@pytest.mark.parametrize("cut", [0, 10, -8])
def test_a_damaged_cache_entry_is_discarded_with_a_warning_and_rebuilt(tmp_path, cut):
    """Regression (issue 22, item 10): a truncated entry gave BadZipFile on every rerun."""
    from leafnbv.cachefile import CacheWarning

    pts, _ = curved_leaf(2)
    shallow = MeshParams(depth=6)  # the entry's damage is the case, not the surface (depth 9 took 3 s a mesh)
    first = mesh_leaf_cached(pts, shallow, cache_dir=tmp_path)
    (entry,) = (tmp_path / "meshes").glob("*.npz")
    entry.write_bytes(entry.read_bytes()[:cut])
    with pytest.warns(CacheWarning, match=r"damaged cache entry .*\.npz.*discarded"):
        again = mesh_leaf_cached(pts, shallow, cache_dir=tmp_path)
    assert np.array_equal(again.triangles, first.triangles)
    with np.load(entry) as z:  # rewritten whole
        assert np.array_equal(z["triangles"], first.triangles)
