"""Evaluation metrics of the paper (section "Evaluation Metrics"), as pure functions.

* Leaf point-cloud coverage: precision, recall and F1 of a reconstruction R
  against a reference G at a distance tolerance d (Knapitsch et al. 2017),
  with the paper's strict test ``distance < d``.
* Leaf surface quality: both the reconstructed and the ground-truth leaf are
  Poisson-meshed (:func:`sim.meshing.mesh_leaf_cached`, the paper's setting by
  default), then compared by Hausdorff distance (HD), normal consistency (NC),
  RMS of the surface-to-surface distances and relative area error (RE).
  A leaf that cannot be meshed is reported with a status and NaN metrics,
  never dropped and never a crash.
* A tour summary (views, length, budget use) as plain values.

Everything is metres and the world frame (ENU, z up) inside.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.errors import LeafnbvError
from leafnbv.scenarios.evaluation.nearest import both_ways
from leafnbv.sim.plant.mesh_cache import mesh_leaf_cached
from leafnbv.sim.plant.meshing import MeshParams, points_to_mesh_distance
from leafnbv.sim.plant.organs import sample_triangles

#: Tolerances of the F1 sensitivity study, metres.
DEFAULT_TOLERANCES = (0.001, 0.002, 0.005)
NAN = float("nan")


class MetricsInputError(LeafnbvError, ValueError):
    """A metric was given input it cannot evaluate (wrong shape, empty reference, ...)."""


def check_points(points, name: str) -> np.ndarray:
    """``points`` as a (N, 3) float64 array of finite values; raises :class:`MetricsInputError` otherwise."""
    a = np.asarray(points, dtype=np.float64)
    if a.size == 0:
        return a.reshape(0, 3)
    if a.ndim != 2 or a.shape[1] != 3:
        raise MetricsInputError(f"{name}: expected shape (N, 3) in metres, got {a.shape}")
    if not np.isfinite(a).all():
        raise MetricsInputError(f"{name}: contains NaN or infinite coordinates; remove them first")
    return a


# ------------------------------------------------------------------------ F1
@dataclass(frozen=True)
class F1Result:
    """Coverage of a reconstruction R against a reference G at one tolerance."""

    precision: float
    """Fraction of R points closer than ``tolerance`` to G, in [0, 1]."""
    recall: float
    """Fraction of G points closer than ``tolerance`` to R, in [0, 1]."""
    f1: float
    """Harmonic mean of precision and recall, in [0, 1] (0 when both are 0)."""
    tolerance: float
    """Distance tolerance d, metres."""
    n_reconstruction: int
    """|R|."""
    n_reference: int
    """|G|."""


def f1_score(reconstruction, reference, tolerance: float = 0.002) -> F1Result:
    """Precision, recall and F1 of ``reconstruction`` against ``reference``.

    Args:
        reconstruction: (R, 3) float64, metres, world. May be empty (all scores 0).
        reference: (G, 3) float64, metres, world. Must not be empty.
        tolerance: d, metres, > 0. A point counts when its nearest-neighbour
            distance is strictly less than d (the paper's ``1(d_r < d)``).

    Raises:
        MetricsInputError (a ValueError): empty reference, bad shape or tolerance.
    """
    return f1_sensitivity(reconstruction, reference, (tolerance,))[float(tolerance)]


def f1_sensitivity(reconstruction, reference, tolerances=DEFAULT_TOLERANCES) -> dict[float, F1Result]:
    """:func:`f1_score` at each tolerance (metres), keyed by the tolerance as given.

    Nearest-neighbour distances are computed once and thresholded per tolerance.
    """
    r = check_points(reconstruction, "reconstruction")
    g = check_points(reference, "reference")
    if len(g) == 0:
        raise MetricsInputError("reference: ground-truth cloud G is empty; F1 is undefined without reference points")
    for tolerance in tolerances:
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise MetricsInputError(f"tolerance: must be a positive distance in metres, got {tolerance!r}")
    if len(r) == 0:
        return {float(t): F1Result(0.0, 0.0, 0.0, float(t), 0, len(g)) for t in tolerances}
    d_r, d_g = both_ways(r, g)
    out = {}
    for t in tolerances:
        p = float(np.count_nonzero(d_r < t)) / len(r)
        q = float(np.count_nonzero(d_g < t)) / len(g)
        f = 2.0 * p * q / (p + q) if p + q > 0 else 0.0
        out[float(t)] = F1Result(p, q, f, float(t), len(r), len(g))
    return out


# ------------------------------------------------------- surface sampling
def triangle_areas_normals(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Areas (T,) m^2 and unit normals (T, 3) of a mesh's triangles (zero vector for degenerate ones).

    ``vertices`` (V, 3) float64 metres; ``triangles`` (T, 3) int vertex indices.
    """
    p = np.asarray(vertices, np.float64)[np.asarray(triangles, np.int64)]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    norm = np.linalg.norm(c, axis=1)
    normals = np.divide(c, norm[:, None], out=np.zeros_like(c), where=norm[:, None] > 0)
    return 0.5 * norm, normals


def sample_surface_with_faces(vertices: np.ndarray, triangles: np.ndarray, n: int,
                              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points spread uniformly by area on a mesh, and the triangle each lies on.

    Args:
        vertices: (V, 3) float64, metres, world.
        triangles: (T, 3) int vertex indices; total area must be > 0.
        n: number of samples.
        rng: the seeded generator every draw comes from.

    Returns:
        points (n, 3) float64 metres, world; faces (n,) int64 indices into ``triangles``.
    """
    try:
        return sample_triangles(vertices, triangles, n, rng)
    except ValueError as exc:
        raise MetricsInputError(str(exc)) from None


# ---------------------------------------------------------- leaf surfaces
@dataclass(frozen=True)
class SurfaceComparison:
    """HD, NC, RMS and area error between two meshes (see :func:`compare_meshes`)."""

    hausdorff: float
    """Metres."""
    normal_consistency: float
    """In [0, 1]."""
    rms: float
    """Metres."""
    area_recon: float
    """m^2."""
    area_gt: float
    """m^2."""
    area_rel_error_pct: float


def compare_meshes(vertices_recon: np.ndarray, triangles_recon: np.ndarray, vertices_gt: np.ndarray,
                   triangles_gt: np.ndarray, n_samples: int = 20000,
                   seed: int | tuple[int, ...] = 0) -> SurfaceComparison:
    """Compare a reconstructed mesh with a ground-truth mesh by area-uniform samples.

    Args:
        vertices_recon, vertices_gt: (V, 3) float64, metres, world.
        triangles_recon, triangles_gt: (T, 3) int vertex indices; each mesh must have area > 0.
        n_samples: samples drawn on each mesh.
        seed: seeds the two sample generators (``np.random.SeedSequence(seed).spawn(2)``).

    HD = max(forward, backward), forward = max over recon samples of the
    distance to the GT mesh (:func:`sim.meshing.points_to_mesh_distance`),
    backward likewise; RMS pools the distances of both directions.  NC: each
    recon sample takes the unit normal of the triangle it lies on, dotted with
    the normal of the triangle of its nearest GT sample, absolute value
    (winding is arbitrary), averaged over the recon samples.
    """
    rng_r, rng_g = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    s_r, f_r = sample_surface_with_faces(vertices_recon, triangles_recon, n_samples, rng_r)
    s_g, f_g = sample_surface_with_faces(vertices_gt, triangles_gt, n_samples, rng_g)
    d_fwd = points_to_mesh_distance(s_r, np.asarray(vertices_gt, np.float64), np.asarray(triangles_gt, np.int64))
    d_bwd = points_to_mesh_distance(s_g, np.asarray(vertices_recon, np.float64), np.asarray(triangles_recon, np.int64))
    hd = float(max(d_fwd.max(), d_bwd.max()))
    rms = float(np.sqrt(np.mean(np.concatenate([d_fwd, d_bwd]) ** 2)))
    a_r, n_r = triangle_areas_normals(vertices_recon, triangles_recon)
    a_g, n_g = triangle_areas_normals(vertices_gt, triangles_gt)
    nearest = cKDTree(s_g).query(s_r, k=1)[1]
    nc = float(np.mean(np.abs(np.einsum("ij,ij->i", n_r[f_r], n_g[f_g[nearest]]))))
    area_r, area_g = float(a_r.sum()), float(a_g.sum())
    return SurfaceComparison(hd, nc, rms, area_r, area_g, abs(area_r - area_g) / area_g * 100.0)


@dataclass(frozen=True)
class LeafSurfaceResult:
    """Surface quality of one reconstructed leaf against its ground truth.

    Distance metrics are NaN unless ``status == "ok"``.
    """

    status: str
    """"ok", "unmeshable_recon" or "unmeshable_gt" (the ground truth is checked first)."""
    hausdorff: float
    """Symmetric Hausdorff distance between the two meshes, metres."""
    normal_consistency: float
    """Mean |n_s . n_t| over samples of the reconstructed mesh, in [0, 1]."""
    rms: float
    """Root mean square of the sample-to-mesh distances of both directions, metres."""
    area_recon: float
    """One-sided area of the reconstructed mesh, m^2 (NaN if unmeshable)."""
    area_gt: float
    """One-sided area of the ground-truth mesh, m^2 (NaN if unmeshable)."""
    area_rel_error_pct: float
    """|A_R - A_G| / A_G x 100."""
    n_points_recon: int
    """Reconstructed points the recon mesh was built from."""
    n_points_gt: int
    """Ground-truth points the GT mesh was built from."""
    method_recon: str
    """Meshing method of the reconstruction: "poisson", "delaunay" or "none"."""
    method_gt: str
    """Meshing method of the ground truth."""

    def to_dict(self) -> dict:
        """Plain JSON-able values (NaN -> None)."""
        return {k: _plain(v) for k, v in asdict(self).items()}


def _plain(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _meshable(mesh) -> bool:
    return mesh.method != "none" and len(mesh.triangles) > 0 and mesh.area > 0


def leaf_surface_metrics(recon_points, gt_points, params: MeshParams = MeshParams.paper(), n_samples: int = 20000,
                         seed: int | tuple[int, ...] = 0, cache_dir: Path | None = None) -> LeafSurfaceResult:
    """Mesh both leaves and compare the surfaces (paper's HD, NC, RMS and RE).

    Args:
        recon_points: (R, 3) float64, metres, world: observed points of the leaf (may be empty).
        gt_points: (G, 3) float64, metres, world: all points of the leaf.
        params: meshing of both clouds (default: the paper's Poisson, depth 9, 5 % density filter).
        n_samples: area-uniform samples drawn on each mesh.
        seed: seeds the two sample generators (``np.random.SeedSequence(seed).spawn(2)``).
        cache_dir: mesh cache folder (None = the default cache).

    The meshes are compared by :func:`compare_meshes`.  Never raises on a
    small leaf: fewer than 3 points, collinear points or a mesh without area
    gives an "unmeshable_*" status with NaN metrics.
    """
    r = check_points(recon_points, "recon_points")
    g = check_points(gt_points, "gt_points")
    mesh_g = mesh_leaf_cached(g, params, cache_dir)
    mesh_r = mesh_leaf_cached(r, params, cache_dir)
    ok_g, ok_r = _meshable(mesh_g), _meshable(mesh_r)
    area_g = mesh_g.area if ok_g else NAN
    area_r = mesh_r.area if ok_r else NAN
    common = dict(area_recon=area_r, area_gt=area_g, n_points_recon=len(r), n_points_gt=len(g),
                  method_recon=mesh_r.method, method_gt=mesh_g.method)
    if not (ok_g and ok_r):
        status = "unmeshable_gt" if not ok_g else "unmeshable_recon"
        return LeafSurfaceResult(status, NAN, NAN, NAN, area_rel_error_pct=NAN, **common)

    c = compare_meshes(mesh_r.vertices, mesh_r.triangles, mesh_g.vertices, mesh_g.triangles, n_samples, seed)
    return LeafSurfaceResult("ok", c.hausdorff, c.normal_consistency, c.rms,
                             area_rel_error_pct=c.area_rel_error_pct, **common)


# ---------------------------------------------------------- whole plants
@dataclass(frozen=True)
class SurfaceSummary:
    """Per-leaf surface metrics of one plant and their means over the "ok" leaves.

    Means are NaN when no leaf is "ok".
    """

    leaf_ids: tuple[int, ...]
    """Dense leaf number of each entry of ``leaves``."""
    leaves: tuple[LeafSurfaceResult, ...]
    """One result per leaf, in ``leaf_ids`` order (unmeshable ones included)."""
    mean_hausdorff: float
    """Metres."""
    mean_normal_consistency: float
    mean_rms: float
    """Metres."""
    mean_area_rel_error_pct: float
    n_leaves: int
    n_ok: int
    n_unmeshable: int
    """Leaves with status "unmeshable_recon" or "unmeshable_gt"."""
    n_unmeshable_recon: int
    n_unmeshable_gt: int

    def to_dict(self) -> dict:
        """Plain JSON-able values (NaN -> None); per-leaf results under "leaves"."""
        out = {k: _plain(getattr(self, k)) for k in (
            "mean_hausdorff", "mean_normal_consistency", "mean_rms", "mean_area_rel_error_pct",
            "n_leaves", "n_ok", "n_unmeshable", "n_unmeshable_recon", "n_unmeshable_gt")}
        out["leaves"] = [{"leaf": int(k), **res.to_dict()} for k, res in zip(self.leaf_ids, self.leaves)]
        return out


def plant_surface_metrics(points, leaf_index, observed, params: MeshParams = MeshParams.paper(),
                          n_samples: int = 20000, seed: int = 0, cache_dir: Path | None = None,
                          progress: bool = False) -> SurfaceSummary:
    """:func:`leaf_surface_metrics` for every leaf of a plant.

    Args:
        points: (N, 3) float64, metres, world: the ground-truth plant cloud.
        leaf_index: (N,) int dense leaf number per point, -1 (any negative) for non-leaf points.
        observed: (N,) bool, True where the point was reconstructed (seen by the tour).
        params, n_samples, cache_dir: as in :func:`leaf_surface_metrics`.
        seed: leaf k is sampled with seed ``(seed, k)``.
        progress: show a tqdm bar.

    Ground truth of leaf k is every point with ``leaf_index == k``; its
    reconstruction is the observed ones among them.
    """
    pts = check_points(points, "points")
    leaf = np.asarray(leaf_index)
    obs = np.asarray(observed)
    if leaf.shape != (len(pts),) or obs.shape != (len(pts),):
        raise MetricsInputError(f"leaf_index {leaf.shape} and observed {obs.shape} must both have shape ({len(pts)},)")
    if not np.issubdtype(leaf.dtype, np.integer):
        raise MetricsInputError(f"leaf_index: expected integers, got dtype {leaf.dtype}")
    if obs.dtype != bool:
        raise MetricsInputError(f"observed: expected a boolean mask, got dtype {obs.dtype}")
    ids = np.unique(leaf[leaf >= 0])
    it = ids
    if progress:
        from tqdm import tqdm

        it = tqdm(ids, desc="surface metrics", unit="leaf")
    results = []
    for k in it:
        mine = leaf == k
        results.append(leaf_surface_metrics(pts[mine & obs], pts[mine], params, n_samples, (int(seed), int(k)),
                                            cache_dir))
    ok = [x for x in results if x.status == "ok"]

    def mean(attr: str) -> float:
        return float(np.mean([getattr(x, attr) for x in ok])) if ok else NAN

    n_ur = sum(x.status == "unmeshable_recon" for x in results)
    n_ug = sum(x.status == "unmeshable_gt" for x in results)
    return SurfaceSummary(tuple(int(k) for k in ids), tuple(results), mean("hausdorff"), mean("normal_consistency"),
                          mean("rms"), mean("area_rel_error_pct"), len(results), len(ok), n_ur + n_ug, n_ur, n_ug)


# ------------------------------------------------------------------- tours
def tour_summary(sequence, tour_length: float, budget: float) -> dict:
    """Plain values describing a closed tour.

    Args:
        sequence: view indices in visiting order, starting with s1 (counted as a view).
        tour_length: closed tour length, metres, >= 0.
        budget: travel budget, metres, > 0.

    Returns:
        {"views": int, "sequence": [int], "tour_length_m": float, "budget_m": float,
        "budget_used": tour_length / budget (fraction, may exceed 1 if the budget was overrun)}.
    """
    if not (math.isfinite(tour_length) and tour_length >= 0):
        raise MetricsInputError(f"tour_length: must be a finite length >= 0 in metres, got {tour_length!r}")
    if not (math.isfinite(budget) and budget > 0):
        raise MetricsInputError(f"budget: must be a positive length in metres, got {budget!r}")
    seq = [int(v) for v in sequence]
    return {"views": len(seq), "sequence": seq, "tour_length_m": float(tour_length), "budget_m": float(budget),
            "budget_used": float(tour_length) / float(budget)}
