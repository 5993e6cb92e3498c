"""The mission's Rerun recording, written after the flight from the mission record (never inside physics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scipy.spatial.transform import Rotation

from leafnbv.scenarios.viz import rerun as rl


def _thin(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point per occupied voxel (the first), to keep recordings small."""
    if len(points) == 0:
        return points
    _, first = np.unique(np.floor(points / voxel).astype(np.int64), axis=0, return_index=True)
    return points[np.sort(first)]


def log_mission(rec, path: Path | None, spawn: bool = False, every: int = 12) -> None:
    """Static plant, leaf meshes and candidates; per step the capture; over sim_time the vehicle and paths."""
    import rerun as rr

    r = rl.open_recording("leafnbv-mission", path, spawn=spawn)
    model = rec.model
    rl.log_plant(r, model.points, model.leaf_index)
    for k, m in enumerate(rec.leaf_meshes):
        if m.method != "none":
            col = rl.LEAF_PALETTE[k % len(rl.LEAF_PALETTE)]
            r.log(f"world/leaf_meshes/leaf_{k:03d}", rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.triangles,
                                                               albedo_factor=[*col.tolist(), 255]), static=True)
    cams = rec.cands.positions
    r.log("world/candidates", rr.Points3D(cams, radii=0.004, colors=[[20, 20, 20]],
                                          labels=[str(i) for i in range(len(cams))]), static=True)
    flown = np.concatenate(rec.flown_path) if rec.flown_path else np.zeros((0, 3))
    ref = np.concatenate(rec.reference_path) if rec.reference_path else np.zeros((0, 3))
    r.log("world/reference_path", rr.LineStrips3D([ref], colors=[[255, 200, 0]], radii=0.0008), static=True)
    for log in rec.flight_logs:
        rots = Rotation.from_quat(log.quat_xyzw).as_matrix() if len(log.t) else []
        for i in range(0, len(log.t), every):
            r.set_time("sim_time", duration=float(log.t[i]))
            r.log("world/vehicle", rr.Transform3D(translation=log.position[i], mat3x3=rots[i]))
            rl.log_scalar(r, "metrics/tracking_error_m", log.tracking_error[i])
    r.log("world/vehicle/body", rr.Boxes3D(half_sizes=[[0.055, 0.055, 0.01]], colors=[[40, 40, 40]]), static=True)
    for (view, frame), row in zip(rec.frames, rec.steps):
        r.set_time("step", sequence=row.step)
        r.set_time("sim_time", duration=float(row.sim_time_s))
        k = frame.intrinsics
        rl.log_camera(r, "world/camera", frame.cam_to_world, k.fx, k.fy, k.width, k.height, static=False)
        rl.log_depth(r, "world/camera/depth", frame.depth)
        pts, leaf = frame.points_world()
        pts = _thin(pts[leaf >= 0], 0.002)
        # one entity per capture: the viewer shows every capture up to the current time (accumulated)
        r.log(f"world/observed/capture_{row.step:02d}", rr.Points3D(pts, radii=0.0008, colors=[[40, 200, 90]]))
        upto = flown[: int(np.sum([len(p) for p in rec.flown_path[: row.step + 1]]))]
        r.log("world/flown_path", rr.LineStrips3D([upto], colors=[[0, 160, 255]], radii=0.0008))
        for name in ("coverage", "f1", "budget_used", "hpr_render_iou"):
            if getattr(row, name) is not None:
                rl.log_scalar(r, f"metrics/{name}", getattr(row, name))
    r.disconnect()
