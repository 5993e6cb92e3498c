"""Plant statistics that drive the paper-protocol benchmark F1 (issue 24), for real scans and generated plants alike.

Computed from the labelled points only (a LAST-Straw file has no surfaces), so that a real scan and a
generated plant are measured the same way.  Coordinates metres, world frame, z up; areas m^2; angles degrees.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.cells import unique_cells
from leafnbv.sim.plant.cloud import LEAF, LEAF_CLASSES, OTHER, PLANT_CLASSES, PlantCloud

AREA_CELL = 0.002
"""Metres: side of the in-plane grid a leaf's area is counted on (coarser than any scan's spacing)."""
OVERLAP_CELL = 0.004
"""Metres: side of the top-down grid on which one leaf is found over another."""
OVERLAP_GAP = 0.005
"""Metres: a leaf covers a point when it has points this much higher in the same cell."""


@dataclass(frozen=True)
class PlantStats:
    """What a plant is like, in the properties that the paper-protocol benchmark F1 depends on."""

    points: int
    """Points of the plant classes (leaves, stems, crown, flowers, berries)."""
    leaf_spacing_mm: float
    """Median distance from a leaf point to its nearest other leaf point, mm (the scan's density)."""
    leaves: int
    """Class-1 leaves."""
    leaf_area_cm2: float
    """Total class-1 leaf area, cm^2, projected on each leaf's own plane and counted on a 2 mm grid (within ~5 %
    on flat test squares; a cupped or folded leaf projects smaller than its surface)."""
    mean_leaf_area_cm2: float
    largest_leaf_cm2: float
    inclination_deg: float
    """Area-weighted mean angle of the leaves' planes from horizontal (0: flat, 90: upright)."""
    curl_mm: float
    """Area-weighted RMS distance of a leaf's points from its own best plane, mm (0: flat)."""
    overlap: float
    """Fraction of leaf points with another leaf above them (top-down, 4 mm cells, 5 mm gap)."""
    reach_m: float
    """95th percentile horizontal distance of leaf points from the plant's axis (the crown, else the leaves'
    centre), metres."""
    reach_past_pot_m: float | None
    """``reach_m`` minus the pot's radius (class 7 points), metres; None without a pot."""
    height_m: float
    """Height of the plant classes' box, metres."""
    cylinder_aspect: float
    """``height_m`` over the paper's candidate cylinder radius (0.6 x the box's larger XY side): how far apart
    the candidate rows are against the columns and the budget (B1 is the cylinder's circumference)."""

    def to_dict(self) -> dict:
        return asdict(self)


def _plane(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (3,), in-plane axes (2, 3), normal (3,)) of the best plane through (N, 3) points."""
    c = p.mean(0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    return c, vt[:2], vt[2]


def leaf_area_m2(p: np.ndarray, cell: float = AREA_CELL) -> float:
    """m^2 of the cells of a ``cell`` grid, in the points' own best plane, that hold points, the rim's cells
    (a 4-neighbour empty) counted half (they are half covered on average): a leaf's one-sided projected area
    from its (N, 3) points, whatever their density (as long as it is finer than ``cell``)."""
    if len(p) < 3:
        return 0.0
    c, axes, _ = _plane(p)
    uv = (p - c) @ axes.T / cell
    est = []
    for shift in (0.0, 0.5):  # two grid offsets, averaged: the count depends on where the rim falls
        occupied, stride = _cell_keys(np.floor(uv + shift).astype(np.int64), margin=1)
        occupied = np.unique(occupied)
        neighbours = occupied + np.array([[stride], [-stride], [1], [-1]])  # (4, C): the 4-neighbours' keys
        rim = int(np.count_nonzero(~np.isin(neighbours, occupied).all(axis=0)))
        est.append((len(occupied) - 0.5 * rim) * cell * cell)
    return float(np.mean(est))


def _cell_keys(ij: np.ndarray, margin: int = 0) -> tuple[np.ndarray, int]:
    """One int64 key per row of the (N, 2) int64 cell indices ``ij`` (ordered as the rows are
    lexicographically), and the stride of the first index; ``margin`` cells are kept free on every side, so
    the keys of neighbours up to ``margin`` away are distinct and never wrap.  (np.unique over rows is ~10x
    slower than over these keys.)"""
    lo = ij.min(axis=0) - margin
    stride = int(ij[:, 1].max() - lo[1] + 1 + margin)
    return (ij[:, 0] - lo[0]) * stride + (ij[:, 1] - lo[1]), stride


def overlap_fraction(points: np.ndarray, leaf_index: np.ndarray, cell: float = OVERLAP_CELL,
                     gap: float = OVERLAP_GAP) -> float:
    """Fraction of the (N, 3) leaf ``points`` (their (N,) ``leaf_index`` >= 0) that another leaf covers from above:
    in the same top-down ``cell`` there is a point of another leaf more than ``gap`` higher."""
    if len(points) == 0:
        return 0.0
    ij = np.floor(points[:, :2] / cell).astype(np.int64)
    _, cell_id = unique_cells(ij, return_inverse=True)
    n_cells, n_leaves = cell_id.max() + 1, leaf_index.max() + 1
    top = np.full((n_cells, n_leaves), -np.inf)
    np.maximum.at(top, (cell_id, leaf_index), points[:, 2])
    # for each cell, the highest and second-highest leaf tops, so that "another leaf" excludes a point's own
    order = np.argsort(-top, axis=1)
    best, second = order[:, 0], order[:, 1] if n_leaves > 1 else order[:, 0]
    rows = np.arange(n_cells)
    other_top = np.where(best[cell_id] == leaf_index, top[rows, second][cell_id] if n_leaves > 1 else -np.inf,
                         top[rows, best][cell_id])
    return float(np.mean(other_top > points[:, 2] + gap))


def plant_stats(cloud: PlantCloud) -> PlantStats:
    """The statistics of ``cloud`` (a real scan or a generated plant)."""
    plant = cloud.crop_classes(PLANT_CLASSES)
    is_leaf = np.isin(plant.class_ids, LEAF_CLASSES) & (plant.leaf_index >= 0)
    lp, li = plant.points[is_leaf], plant.leaf_index[is_leaf]
    spacing = float(np.median(cKDTree(lp).query(lp, k=2)[0][:, 1])) if len(lp) > 1 else float("nan")
    class1 = [j for j, (cls, _) in enumerate(plant.leaf_keys) if cls == LEAF]
    areas, incl, curl = [], [], []
    for j in class1:
        p = lp[li == j]
        a = leaf_area_m2(p)
        if a <= 0:
            continue
        _, _, n = _plane(p)
        areas.append(a)
        incl.append(np.degrees(np.arccos(min(1.0, abs(n[2])))))
        curl.append(float(np.sqrt(np.mean(((p - p.mean(0)) @ n) ** 2))))
    areas = np.array(areas) if areas else np.zeros(1)
    w = areas / areas.sum() if areas.sum() > 0 else np.ones_like(areas) / len(areas)
    crown = cloud.points[cloud.class_ids == 5]
    axis = crown[:, :2].mean(0) if len(crown) else (lp[:, :2].mean(0) if len(lp) else np.zeros(2))
    r = np.linalg.norm(lp[:, :2] - axis, axis=1) if len(lp) else np.zeros(1)
    reach = float(np.quantile(r, 0.95))
    pot = cloud.points[cloud.class_ids == OTHER]
    pot_r = float(np.quantile(np.linalg.norm(pot[:, :2] - axis, axis=1), 0.95)) if len(pot) else None
    lo, hi = plant.bounds()
    return PlantStats(
        points=len(plant), leaf_spacing_mm=spacing * 1e3, leaves=len(class1),
        leaf_area_cm2=float(areas.sum()) * 1e4, mean_leaf_area_cm2=float(areas.mean()) * 1e4,
        largest_leaf_cm2=float(areas.max()) * 1e4,
        inclination_deg=float(np.dot(w, incl)) if incl else 0.0,
        curl_mm=float(np.dot(w, curl)) * 1e3 if curl else 0.0,
        overlap=overlap_fraction(lp, li), reach_m=reach,
        reach_past_pot_m=None if pot_r is None else reach - pot_r, height_m=float(hi[2] - lo[2]),
        cylinder_aspect=float(hi[2] - lo[2]) / (0.6 * float(max(hi[0] - lo[0], hi[1] - lo[1]))),
    )
