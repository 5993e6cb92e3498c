"""Facts about a plant cloud for ``leafnbv plant info``: counts, extent, occlusion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.planner.hpr import PAPER_RADIUS, hpr_visible
from leafnbv.sim.plant.cloud import CLASS_NAMES, LEAF_CLASSES, PLANT_CLASSES, PlantCloud, planner_model_of


@dataclass(frozen=True)
class OcclusionEstimate:
    """Leaf points that no view of an outside ring sees (HPR)."""

    hidden_fraction: float
    """Fraction of leaf points visible from none of the ring's views."""
    n_views: int
    radius: float
    """Ring radius, metres."""
    hpr_radius: float
    n_points: int
    """Leaf points considered (after downsampling)."""


def ring_cameras(cloud: PlantCloud, n_azimuth: int = 12, heights: tuple[float, ...] = (0.25, 0.75, 1.25),
                 radius_factor: float = 0.6) -> np.ndarray:
    """(n_azimuth * len(heights), 3) metres: cameras on full rings around the plant.

    Radius ``radius_factor`` x the larger XY extent of the plant's box (the
    paper's cylinder), heights as fractions of its Z range from the bottom.
    """
    lo, hi = cloud.bounds(PLANT_CLASSES)
    centre = 0.5 * (lo + hi)
    r = radius_factor * max(hi[0] - lo[0], hi[1] - lo[1])
    az = np.linspace(0, 2 * np.pi, n_azimuth, endpoint=False)
    cams = [
        [centre[0] + r * np.cos(a), centre[1] + r * np.sin(a), lo[2] + h * (hi[2] - lo[2])]
        for h in heights for a in az
    ]
    return np.array(cams)


def occlusion_estimate(cloud: PlantCloud, voxel: float = 0.002, hpr_radius: float = PAPER_RADIUS,
                       n_azimuth: int = 12) -> OcclusionEstimate:
    """Fraction of leaf points hidden from every view of an outside ring (plant classes only)."""
    plant = planner_model_of(cloud, voxel)
    cams = ring_cameras(plant, n_azimuth)
    is_leaf = np.isin(plant.class_ids, LEAF_CLASSES)
    seen = np.zeros(len(plant), bool)
    for c in cams:
        seen[hpr_visible(plant.points, c, hpr_radius)] = True
    n_leaf = int(is_leaf.sum())
    hidden = float(np.mean(~seen[is_leaf])) if n_leaf else float("nan")
    lo, hi = plant.bounds()
    r = 0.6 * max(hi[0] - lo[0], hi[1] - lo[1])
    return OcclusionEstimate(hidden, len(cams), float(r), float(hpr_radius), n_leaf)


def describe(cloud: PlantCloud) -> dict:
    """Plain-value summary: points, classes, organs, leaves, extent (metres)."""
    counts = cloud.class_counts()
    organs = cloud.instance_counts()
    out = {
        "name": cloud.name,
        "source": cloud.source,
        "points": len(cloud),
        "labelled": cloud.labelled,
        "classes": {CLASS_NAMES.get(c, str(c)): {"points": n, "instances": organs[c]} for c, n in counts.items()},
        "leaves": cloud.n_leaves,
    }
    lo, hi = cloud.bounds()
    out["extent_m"] = (hi - lo).round(4).tolist()
    if cloud.labelled and np.isin(cloud.class_ids, PLANT_CLASSES).any():
        plo, phi = cloud.bounds(PLANT_CLASSES)
        out["plant_extent_m"] = (phi - plo).round(4).tolist()
        sizes = np.bincount(cloud.leaf_index[cloud.leaf_index >= 0], minlength=cloud.n_leaves)
        if len(sizes):
            out["leaf_points"] = {"min": int(sizes.min()), "median": int(np.median(sizes)), "max": int(sizes.max())}
    return out
