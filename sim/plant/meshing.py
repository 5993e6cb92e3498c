"""Per-leaf surface meshes: Poisson reconstruction that hugs the leaf, with fallbacks.

Poisson closes an open leaf sheet into a bubble (FACTS.md), so two settings
live here:

* the **render** mesh, which the depth camera sees: the leaf's own points
  (thinned to 1 mm) joined by Delaunay sheets, one per patch flat enough to
  project on a plane (:func:`chart_sheets`: tens of milliseconds a leaf,
  against a second for Poisson), falling back to Poisson, a density filter
  and a trim of every vertex farther than ``trim_distance`` from the points;
  written double-sided because TinyRenderer culls back faces;
* the **paper** mesh for surface metrics: Poisson depth 9 with the paper's 5 %
  density-quantile filter and nothing else (``MeshParams.paper()``).

A leaf too small or degenerate for Poisson falls back to a Delaunay sheet on
its best-fit plane; with fewer than three non-collinear points it is reported
unmeshable (``method == "none"``), never a crash.  The render mesh's Poisson
depth follows the leaf's point spacing (about one octree cell per spacing,
:func:`poisson_depth`) on points thinned to what the camera resolves; the
paper's stays at depth 9.  The on-disk cache and parallel meshing are in
:mod:`~leafnbv.sim.plant.mesh_cache`, OBJ files in :mod:`~leafnbv.sim.plant.obj`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from leafnbv.sim.plant.organs import sample_triangles, triangle_areas
from leafnbv.sim.plant.sheets import best_fit_plane, chart_sheets


@dataclass(frozen=True)
class MeshParams:
    """How one leaf is meshed."""

    depth: int | None = 9
    """Poisson octree depth; None: from the leaf's point spacing (:func:`poisson_depth`)."""
    voxel: float = 0.0
    """Metres: thin the leaf's points to one per voxel before meshing (0: keep all)."""
    density_quantile: float = 0.05
    """Remove vertices whose Poisson density is below this quantile (the paper's 5 %)."""
    trim_distance: float | None = 0.002
    """Remove vertices farther than this from every leaf point, metres; None keeps the bubble.
    Never less than ``trim_spacing_factor`` x the leaf's median point spacing, so sparse
    (downsampled) leaves keep their sheet."""
    trim_spacing_factor: float = 2.0
    normal_neighbours: int = 24
    """Neighbours used to estimate normals."""
    min_points: int = 30
    """Fewer points than this go straight to the Delaunay fallback."""
    fallback_edge_factor: float = 4.0
    """Delaunay fallback drops triangles with an edge longer than this x the median point spacing."""
    max_triangles: int | None = 4000
    """Quadric decimation down to this many triangles (keeps rendering fast); None keeps all."""
    method: str = "poisson"
    """"poisson", or "charts": Delaunay sheets on the leaf's own points, one per roughly flat patch
    (:func:`chart_sheets`), with Poisson as the fallback when the sheets leave more than
    ``1 - charts_min_cover`` of the points out."""
    charts_min_cover: float = 0.95
    """"charts": the fraction of the (thinned) leaf points the sheets must use as vertices."""

    @staticmethod
    def paper() -> "MeshParams":
        """The paper's surface-metric setting: depth 9, 5 % density filter, no trimming."""
        return MeshParams(depth=9, density_quantile=0.05, trim_distance=None, max_triangles=None)

    @staticmethod
    def render() -> "MeshParams":
        """The world's meshes, for rendering and collision: depth from the point spacing, on points thinned
        to 1 mm.  The D405-like camera at 424 px across 87 degrees sees about 1.8 mm a pixel at 0.4 m
        (FACTS.md), so detail finer than a millimetre never reaches an image."""
        return MeshParams(depth=None, voxel=0.001, method="charts")


def point_spacing(points: np.ndarray, k: int = 8) -> float:
    """Metres between neighbouring samples of a surface: the median over points of r_k sqrt(pi / k), with r_k
    the distance to the k-th neighbour (the side of the area each point covers; robust to the clustering of
    voxel centroids, where the nearest-neighbour distance reads short)."""
    k = min(k, len(points) - 1)
    if k < 1:
        return 0.0
    r = cKDTree(points).query(points, k=k + 1)[0][:, k]
    return float(np.median(r) * np.sqrt(np.pi / k))


def poisson_depth(points: np.ndarray, lo: int = 5, hi: int = 10) -> int:
    """About one octree cell per point spacing: Open3D's Poisson grid spans 1.1 x the points' largest
    extent in 2^depth cells (its default ``scale``), so depth = log2(1.1 x extent / spacing), rounded."""
    spacing = point_spacing(points)
    extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
    if spacing <= 0 or extent <= 0:
        return lo
    return int(np.clip(round(np.log2(1.1 * extent / spacing)), lo, hi))


