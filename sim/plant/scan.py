"""What a real scanner does to a plant cloud, applied to a generated one.

A LAST-Straw scan is taken from a few scanner positions, so surfaces none of
them saw are holes; it holds background (class 6) beside the plant and
table; its instance ids are whatever the annotators chose (not 0..n-1); and
it has about 1.2 M points, table and background included (FACTS.md).  Each
artifact is a pure function of a cloud and a seeded generator; :func:`scan_like`
applies them together.  Coordinates are metres, world frame (z up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.sim.plant.cloud import BACKGROUND, PLANT_CLASSES, PlantCloud


@dataclass(frozen=True)
class ScanArtifacts:
    """Which artifacts to apply (all off by default)."""

    scanner_views: int = 0
    """Scanner positions on a ring above the plant; points none of them sees are dropped. 0: no holes."""
    ray_width: float = 0.002
    """Metres at 0.5 m range: the angular size of one scanner ray (a point hides what lies behind it within it)."""
    background_points: int = 0
    """Class 6 points on a wall behind the table."""
    scramble_ids: bool = False
    """Instance ids renumbered with gaps and out of order, per class (leaf identity kept)."""


def scanner_positions(cloud: PlantCloud, n: int) -> np.ndarray:
    """(n, 3) metres: scanner centres on a ring 1.5 plant extents out and one extent above the plant top."""
    lo, hi = cloud.bounds(PLANT_CLASSES)
    centre = 0.5 * (lo + hi)
    ext = float(max(hi - lo))
    az = np.linspace(0, 2 * np.pi, n, endpoint=False) + np.pi / n
    return np.stack([centre[0] + 1.5 * ext * np.cos(az), centre[1] + 1.5 * ext * np.sin(az),
                     np.full(n, hi[2] + ext)], axis=1)


def line_of_sight(points: np.ndarray, eye: np.ndarray, ray_width: float = 0.002, depth_tol: float = 0.003) -> np.ndarray:
    """(N,) bool: which of (N, 3) metre points a scanner at ``eye`` (facing their centroid) sees.

    Points are projected onto the image plane of a pinhole facing the
    centroid and binned into rays ``ray_width`` wide at 0.5 m (a z-buffer of
    points); a point is seen when it lies within ``depth_tol`` of the nearest
    point of its ray.  Unlike hidden point removal this does not depend on the
    cloud's density (HPR's answer does, strongly).  Points behind the scanner
    are not seen.
    """
    pts = np.asarray(points, np.float64)
    rel = pts - np.asarray(eye, np.float64)
    fwd = pts.mean(axis=0) - np.asarray(eye, np.float64)
    fwd /= np.linalg.norm(fwd)
    helper = np.array([0.0, 0.0, 1.0]) if abs(fwd[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(fwd, helper)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    z = rel @ fwd
    front = z > 1e-6
    seen = np.zeros(len(pts), bool)
    if not front.any():
        return seen
    zf = z[front]
    step = ray_width / 0.5  # one ray's width on the unit image plane
    u = np.floor((rel[front] @ right) / zf / step).astype(np.int64)
    v = np.floor((rel[front] @ down) / zf / step).astype(np.int64)
    ray = (u - u.min()) * (v.max() - v.min() + 1) + (v - v.min())
    _, inv = np.unique(ray, return_inverse=True)
    r = np.linalg.norm(rel[front], axis=1)
    nearest = np.full(inv.max() + 1, np.inf)
    np.minimum.at(nearest, inv, r)
    seen[front] = r <= nearest[inv] + depth_tol
    return seen


def scanner_holes(cloud: PlantCloud, n_views: int, ray_width: float = 0.002) -> PlantCloud:
    """Only the points some scanner position sees (:func:`line_of_sight` from each of ``n_views`` positions)."""
    if n_views <= 0 or len(cloud) == 0:
        return cloud
    seen = np.zeros(len(cloud), bool)
    for eye in scanner_positions(cloud, n_views):
        seen |= line_of_sight(cloud.points, eye, ray_width)
    return cloud.subset(seen)


def add_background(cloud: PlantCloud, n: int, rng: np.random.Generator) -> PlantCloud:
    """``cloud`` with ``n`` class-6 points on a rough wall standing behind it (beyond its -y side)."""
    if n <= 0:
        return cloud
    lo, hi = cloud.bounds()
    width, height = 1.5 * (hi[0] - lo[0]) + 0.2, (hi[2] - lo[2]) + 0.4
    x = rng.uniform(lo[0] - 0.25 * width, hi[0] + 0.25 * width, n)
    z = rng.uniform(lo[2] - 0.1, lo[2] - 0.1 + height, n)
    y = lo[1] - 0.25 + 0.01 * np.sin(9 * x) + rng.normal(0, 0.002, n)
    pts = np.stack([x, y, z], axis=1)
    rgb = np.clip(rng.normal(200, 12, (n, 3)), 0, 255).astype(np.uint8)
    return PlantCloud(np.vstack([cloud.points, pts]), np.vstack([cloud.rgb, rgb]),
                      np.r_[cloud.class_ids, np.full(n, BACKGROUND)], np.r_[cloud.instance_ids, np.zeros(n, np.int32)],
                      name=cloud.name, source=cloud.source)


def scramble_instances(cloud: PlantCloud, rng: np.random.Generator) -> PlantCloud:
    """Instance ids renumbered per class to distinct values with gaps, in random order (organs keep their points)."""
    inst = cloud.instance_ids.astype(np.int64).copy()
    for c in np.unique(cloud.class_ids):
        sel = cloud.class_ids == c
        ids, inv = np.unique(inst[sel], return_inverse=True)
        new = rng.choice(np.arange(1, 20 * len(ids) + 2), size=len(ids), replace=False)  # gaps, shuffled
        inst[sel] = new[inv.reshape(-1)]
    return PlantCloud(cloud.points, cloud.rgb, cloud.class_ids, inst.astype(np.int32), name=cloud.name,
                      source=cloud.source)


def apply_artifacts(cloud: PlantCloud, artifacts: ScanArtifacts, rng: np.random.Generator) -> PlantCloud:
    """Holes, then background, then scrambled ids, as ``artifacts`` asks."""
    out = scanner_holes(cloud, artifacts.scanner_views, artifacts.ray_width)
    out = add_background(out, artifacts.background_points, rng)
    return scramble_instances(out, rng) if artifacts.scramble_ids else out


#: What ``plant generate --scan`` applies: four scanner positions, a wall behind, annotators' ids.
SCAN_LIKE = ScanArtifacts(scanner_views=4, background_points=60_000, scramble_ids=True)
