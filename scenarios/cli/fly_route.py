"""``leafnbv fly-route``: fly a given sequence of candidate views around a plant, planned against flown.

The candidates, vehicle and routes come from a mission scenario (the demo's
by default), so a fly-route flies exactly the views a mission would.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from leafnbv.errors import LeafnbvError
from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import FlightLog, FlyParams, fly
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.mission.geometry import mission_geometry
from leafnbv.sim.plant.cloud import PlantCloud
from leafnbv.sim.quadrotor import QuadrotorBody
from leafnbv.sim.world import SimWorld


def fly_route(cloud: PlantCloud, sequence, scenario: MissionScenario = MissionScenario(), rrd: Path | None = None,
              fly_params: FlyParams = FlyParams()) -> tuple[dict, FlightLog]:
    """Build the world, fly the views in ``sequence``, report planned vs flown; optionally record to Rerun."""
    t0 = time.perf_counter()
    geo = mission_geometry(scenario, cloud)
    sequence = [int(i) for i in sequence]
    bad = [i for i in sequence if not 0 <= i < len(geo.cands)]
    if bad or len(sequence) < 2:
        raise LeafnbvError(f"--views needs at least two indices in 0..{len(geo.cands) - 1}, got {sequence}")
    plan = geo.route(sequence)
    chords = [geo.chord(a, b) for a, b in zip(sequence[:-1], sequence[1:])]
    t_plan = time.perf_counter() - t0
    with SimWorld() as world:
        world.load_plant(cloud)
        start = plan.stops[0]
        body = QuadrotorBody(world, geo.vehicle, start.position, start.yaw)
        body.set_gimbal(start.pitch)
        t1 = time.perf_counter()
        log = fly(world, body, list(plan.legs), GeometricController(geo.vehicle), fly_params,
                  settle_after=set(plan.stop_leg_end))
        t_fly = time.perf_counter() - t1
    per_view = []
    first = 0
    for k, end in enumerate(plan.stop_leg_end):
        reps = log.legs[first:end + 1]
        first = end + 1
        if not reps:
            break
        per_view.append({"from": sequence[k], "to": sequence[k + 1], "chord_m": chords[k],
                         "planned_m": float(sum(r.planned_length for r in reps)),
                         "flown_m": float(sum(r.flown_length for r in reps)), "legs": len(reps),
                         "max_tracking_error_m": float(max(r.max_tracking_error for r in reps))})
    summary = {
        "status": str(log.status), "hit": log.hit, "views": sequence,
        "chord_m": float(sum(chords)), "planned_m": plan.planned_length,
        "flown_m": log.flown_length, "sim_seconds": log.duration,
        "rms_tracking_error_m": float(np.sqrt(np.mean(log.tracking_error**2))) if len(log.t) else float("nan"),
        "max_tracking_error_m": float(log.tracking_error.max()) if len(log.t) else float("nan"),
        "real_time_factor": log.duration / t_fly if t_fly > 0 else float("nan"),
        "seconds_planning": t_plan, "per_view": per_view,
    }
    if rrd is not None:
        from leafnbv.scenarios.viz.flight_rrd import log_flight

        log_flight(rrd, geo.model, log, plan)
    return summary, log


def with_plant_file(s: MissionScenario, path) -> MissionScenario:
    """``s`` flying the plant in ``path``."""
    return dataclasses.replace(s, plant=dataclasses.replace(s.plant, file=str(path)))