def thin(points: np.ndarray, voxel: float) -> np.ndarray:
    """(M, 3): the centroid of the points in each occupied ``voxel``-sized cell, in cell order."""
    if voxel <= 0 or len(points) == 0:
        return points
    cell = np.floor((points - points.min(axis=0)) / voxel).astype(np.int64)
    span = cell.max(axis=0) + 1
    _, inv = np.unique((cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2], return_inverse=True)
    inv = inv.reshape(-1)
    cnt = np.bincount(inv).astype(np.float64)
    return np.stack([np.bincount(inv, points[:, j]) for j in range(3)], 1) / cnt[:, None]


@dataclass(frozen=True, eq=False)
class LeafMesh:
    """A triangle mesh of one leaf and how well it fits the leaf's points.

    Attributes:
        vertices: (V, 3) float64 metres, world frame.
        triangles: (T, 3) int64 vertex indices, single-sided.
        method: "poisson", "charts" (:func:`chart_sheets`), "delaunay" (fallback), "surface" (a generated leaf's own
            surface, :func:`sampled_surface_mesh`) or "none" (unmeshable; V = T = 0).
        n_points: leaf points it was built from.
        surface_to_points_p95: 95th percentile of the distance from points
            sampled on the surface to the nearest leaf point, metres (NaN if none).
        points_to_surface_p95: 95th percentile of the distance from the leaf
            points to the surface, metres (NaN if none).
        note: why a fallback was taken, if it was.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    method: str
    n_points: int
    surface_to_points_p95: float
    points_to_surface_p95: float
    note: str = ""

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @property
    def area(self) -> float:
        """One-sided area, m^2."""
        return float(triangle_areas(self.vertices, self.triangles).sum()) if len(self.triangles) else 0.0


def double_sided(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(2T, 3) int64: every triangle followed by the same triangle with reversed winding."""
    tri = np.asarray(triangles, dtype=np.int64)
    return np.concatenate([tri, tri[:, ::-1]])


