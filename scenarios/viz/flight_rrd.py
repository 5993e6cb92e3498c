"""The Rerun recording of ``leafnbv fly-route``: the plant, reference and flown paths, the vehicle over sim time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from leafnbv.flight.fly import FlightLog
from leafnbv.flight.route_plan import RoutePlan
from leafnbv.scenarios.viz import rerun as rl
from leafnbv.scenarios.viz.blueprints import eye_for, flight_blueprint
from leafnbv.sim.plant.cloud import PlantCloud


def log_flight(path: Path, model: PlantCloud, log: FlightLog, plan: RoutePlan, every: int = 8) -> None:
    """Rerun: the plant, reference and flown paths (static, whole), and the vehicle pose over ``sim_time``."""
    import rerun as rr

    lo, hi = model.bounds()
    centre = 0.5 * (lo + hi)
    ref = np.concatenate([leg.sample(0.05).position for leg in plan.legs])
    reach = float(np.max(np.linalg.norm(ref[:, :2] - centre[:2], axis=1))) if len(ref) else 0.3
    rec = rl.open_recording("leafnbv-fly-route", path, blueprint=flight_blueprint(*eye_for(centre, ref, reach)))
    rl.log_leaf_classes(rec, model.n_leaves)
    rl.log_plant(rec, model.points, model.leaf_index)
    rec.log("world/reference_path", rr.LineStrips3D([ref], colors=[rl.REFERENCE], radii=0.0006), static=True)
    rec.log("world/flown_path", rr.LineStrips3D([log.position], colors=[rl.FLOWN], radii=0.0012), static=True)
    rots = Rotation.from_quat(log.quat_xyzw).as_matrix() if len(log.t) else []
    for k in range(0, len(log.t), every):
        rec.set_time("sim_time", duration=float(log.t[k]))
        rec.log("world/vehicle", rr.Transform3D(translation=log.position[k], mat3x3=rots[k]))
        rl.log_scalar(rec, "metrics/tracking_error_m", log.tracking_error[k])
    rec.log("world/vehicle/body", rr.Boxes3D(half_sizes=[[0.04, 0.04, 0.008]], colors=[rl.VEHICLE], radii=0.0015),
            static=True)
    rl.log_series_style(rec, {"metrics/tracking_error_m": ("tracking error (m)", rl.FLOWN)})
    rec.disconnect()
