"""The Rerun recording of ``leafnbv fly-route``: the plant, reference and flown paths, the vehicle over sim time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from leafnbv.flight.fly import FlightLog
from leafnbv.flight.route_plan import RoutePlan
from leafnbv.scenarios.viz import rerun as rl
from leafnbv.sim.plant.cloud import PlantCloud


def log_flight(path: Path, model: PlantCloud, log: FlightLog, plan: RoutePlan, every: int = 8) -> None:
    """Rerun: the plant, reference and flown paths, and the vehicle pose over ``sim_time``."""
    import rerun as rr

    rec = rl.open_recording("leafnbv-fly-route", path)
    rl.log_plant(rec, model.points, model.leaf_index)
    ref = np.concatenate([leg.sample(0.05).position for leg in plan.legs])
    rec.log("world/reference_path", rr.LineStrips3D([ref], colors=[[255, 200, 0]], radii=0.001), static=True)
    rec.log("world/flown_path", rr.LineStrips3D([log.position], colors=[[0, 160, 255]], radii=0.001), static=True)
    rots = Rotation.from_quat(log.quat_xyzw).as_matrix() if len(log.t) else []
    for k in range(0, len(log.t), every):
        rec.set_time("sim_time", duration=float(log.t[k]))
        rec.log("world/vehicle", rr.Transform3D(translation=log.position[k], mat3x3=rots[k]))
        rl.log_scalar(rec, "metrics/tracking_error_m", log.tracking_error[k])
    rec.log("world/vehicle/body", rr.Boxes3D(half_sizes=[[0.055, 0.055, 0.01]], colors=[[40, 40, 40]]), static=True)
    rec.disconnect()
