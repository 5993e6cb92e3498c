"""Evaluation metrics: F1 on hand-made clouds, surface metrics on flat sheets, plant summaries, tours."""

import json
import math

import numpy as np
import pytest

from leafnbv.scenarios.evaluation.metrics import (
    F1Result,
    MetricsInputError,
    compare_meshes,
    f1_score,
    f1_sensitivity,
    leaf_surface_metrics,
    plant_surface_metrics,
    sample_surface_with_faces,
    tour_summary,
)
from leafnbv.sim.plant.meshing import MeshParams

SIDE = 0.04  # 4 cm sheets sampled every 1 mm keep Poisson at about a second
PAPER = MeshParams.paper()


def sheet(side=SIDE, step=0.001, start=0.0):
    """(n*n, 3) metres: a flat square sheet in z = 0 sampled on a grid."""
    g = np.arange(start, side + 1e-9, step)
    x, y = np.meshgrid(g, g)
    return np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One mesh cache for the module: the ground-truth sheet is meshed once."""
    return tmp_path_factory.mktemp("metrics-cache")


# ------------------------------------------------------------------------ F1
# G: four points 1 cm apart on the x axis; R: three points at known distances.
G4 = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.03, 0, 0]])
R3 = np.array([[0.001, 0, 0],    # 1.0 mm from G0
               [0.0115, 0, 0],   # 1.5 mm from G1
               [0.025, 0, 0]])   # 5.0 mm from G2 and G3


def test_f1_hand_computed():
    # precision: R0, R1 within 2 mm -> 2/3; recall: G0, G1 within 2 mm of R, G2, G3 5 mm away -> 2/4
    r = f1_score(R3, G4, tolerance=0.002)
    assert r.precision == pytest.approx(2 / 3, abs=1e-15)
    assert r.recall == pytest.approx(0.5, abs=1e-15)
    assert r.f1 == pytest.approx(4 / 7, abs=1e-15)  # 2 * (2/3 * 1/2) / (2/3 + 1/2)
    assert (r.tolerance, r.n_reconstruction, r.n_reference) == (0.002, 3, 4)


def test_f1_is_not_symmetric_in_its_arguments():
    r = f1_score(G4, R3, tolerance=0.002)
    assert (r.precision, r.recall) == pytest.approx((0.5, 2 / 3))


def test_f1_counts_only_distances_strictly_below_the_tolerance():
    d = 2.0 ** -9  # 1.953125 mm, exact in binary, so the distance equals d exactly
    g = np.zeros((1, 3))
    r = np.array([[d, 0.0, 0.0]])
    at = f1_score(r, g, tolerance=d)
    assert (at.precision, at.recall, at.f1) == (0.0, 0.0, 0.0)
    above = f1_score(r, g, tolerance=np.nextafter(d, 1.0))
    assert (above.precision, above.recall, above.f1) == (1.0, 1.0, 1.0)


def test_f1_empty_reconstruction_scores_zero():
    r = f1_score(np.zeros((0, 3)), G4)
    assert r == F1Result(0.0, 0.0, 0.0, 0.002, 0, 4)


def test_f1_empty_reference_raises():
    with pytest.raises(ValueError, match="reference"):
        f1_score(R3, np.zeros((0, 3)))


def test_f1_bad_shape_and_tolerance_raise():
    with pytest.raises(MetricsInputError, match=r"\(N, 3\)"):
        f1_score(R3[:, :2], G4)
    with pytest.raises(MetricsInputError, match="tolerance"):
        f1_score(R3, G4, tolerance=0.0)


def test_f1_sensitivity_per_tolerance():
    res = f1_sensitivity(R3, G4, tolerances=(0.0005, 0.002, 0.006))
    assert list(res) == [0.0005, 0.002, 0.006]
    assert res[0.0005].f1 == 0.0          # nothing within 0.5 mm
    assert res[0.002].f1 == pytest.approx(4 / 7)
    assert (res[0.006].precision, res[0.006].recall, res[0.006].f1) == (1.0, 1.0, 1.0)


# ------------------------------------------------------------ sampling
def test_f1_asked_again_after_a_cloud_changed_in_place_scores_the_new_cloud():
    """The nearest distances are kept for clouds asked again; an array edited in place is a new cloud."""
    rng = np.random.default_rng(3)
    g = rng.random((400, 3)) * 0.1
    r = g[:200] + [0.0015, 0.0, 0.0]  # each within 1.5 mm of its own point of g
    first = f1_sensitivity(r, g, (0.001, 0.002))
    assert first == f1_sensitivity(r, g, (0.001, 0.002))  # asked again: the same
    assert first[0.002].precision == 1.0
    r += 0.5  # the same array object, now far from g
    moved = f1_sensitivity(r, g, (0.001, 0.002))
    assert moved[0.002].precision == 0.0 and moved[0.002].recall == 0.0
    r -= 0.5
    again = f1_sensitivity(r, g, (0.001, 0.002))
    assert again[0.002].precision == pytest.approx(1.0)


def test_sampler_points_lie_on_their_triangle_and_follow_area():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [3, 0, 1], [0, 1, 1]])
    tri = np.array([[0, 1, 2], [3, 4, 5]])  # areas 0.5 (z = 0) and 1.5 (z = 1)
    pts, faces = sample_surface_with_faces(v, tri, 20000, np.random.default_rng(3))
    assert pts.shape == (20000, 3) and faces.shape == (20000,)
    assert np.all(pts[faces == 0, 2] == 0.0) and np.allclose(pts[faces == 1, 2], 1.0)
    lo = pts[faces == 0]
    assert lo[:, :2].min() >= 0 and (lo[:, 0] + lo[:, 1]).max() <= 1 + 1e-12
    hi = pts[faces == 1]
    assert (hi[:, 0] / 3 + hi[:, 1]).max() <= 1 + 1e-12
    assert np.mean(faces == 1) == pytest.approx(0.75, abs=0.015)
    again, _ = sample_surface_with_faces(v, tri, 20000, np.random.default_rng(3))
    assert np.array_equal(pts, again)


# ------------------------------------------------------------ mesh vs mesh
L = 0.04
SQUARE_TRI = np.array([[0, 1, 2], [0, 2, 3]])


def square(z_at_x1=0.0, z=0.0):
    """A 4 cm square in the xy plane at height z, raised linearly to z + z_at_x1 at x = L."""
    return np.array([[0, 0, z], [L, 0, z + z_at_x1], [L, L, z + z_at_x1], [0, L, z]], float)


def test_compare_parallel_squares_exact():
    c = compare_meshes(square(z=0.005), SQUARE_TRI, square(), SQUARE_TRI)
    assert c.hausdorff == pytest.approx(0.005, abs=1e-6)
    assert c.rms == pytest.approx(0.005, abs=1e-6)
    assert c.normal_consistency == pytest.approx(1.0, abs=1e-12)
    assert c.area_recon == pytest.approx(L * L) and c.area_rel_error_pct == pytest.approx(0, abs=1e-9)


def test_compare_ignores_winding():
    c = compare_meshes(square(), SQUARE_TRI[:, ::-1], square(), SQUARE_TRI)
    assert c.normal_consistency == pytest.approx(1.0, abs=1e-12)
    assert c.hausdorff < 1e-6


def test_compare_nc_pairs_each_sample_with_its_nearest_gt_normal():
    # GT: the flat square plus a far vertical square of equal area; the recon is the flat square only
    wall = np.array([[10 * L, 0, 0], [10 * L, L, 0], [10 * L, L, L], [10 * L, 0, L]], float)
    gt_v = np.vstack([square(), wall])
    gt_t = np.vstack([SQUARE_TRI, SQUARE_TRI + 4])
    c = compare_meshes(square(), SQUARE_TRI, gt_v, gt_t)
    assert c.normal_consistency == pytest.approx(1.0, abs=1e-12)  # any other GT normal would pull it to ~0.5
    assert c.area_rel_error_pct == pytest.approx(50.0)
    assert c.hausdorff == pytest.approx(np.linalg.norm([9 * L, 0, L]), rel=0.01)  # far top edge of the wall


def test_compare_ramp_rms_is_root_mean_square():
    # recon rises from 0 to h across the square: forward distances h*U, backward h*U/sqrt(1+s^2), U ~ uniform
    h = 0.004
    s2 = (h / L) ** 2
    c = compare_meshes(square(z_at_x1=h), SQUARE_TRI, square(), SQUARE_TRI, n_samples=40000)
    assert c.hausdorff == pytest.approx(h, rel=1e-3)
    assert c.rms == pytest.approx(h * np.sqrt((1 + 1 / (1 + s2)) / 6), rel=0.01)  # a mean would give ~h/2
    assert c.normal_consistency == pytest.approx(1 / np.sqrt(1 + s2), abs=1e-9)
    assert c.area_rel_error_pct == pytest.approx((np.sqrt(1 + s2) - 1) * 100, rel=1e-6)


def test_compare_half_square_area_and_hausdorff():
    half = np.array([[0, 0, 0], [L / 2, 0, 0], [L / 2, L, 0], [0, L, 0]], float)
    c = compare_meshes(half, SQUARE_TRI, square(), SQUARE_TRI)
    assert c.area_rel_error_pct == pytest.approx(50.0)
    assert c.hausdorff == pytest.approx(L / 2, rel=0.01)  # backward: the far edge of the GT square


# ------------------------------------------------------------ leaf surfaces
def test_identical_sheet_has_zero_distance(cache):
    gt = sheet()
    r = leaf_surface_metrics(gt, gt, PAPER, cache_dir=cache)
    assert r.status == "ok" and r.method_recon == r.method_gt == "poisson"
    assert r.hausdorff < 1e-5 and r.rms < 1e-6
    assert r.normal_consistency > 0.999
    assert r.area_rel_error_pct < 1e-3
    assert r.area_gt == pytest.approx(SIDE ** 2, rel=0.05)


def test_same_sheet_sampled_differently(cache):
    recon = sheet(SIDE - 0.0005, start=0.0005)  # the same surface, grid shifted by half a step
    r = leaf_surface_metrics(recon, sheet(), PAPER, cache_dir=cache)
    assert r.status == "ok"
    assert r.hausdorff < 0.0025
    assert r.rms < 0.0005
    assert r.normal_consistency > 0.95
    assert r.area_rel_error_pct < 10


def test_sheet_shifted_along_its_normal(cache):
    r = leaf_surface_metrics(sheet() + [0, 0, 0.005], sheet(), PAPER, cache_dir=cache)
    assert r.hausdorff == pytest.approx(0.005, abs=0.0015)
    assert r.rms == pytest.approx(0.005, abs=0.0015)
    assert r.normal_consistency > 0.95
    assert r.area_rel_error_pct < 10


def test_half_sheet(cache):
    # the trimmed setting: the paper's untrimmed Poisson extrapolates a half sheet to nearly the full square
    trimmed = MeshParams(max_triangles=None)
    gt = sheet()
    r = leaf_surface_metrics(gt[gt[:, 0] <= SIDE / 2], gt, trimmed, cache_dir=cache)
    assert r.status == "ok"
    assert r.area_rel_error_pct == pytest.approx(50, abs=10)
    assert r.hausdorff == pytest.approx(SIDE / 2, rel=0.2)
    assert r.area_recon < r.area_gt


def test_normal_consistency_of_a_tilted_sheet(cache):
    a = np.radians(60)  # |cos 60 deg| = 0.5 between the two sheets' normals
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    centre = np.array([0, SIDE / 2, 0])
    r = leaf_surface_metrics((sheet() - centre) @ rot.T + centre, sheet(), PAPER, cache_dir=cache)
    assert r.normal_consistency == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_reconstruction_is_unmeshable_not_a_crash(cache, n):
    gt = sheet()
    r = leaf_surface_metrics(gt[:n], gt, PAPER, cache_dir=cache)
    assert r.status == "unmeshable_recon" and r.method_recon == "none"
    for x in (r.hausdorff, r.normal_consistency, r.rms, r.area_rel_error_pct, r.area_recon):
        assert math.isnan(x)
    assert r.area_gt == pytest.approx(SIDE ** 2, rel=0.05)
    assert r.n_points_recon == n
    assert r.to_dict()["hausdorff"] is None


def test_unmeshable_ground_truth(cache):
    line = np.linspace([0, 0, 0], [0.01, 0, 0], 12)  # collinear: no surface
    r = leaf_surface_metrics(line, line, PAPER, cache_dir=cache)
    assert r.status == "unmeshable_gt" and math.isnan(r.hausdorff) and math.isnan(r.area_gt)


def test_surface_metrics_are_seeded(cache):
    recon = sheet(SIDE - 0.0005, start=0.0005)
    a = leaf_surface_metrics(recon, sheet(), PAPER, n_samples=2000, seed=7, cache_dir=cache)
    b = leaf_surface_metrics(recon, sheet(), PAPER, n_samples=2000, seed=7, cache_dir=cache)
    c = leaf_surface_metrics(recon, sheet(), PAPER, n_samples=2000, seed=8, cache_dir=cache)
    assert a == b and a.hausdorff != c.hausdorff


# ------------------------------------------------------------ plants
def test_plant_counts_an_unmeshable_leaf(cache):
    leaf0 = sheet(0.02)                       # fully observed
    leaf2 = sheet(0.02) + [0.1, 0, 0]         # one observed point
    stem = np.array([[0.05, 0.05, 0.0], [0.05, 0.05, 0.01]])
    points = np.vstack([leaf0, stem, leaf2])
    leaf_index = np.r_[np.zeros(len(leaf0), int), [-1, -1], np.full(len(leaf2), 2)]
    observed = np.zeros(len(points), bool)
    observed[: len(leaf0)] = True
    observed[len(leaf0) + 2] = True
    s = plant_surface_metrics(points, leaf_index, observed, PAPER, n_samples=5000, cache_dir=cache)
    assert s.leaf_ids == (0, 2)
    assert (s.n_leaves, s.n_ok, s.n_unmeshable, s.n_unmeshable_recon, s.n_unmeshable_gt) == (2, 1, 1, 1, 0)
    assert [x.status for x in s.leaves] == ["ok", "unmeshable_recon"]
    ok = s.leaves[0]
    assert s.mean_hausdorff == ok.hausdorff < 1e-5   # the mean is over the ok leaf only, not NaN
    assert s.mean_normal_consistency == ok.normal_consistency
    assert s.mean_rms == ok.rms and s.mean_area_rel_error_pct == ok.area_rel_error_pct
    d = json.loads(json.dumps(s.to_dict(), allow_nan=False))
    assert d["n_unmeshable"] == 1 and d["leaves"][1]["leaf"] == 2 and d["leaves"][1]["hausdorff"] is None


def test_plant_with_no_ok_leaf_has_none_means(cache):
    pts = sheet(0.005)
    s = plant_surface_metrics(pts, np.zeros(len(pts), int), np.zeros(len(pts), bool), PAPER, cache_dir=cache)
    assert (s.n_leaves, s.n_ok, s.n_unmeshable) == (1, 0, 1)
    assert math.isnan(s.mean_hausdorff) and s.to_dict()["mean_hausdorff"] is None


def test_plant_rejects_mismatched_labels():
    with pytest.raises(MetricsInputError, match="leaf_index"):
        plant_surface_metrics(np.zeros((3, 3)), np.zeros(2, int), np.zeros(3, bool))


# ------------------------------------------------------------ tours
def test_tour_summary():
    d = tour_summary((0, 4, 2), 7.5, 10.0)
    assert d == {"views": 3, "sequence": [0, 4, 2], "tour_length_m": 7.5, "budget_m": 10.0, "budget_used": 0.75}
    with pytest.raises(MetricsInputError, match="budget"):
        tour_summary((0,), 1.0, 0.0)