def _o3d():
    try:
        import open3d as o3d
    except ImportError as exc:  # most often the system library libusb-1.0 is missing
        raise RuntimeError(f"open3d cannot be imported ({exc}); on Debian/Ubuntu: apt-get install libusb-1.0-0") from exc
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def _delaunay_sheet(points: np.ndarray, edge_factor: float) -> tuple[np.ndarray, np.ndarray, str]:
    """A sheet on the best-fit plane; ``(vertices, triangles, note)``, empty if degenerate."""
    empty = (np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    if len(points) < 3:
        return (*empty, f"{len(points)} point(s): cannot make a surface")
    c, axes, _ = best_fit_plane(points)
    uv = (points - c) @ axes.T
    if np.linalg.matrix_rank(uv - uv.mean(0), tol=1e-9) < 2:
        return (*empty, "points are collinear: cannot make a surface")
    try:
        tri = Delaunay(uv).simplices.astype(np.int64)
    except Exception as exc:  # Qhull errors on degenerate input
        return (*empty, f"Delaunay failed: {exc}")
    spacing = np.median(cKDTree(points).query(points, k=2)[0][:, 1]) if len(points) > 3 else np.inf
    p = points[tri]
    edges = np.stack([np.linalg.norm(p[:, a] - p[:, b], axis=1) for a, b in ((0, 1), (1, 2), (2, 0))], 1)
    keep = edges.max(axis=1) <= edge_factor * max(spacing, 1e-9)
    if not keep.any():
        keep[:] = True  # very sparse leaf: keep the whole hull rather than nothing
    return points, tri[keep], ""


def _decimated(v: np.ndarray, f: np.ndarray, max_triangles: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation of a mesh to at most ``max_triangles`` (unchanged when None or already under)."""
    if max_triangles is None or len(f) <= max_triangles:
        return v, f
    o3d = _o3d()
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32)))
    mesh = mesh.simplify_quadric_decimation(max_triangles)
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices).copy(), np.asarray(mesh.triangles).astype(np.int64)


def _poisson(points: np.ndarray, params: MeshParams) -> tuple[np.ndarray, np.ndarray]:
    o3d = _o3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.array(points)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(params.normal_neighbours))
    _, _, n = best_fit_plane(points)
    pcd.orient_normals_to_align_with_direction(n)
    depth = params.depth if params.depth is not None else poisson_depth(points)
    mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth, n_threads=1)
    dens = np.asarray(dens)
    if params.density_quantile > 0 and len(dens):
        mesh.remove_vertices_by_mask(dens < np.quantile(dens, params.density_quantile))
    v = np.asarray(mesh.vertices)
    if params.trim_distance is not None and len(v):
        tree = cKDTree(points)
        spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
        far = tree.query(v, k=1)[0] > max(params.trim_distance, params.trim_spacing_factor * spacing)
        mesh.remove_vertices_by_mask(far)
    mesh.remove_unreferenced_vertices()
    if params.max_triangles is not None and len(mesh.triangles) > params.max_triangles:
        mesh = mesh.simplify_quadric_decimation(params.max_triangles)
        mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices).copy(), np.asarray(mesh.triangles).astype(np.int64)


def surface_samples(vertices: np.ndarray, triangles: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) points spread uniformly by area on a triangle mesh (seeded)."""
    return sample_triangles(vertices, triangles, n, np.random.default_rng(seed))[0]


def points_to_mesh_distance(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(N,) float64 metres: unsigned distance from each point to the nearest triangle."""
    o3d = _o3d()
    scene = o3d.t.geometry.RaycastingScene()
    m = o3d.t.geometry.TriangleMesh()
    m.vertex.positions = o3d.core.Tensor(vertices.astype(np.float32))
    m.triangle.indices = o3d.core.Tensor(triangles.astype(np.int32))
    scene.add_triangles(m)
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().astype(np.float64)


def _fit_stats(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    if len(f) == 0:
        return float("nan"), float("nan")
    samples = surface_samples(v, f, min(20000, max(1000, 4 * len(points))))
    s2p = float(np.percentile(cKDTree(points).query(samples, k=1)[0], 95))
    p2s = float(np.percentile(points_to_mesh_distance(points, v, f), 95))
    return s2p, p2s


MIN_SPREAD = 1e-4
"""Metres: a leaf whose points spread less than this along its two widest axes is not a surface."""


def degeneracy(points: np.ndarray) -> str | None:
    """Why (N, 3) metre points cannot make a surface (coincident, collinear, too few, not finite), or None.

    Open3D's Poisson crashes the process (a segfault, no exception) on coincident points, and Qhull fails on
    flat or tiny inputs, so this is checked before either sees them.
    """
    if len(points) and not np.isfinite(points).all():
        return "points are not finite"
    distinct = len(np.unique(np.round(points / 1e-6).astype(np.int64), axis=0)) if len(points) else 0
    if distinct < 3:
        return f"{distinct} distinct point(s): cannot make a surface"
    s = np.linalg.svd(points - points.mean(axis=0), compute_uv=False) / np.sqrt(len(points))  # RMS spread per axis
    if s[0] < MIN_SPREAD:
        return f"points span {s[0] * 1e3:.3f} mm: too small to mesh"
    if s[1] < max(MIN_SPREAD, 1e-3 * s[0]):
        return "points are (nearly) collinear: cannot make a surface"
    return None


def sheet_mesh(points: np.ndarray, voxel: float, edge_factor: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V, 3) metres, triangles (T, 3))``: the (N, 3) metre ``points`` thinned to ``voxel`` and
    joined by a Delaunay sheet on their best-fit plane, no edge longer than ``edge_factor`` x their median
    spacing (empty if degenerate).  Milliseconds a leaf where Poisson takes a second: meshes to look at."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if degeneracy(points) is None and voxel > 0:
        points = thin(points, voxel)
    if degeneracy(points) is not None:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    v, f, _ = _delaunay_sheet(points, edge_factor)
    return v, f


def sampled_surface_mesh(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> LeafMesh:
    """The :class:`LeafMesh` of a leaf whose (N, 3) metre ``points`` were sampled from the surface
    (``vertices`` (V, 3) metres, ``triangles`` (T, 3)): a generated leaf.  Method "surface"; its fit
    statistics are not computed (NaN): the points lie on it up to the generator's noise by construction."""
    return LeafMesh(np.asarray(vertices, np.float64), np.asarray(triangles, np.int64), "surface", len(points),
                    float("nan"), float("nan"), "the surface the generator sampled the points from")


def mesh_leaf(points: np.ndarray, params: MeshParams = MeshParams()) -> LeafMesh:
    """Mesh one leaf's (N, 3) metre points; never raises (or crashes) on small or degenerate input."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    why = degeneracy(points)
    if why is None and params.voxel > 0:
        points = thin(points, params.voxel)
        why = degeneracy(points)
    if why is not None:
        empty = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
        return LeafMesh(*empty, "none", len(points), float("nan"), float("nan"), why)
    note = ""
    v = f = None
    method = "poisson"
    if params.method == "charts":
        sheet_points = points
        if params.max_triangles is not None:  # a sheet has about two triangles a point: coarser points, not decimation
            voxel = max(params.voxel, 1e-4)
            while 2 * len(sheet_points) > params.max_triangles and voxel < 0.01:
                voxel *= 1.2
                sheet_points = thin(points, voxel)
        tri, used = chart_sheets(sheet_points, params.fallback_edge_factor)
        if used >= params.charts_min_cover:
            v, f = _decimated(sheet_points, tri, params.max_triangles)
            s2p, p2s = _fit_stats(points, v, f)
            return LeafMesh(v, f, "charts", len(points), s2p, p2s, "")
        note = f"sheets used {100 * used:.1f} % of the points (< {100 * params.charts_min_cover:.0f} %)"
    if len(points) >= params.min_points:
        try:
            v, f = _poisson(points, params)
            if len(f) == 0:
                note = "Poisson gave no surface near the points"
        except Exception as exc:  # Open3D raises RuntimeError on degenerate input
            note = f"Poisson failed: {exc}"
    else:
        note = f"only {len(points)} points (< {params.min_points})"
    if f is None or len(f) == 0:
        v, f, why = _delaunay_sheet(points, params.fallback_edge_factor)
        method = "delaunay" if len(f) else "none"
        note = "; ".join(x for x in (note, why) if x)
    s2p, p2s = _fit_stats(points, v, f)
    return LeafMesh(v, f, method, len(points), s2p, p2s, note)
