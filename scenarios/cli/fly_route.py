"""Flying a given route of candidate views around a plant: ``leafnbv fly-route``."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import FlightLog, FlyParams, fly
from leafnbv.flight.routing import Obstacle, RoutingParams, route
from leafnbv.flight.trajectory import Leg, Limits, Waypoint, camera_waypoint, plan_chain
from leafnbv.planner.views import CandidateSet, quarter_cylinder
from leafnbv.sim.plant.cloud import PLANT_CLASSES, TABLE, PlantCloud
from leafnbv.sim.quadrotor import QuadParams, QuadrotorBody, crazyflie
from leafnbv.sim.world import SimWorld


@dataclass(frozen=True, eq=False)
class RoutePlan:
    """Legs for a sequence of views; ``view_leg_end[k]`` is the index of the leg that arrives at view k+1."""

    waypoints: tuple[Waypoint, ...]
    legs: tuple[Leg, ...]
    view_leg_end: tuple[int, ...]
    chord_lengths: tuple[float, ...]
    """Straight-line distance between consecutive views' camera positions, metres (the paper's cost)."""


def limits_of(p: QuadParams) -> Limits:
    return Limits(p.max_speed, p.max_accel, p.max_jerk, p.max_yaw_rate)


def plan_views(cands: CandidateSet, sequence, obstacle: Obstacle, vehicle: QuadParams,
               routing: RoutingParams = RoutingParams()) -> RoutePlan:
    """Collision-safe Ruckig legs visiting ``sequence`` (view indices) in order."""
    views = [cands.views[i] for i in sequence]
    wps = [camera_waypoint(v.position, v.forward, vehicle.camera_offset) for v in views]
    legs, ends, chords = [], [], []
    lim = limits_of(vehicle)
    for a, b, va, vb in zip(wps[:-1], wps[1:], views[:-1], views[1:]):
        path = route(a.position, b.position, obstacle, routing)
        n = len(path)
        # heading and gimbal change along the route; intermediate points keep the start's until the last leg
        chain = [a] + [Waypoint(path[k], a.yaw, a.pitch) for k in range(1, n - 1)] + [b]
        legs.extend(plan_chain(chain, lim))
        ends.append(len(legs) - 1)
        chords.append(float(np.linalg.norm(vb.position - va.position)))
    return RoutePlan(tuple(wps), tuple(legs), tuple(ends), tuple(chords))


def fly_route(cloud: PlantCloud, sequence, vehicle: QuadParams = crazyflie(), rrd: Path | None = None,
              fly_params: FlyParams = FlyParams()) -> tuple[dict, FlightLog]:
    """Build the world, fly the views in ``sequence``, report planned vs flown; optionally record to Rerun."""
    t0 = time.perf_counter()
    model = cloud.crop_classes(PLANT_CLASSES)
    cands = quarter_cylinder(*model.bounds())
    bad = [i for i in sequence if not 0 <= i < len(cands)]
    if bad or len(sequence) < 2:
        raise ValueError(f"--views needs at least two indices in 0..{len(cands) - 1}, got {list(sequence)}")
    obstacle = Obstacle.from_points(model.points, cands.centre[:2])
    plan = plan_views(cands, sequence, obstacle, vehicle)
    t_plan = time.perf_counter() - t0
    with SimWorld() as world:
        world.load_plant(cloud.crop_classes(PLANT_CLASSES + (TABLE,)))
        start = plan.waypoints[0]
        body = QuadrotorBody(world, vehicle, start.position, start.yaw)
        body.set_gimbal(start.pitch)
        t1 = time.perf_counter()
        log = fly(world, body, list(plan.legs), GeometricController(vehicle), fly_params, settle_after=set(plan.view_leg_end))
        t_fly = time.perf_counter() - t1
    per_view = []
    first = 0
    for k, end in enumerate(plan.view_leg_end):
        reps = log.legs[first:end + 1]
        first = end + 1
        if not reps:
            break
        per_view.append({"from": int(sequence[k]), "to": int(sequence[k + 1]), "chord_m": plan.chord_lengths[k],
                         "planned_m": float(sum(r.planned_length for r in reps)),
                         "flown_m": float(sum(r.flown_length for r in reps)), "legs": len(reps),
                         "max_tracking_error_m": float(max(r.max_tracking_error for r in reps))})
    summary = {
        "status": log.status, "hit": log.hit, "views": [int(i) for i in sequence],
        "chord_m": float(sum(plan.chord_lengths)), "planned_m": float(sum(leg.planned_length for leg in plan.legs)),
        "flown_m": log.flown_length, "sim_seconds": log.duration,
        "rms_tracking_error_m": float(np.sqrt(np.mean(log.tracking_error**2))) if len(log.t) else float("nan"),
        "max_tracking_error_m": float(log.tracking_error.max()) if len(log.t) else float("nan"),
        "real_time_factor": log.duration / t_fly if t_fly > 0 else float("nan"),
        "seconds_planning": t_plan, "per_view": per_view,
    }
    if rrd is not None:
        log_flight(rrd, model, log, plan)
    return summary, log


def log_flight(path: Path, model: PlantCloud, log: FlightLog, plan: RoutePlan, every: int = 8) -> None:
    """Rerun: the plant, reference and flown paths, and the vehicle pose over ``sim_time``."""
    import rerun as rr

    from leafnbv.scenarios.viz import rerun as rl
    from leafnbv.flight.control import quat_to_rot

    rec = rl.open_recording("leafnbv-fly-route", path)
    rl.log_plant(rec, model.points, model.leaf_index)
    ref = np.concatenate([leg.sample(0.05).position for leg in plan.legs])
    rec.log("world/reference_path", rr.LineStrips3D([ref], colors=[[255, 200, 0]], radii=0.001), static=True)
    rec.log("world/flown_path", rr.LineStrips3D([log.position], colors=[[0, 160, 255]], radii=0.001), static=True)
    for k in range(0, len(log.t), every):
        rec.set_time("sim_time", duration=float(log.t[k]))
        rec.log("world/vehicle", rr.Transform3D(translation=log.position[k], mat3x3=quat_to_rot(log.quat_xyzw[k])))
        rl.log_scalar(rec, "metrics/tracking_error_m", log.tracking_error[k])
    rec.log("world/vehicle/body", rr.Boxes3D(half_sizes=[[0.055, 0.055, 0.01]], colors=[[40, 40, 40]]), static=True)
    rec.disconnect()
