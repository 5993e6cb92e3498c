"""Placing one scan of a plant in the frame of another: coarse-to-fine ICP (Open3D), and its residual.

Two scans of the same plant on different dates are rarely in one frame (the
scanner or the pot moved); the plant also grew in between, so no transform
makes them agree everywhere.  :func:`register` finds the rigid transform that
best lays ``source`` onto ``target`` (point-to-plane ICP on 8, 4 and 2 mm
voxel grids, started from no motion, and again from the shift of the
centroids when that fits poorly) and says how well it fits: the fraction of
source points with a target point near them and the RMS distance of those.

Measured on generated plants (cultivar A, stage 7 as target, 2 mm voxels,
the prior moved by 3.7 cm and 8 degrees): a prior one stage old is placed
within 1.4 mm and 0.9 degrees (fitness 0.81, residual 3.3 mm); two or three
stages old the translation is still within 1 mm but the rotation about the
plant's axis is not determined (the fit is flat, 0.66-0.68, from 0 to 33
degrees of yaw: the plant has changed too much) and ICP settles 33-37
degrees off.  Coordinates are metres; transforms are (4, 4) homogeneous,
source to target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.sim.plant.cloud import BACKGROUND, PlantCloud

LEVELS = ((0.008, 0.05), (0.004, 0.02), (0.002, 0.008))
"""(voxel, largest correspondence distance), metres, of each ICP level, coarse to fine."""
RESTART_FITNESS = 0.5
"""Below this fitness from no motion, ICP starts again from the shift of the centroids."""
DECIMALS = 9
"""The transform is rounded to this many decimals (nanometres, nanoradians): Open3D's multi-threaded sums may
differ in the last bits between runs, and a run must give the same numbers every time."""


class RegistrationError(ValueError):
    """Clouds that cannot be registered (empty, or no overlap at all)."""


@dataclass(frozen=True, eq=False)
class Registration:
    """A rigid transform from a source cloud onto a target cloud, and how well it fits."""

    transform: np.ndarray
    """(4, 4) float64, source frame -> target frame, metres."""
    fitness: float
    """Fraction of (2 mm voxel) source points with a target point within ``max_distance`` after the transform."""
    rmse: float
    """Metres: RMS distance of those source points to their nearest target points (the residual)."""
    max_distance: float
    """Metres: the correspondence distance of the last level."""
    start: str
    """Where the ICP that won started: "identity" or "centroids"."""

    @property
    def translation(self) -> np.ndarray:
        """(3,) metres."""
        return self.transform[:3, 3].copy()

    @property
    def rotation_deg(self) -> float:
        """Angle of the rotation part, degrees."""
        c = (np.trace(self.transform[:3, :3]) - 1.0) / 2.0
        return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))

    def to_dict(self) -> dict:
        """Plain values for a summary: fitness, residual, translation (m) and rotation (degrees)."""
        return {"method": "icp", "fitness": self.fitness, "rmse_m": self.rmse, "max_distance_m": self.max_distance,
                "translation_m": self.translation.tolist(), "rotation_deg": self.rotation_deg, "start": self.start,
                "transform": self.transform.tolist()}


def _pcd(points: np.ndarray, voxel: float):
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.array(points, np.float64)))
    pcd = pcd.voxel_down_sample(voxel)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=30))
    return pcd


def _icp(sources, targets, init: np.ndarray):
    import open3d as o3d

    reg = o3d.pipelines.registration
    est = reg.TransformationEstimationPointToPlane()
    crit = reg.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=60)
    t = init
    result = None
    for src, tgt, (_, dist) in zip(sources, targets, LEVELS):
        result = reg.registration_icp(src, tgt, dist, t, est, crit)
        t = np.asarray(result.transformation)
    return t, result


def register(source_points: np.ndarray, target_points: np.ndarray) -> Registration:
    """The rigid transform laying (N, 3) ``source_points`` onto (M, 3) ``target_points`` (metres), and its fit."""
    src = np.asarray(source_points, np.float64)
    tgt = np.asarray(target_points, np.float64)
    if len(src) < 10 or len(tgt) < 10:
        raise RegistrationError(f"too few points to register ({len(src)} onto {len(tgt)})")
    sources = [_pcd(src, v) for v, _ in LEVELS]
    targets = [_pcd(tgt, v) for v, _ in LEVELS]
    shift = np.eye(4)
    shift[:3, 3] = tgt.mean(axis=0) - src.mean(axis=0)
    t, res = _icp(sources, targets, np.eye(4))
    start = "identity"
    if res.fitness < RESTART_FITNESS:  # far off: try again from the centroids' shift, keep the better fit
        t2, res2 = _icp(sources, targets, shift)
        if (res2.fitness, -res2.inlier_rmse) > (res.fitness, -res.inlier_rmse):
            t, res, start = t2, res2, "centroids"
    if res.fitness <= 0:
        raise RegistrationError("no overlap: the clouds are farther apart than ICP's largest correspondence distance")
    t = np.round(t, DECIMALS)
    t[3] = (0.0, 0.0, 0.0, 1.0)
    return Registration(t, round(float(res.fitness), DECIMALS), round(float(res.inlier_rmse), DECIMALS),
                        LEVELS[-1][1], start)


def transform_cloud(cloud: PlantCloud, transform: np.ndarray) -> PlantCloud:
    """``cloud`` moved by the (4, 4) ``transform`` (labels and colours kept)."""
    t = np.asarray(transform, np.float64)
    pts = cloud.points @ t[:3, :3].T + t[:3, 3]
    return PlantCloud(pts, cloud.rgb, cloud.class_ids, cloud.instance_ids, name=cloud.name, source=cloud.source)


def register_scans(source: PlantCloud, target: PlantCloud) -> tuple[PlantCloud, Registration]:
    """``source`` placed in ``target``'s frame by :func:`register` on everything but background (class 6)."""
    keep = lambda c: c.points[c.class_ids != BACKGROUND]
    r = register(keep(source), keep(target))
    return transform_cloud(source, r.transform), r
