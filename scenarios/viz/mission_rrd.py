"""The mission's Rerun recording, written after the flight from the mission record (never inside physics).

Timelines: ``sim_time`` (seconds of simulation) and ``step``.  Step ``k`` is
capture ``k`` and every flight that ended at or before it (the flight that led
there); step ``n`` (one past the last capture) holds the flights after the last
capture (the return and the landing) and the final values of the curves,
which are those of ``summary.json``.  Every row carries both timelines.

Each flight segment is logged once, in pieces of about a second, and each
capture's observed points only where no earlier capture put one (2 mm
voxels): the file grows linearly with the mission.  The blueprint
(:func:`~leafnbv.scenarios.viz.blueprints.mission_blueprint`) shows those
entities accumulated up to the time cursor.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from leafnbv.cells import point_cell_codes, sorted_contains, sorted_merge
from leafnbv.scenarios.viz import rerun as rl
from leafnbv.scenarios.viz.blueprints import eye_for, mission_blueprint

OBSERVED_VOXEL = 0.002
"""Metres: an observed point is logged when its 2 mm voxel holds none logged before."""
PIECE_S = 1.0
"""Seconds of flight per logged path piece."""
SERIES = {
    "metrics/coverage": ("coverage (leaf points observed)", (90, 210, 90)),
    "metrics/f1": ("F1", (240, 240, 240)),
    "metrics/budget_used": ("budget used", rl.VEHICLE),
    "metrics/hpr_render_iou": ("HPR/render IoU at the view", (190, 120, 255)),
    "metrics/tracking_error_m": ("tracking error (m)", rl.FLOWN),
}


def flight_steps(rec) -> list[int]:
    """Per flight log, the step it belongs to: the first capture at or after its end (``len(rec.steps)`` if
    none)."""
    times = np.array([s.sim_time_s for s in rec.seen.steps], float)
    ends = [float(log.t[-1]) if len(log.t) else -np.inf for log in rec.flight.flight_logs]
    return [int(np.searchsorted(times, e - 1e-9, side="left")) for e in ends]


def final_values(rec) -> dict[str, float]:
    """The curves' values after the mission, as ``summary.json`` states them (budget over the closed tour)."""
    out = {"budget_used": rec.charged / rec.setup.budget}
    if rec.seen.steps:
        last = rec.seen.steps[-1]
        out["coverage"] = last.coverage
        if last.f1 is not None:
            out["f1"] = last.f1
            pts, _ = rec.seen.reconstruction
            ref = rec.scene.reference_points
            if rec.seen.final is not None and len(pts) and ref is not None and len(ref):
                # the pipeline's reconstruction (fused, re-registered) once the mission ended, as summary.json
                from leafnbv.scenarios.evaluation.metrics import f1_score

                out["f1"] = f1_score(pts, ref, rec.setup.scenario.metrics.f1_tolerance).f1
    return out


class _NewVoxels:
    """Remembers occupied voxels; :meth:`keep` says which points fall in none seen before."""

    def __init__(self, voxel: float):
        self.voxel, self.seen = voxel, np.zeros(0, np.int64)

    def keep(self, pts: np.ndarray) -> np.ndarray:
        if len(pts) == 0:
            return np.zeros(0, bool)
        key = point_cell_codes(pts, self.voxel)
        _, first = np.unique(key, return_index=True)
        mask = np.zeros(len(pts), bool)
        mask[first] = True
        mask &= ~sorted_contains(self.seen, key)
        self.seen = sorted_merge(self.seen, np.sort(key[mask]))
        return mask


def reach(rec) -> float:
    """Metres: the horizontal distance from the plant's axis that the recording must frame, the candidate
    cylinder's radius or, farther out, the body's flown path (its centre flies behind the camera; the path
    starts and ends on the home pad outside the cylinder, so a mission that flew frames its pad)."""
    c = np.asarray(rec.setup.cands.centre, float)[:2]
    flown = [log.position[:, :2] for log in rec.flight.flight_logs if len(log.t)]
    far = max((float(np.linalg.norm(p - c, axis=1).max()) for p in flown), default=0.0)
    return max(float(rec.setup.cands.radius), far)


def _log_static(r, rec, far: float) -> None:
    """Plant, scene (its ground reaching ``far`` metres, :func:`reach`), meshes, candidates, vehicle, styles."""
    import rerun as rr

    model, cands = rec.seen.planner_cloud, rec.setup.cands
    rl.log_leaf_classes(r, model.n_leaves)
    rl.log_scene(r, rec.scene.scenery, rec.scene.ground_z, cands.centre, half_extent=1.3 * far)
    rl.log_plant(r, model.points, model.leaf_index, leaf_color=rl.GREY_PLANT)
    verts, tris, cols = [], [], []
    for k, m in enumerate(rec.scene.leaf_meshes):
        if m.method != "none":
            tris.append(np.asarray(m.triangles) + sum(len(v) for v in verts))
            verts.append(np.asarray(m.vertices))
            cols.append(np.tile(rl.LEAF_PALETTE[k % len(rl.LEAF_PALETTE)], (len(m.vertices), 1)))
    if verts:
        r.log("world/leaf_meshes", rr.Mesh3D(vertex_positions=np.vstack(verts), triangle_indices=np.vstack(tris),
                                             vertex_colors=np.vstack(cols)), static=True)
    r.log("world/candidates", rr.Points3D(cands.positions, radii=0.003, colors=[rl.CANDIDATE],
                                          labels=[f"view {i}" for i in range(len(cands))], show_labels=False),
          static=True)
    r.log("world/vehicle/body", rr.Boxes3D(half_sizes=[[0.04, 0.04, 0.008]], colors=[rl.VEHICLE], radii=0.0015),
          static=True)
    r.log("world/vehicle/heading", rr.Arrows3D(vectors=[[0.06, 0.0, 0.0]], colors=[rl.VEHICLE], radii=0.002),
          static=True)
    rl.log_series_style(r, SERIES)


