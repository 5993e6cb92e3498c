"""What a mission and its MAVLink export share: the model, candidates, vehicle, obstacle and routed costs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.flight.routing import Obstacle, RoutingParams, routed_distances
from leafnbv.flight.trajectory import Waypoint, camera_waypoint
from leafnbv.planner.views import CandidateSet, quarter_cylinder
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.sim.plant.cloud import PLANT_CLASSES, PlantCloud
from leafnbv.sim.quadrotor import QuadParams, preset


@dataclass(frozen=True, eq=False)
class MissionGeometry:
    """Attributes: ``model`` the planner's cloud; ``waypoints`` the body waypoint of each candidate;
    ``routed`` (M, M) metres of collision-safe route between candidates' body positions."""

    model: PlantCloud
    cands: CandidateSet
    vehicle: QuadParams
    obstacle: Obstacle
    routing: RoutingParams
    waypoints: tuple[Waypoint, ...]
    routed: np.ndarray


def mission_geometry(s: MissionScenario, cloud: PlantCloud) -> MissionGeometry:
    model = cloud.crop_classes(PLANT_CLASSES)
    model = model.voxel_downsample(s.plant.voxel) if s.plant.voxel else model
    cands = quarter_cylinder(*model.bounds(), s.views)
    vehicle = preset(s.vehicle.preset, max_speed=s.vehicle.max_speed, max_accel=s.vehicle.max_accel,
                     max_jerk=s.vehicle.max_jerk)
    obstacle = Obstacle.from_points(model.points, cands.centre[:2])
    rparams = RoutingParams(clearance=s.routing.clearance)
    wps = tuple(camera_waypoint(v.position, v.forward, vehicle.camera_offset) for v in cands.views)
    routed = routed_distances(np.array([w.position for w in wps]), obstacle, rparams)
    return MissionGeometry(model, cands, vehicle, obstacle, rparams, wps, routed)