def _legend(rec) -> str:
    fin = final_values(rec)
    f1 = f"{fin['f1']:.3f}" if "f1" in fin else "n/a"
    return (f"## {rec.setup.plant_name}: {rec.outcome.status}\n\n{len(rec.seen.steps)} views captured, budget used "
            f"{100 * fin['budget_used']:.1f} % (closed tour), F1 {f1}.\n\n"
            "* grey points: the plant model; coloured points: what the camera observed, by leaf\n"
            "* magenta frustum: the camera at the current capture; white points: candidate views\n"
            "* cyan line: the body's flown path up to the time cursor (its reference, yellow, is hidden: "
            "it lies within millimetres)\n"
            "* orange box: the vehicle; brown: table, terracotta: pot\n\n"
            "Step k = capture k and the flight that led there; the last step is the return and landing.\n"
            "Leaf meshes and the depth image's 3D points are hidden: switch them on in the blueprint panel.")


def _log_flight(r, log, step: int, every: int) -> None:
    import rerun as rr

    if not len(log.t):
        return
    rots = Rotation.from_quat(log.quat_xyzw).as_matrix()
    idx = np.unique(np.r_[np.arange(0, len(log.t), every), len(log.t) - 1])
    dt = float(np.median(np.diff(log.t))) if len(log.t) > 1 else 1.0
    per_piece = max(2, int(round(PIECE_S / (dt * every))))
    last_piece = 0
    for j, i in enumerate(idx):
        r.set_time("step", sequence=step)
        r.set_time("sim_time", duration=float(log.t[i]))
        r.log("world/vehicle", rr.Transform3D(translation=log.position[i], mat3x3=rots[i]))
        rl.log_scalar(r, "metrics/tracking_error_m", log.tracking_error[i])
        if j - last_piece >= per_piece or j == len(idx) - 1:
            sl = idx[last_piece: j + 1]
            if len(sl) >= 2:
                r.log("world/flown_path", rr.LineStrips3D([log.position[sl]], colors=[rl.FLOWN], radii=0.0008))
                r.log("world/reference_path", rr.LineStrips3D([log.reference[sl]], colors=[rl.REFERENCE],
                                                              radii=0.0007))
            last_piece = j


def _log_capture(r, row, frame, order: int, fresh: _NewVoxels) -> None:
    import rerun as rr

    r.set_time("step", sequence=row.step)
    r.set_time("sim_time", duration=float(row.sim_time_s))
    rl.log_camera(r, "world/camera", frame.cam_to_world, frame.intrinsics)
    rl.log_frame_images(r, "world/camera", frame)
    pts, leaf = frame.points_world()
    keep = leaf >= 0
    pts, leaf = pts[keep], leaf[keep]
    new = fresh.keep(pts)
    r.log("world/observed", rr.Points3D(pts[new], class_ids=rl.leaf_class_ids(leaf[new]), radii=0.0012))
    r.log("world/visited", rr.Points3D([frame.cam_to_world[:3, 3]], radii=0.005, colors=[rl.CAMERA],
                                       labels=[str(order)], show_labels=False))
    for name in ("coverage", "f1", "budget_used", "hpr_render_iou"):
        if getattr(row, name) is not None:
            rl.log_scalar(r, f"metrics/{name}", getattr(row, name))


def log_mission(rec, path: Path, every: int = 12) -> None:
    """Write the recording of ``rec`` (a MissionRecord) to ``path``, with its blueprint.

    ``every``: the vehicle's pose is logged every ``every`` physics steps (240 Hz / 12 = 20 Hz).
    """
    import rerun as rr

    far = reach(rec)
    # framed on the cylinder and the flown path; 0.75 x the farthest reach still holds the pad in view
    eye, target = eye_for(rec.setup.cands.centre, rec.setup.cands.positions, max(rec.setup.cands.radius, 0.75 * far))
    r = rl.open_recording("leafnbv-mission", path, blueprint=mission_blueprint(eye, target))
    _log_static(r, rec, far)
    r.log("legend", rr.TextDocument(_legend(rec), media_type="text/markdown"), static=True)
    n = len(rec.seen.steps)
    by_step = flight_steps(rec)
    fresh = _NewVoxels(OBSERVED_VOXEL)
    for k in range(n + 1):
        for log, s in zip(rec.flight.flight_logs, by_step):
            if s == k:
                _log_flight(r, log, k, every)
        if k < n:
            _, frame = rec.seen.frames[k]
            _log_capture(r, rec.seen.steps[k], frame, k + 1, fresh)
    if n:
        r.set_time("step", sequence=n)
        end = [float(log.t[-1]) for log in rec.flight.flight_logs if len(log.t)]
        r.set_time("sim_time", duration=max(end + [rec.seen.steps[-1].sim_time_s]))
        for name, v in final_values(rec).items():
            rl.log_scalar(r, f"metrics/{name}", v)
    r.disconnect()
