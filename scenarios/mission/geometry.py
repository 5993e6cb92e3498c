"""What a mission, a fly-route and a MAVLink export share: the model, candidates, vehicle, obstacle and routes.

Built once per (scenario, plant) by :func:`mission_geometry`, so every
command that flies or exports candidate views plans over the same views,
with the same vehicle and the same collision-safe routes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.flight.route_plan import RoutePlan, limits_of, plan_route
from leafnbv.flight.routing import Obstacle, RoutingParams, routed_distances
from leafnbv.flight.trajectory import Limits, Waypoint, camera_waypoint
from leafnbv.planner.views import CandidateSet, quarter_cylinder
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.sim.plant.cloud import PLANT_CLASSES, PlantCloud
from leafnbv.sim.quadrotor import QuadParams, preset


@dataclass(frozen=True, eq=False)
class MissionGeometry:
    """The fixed geometry of a mission.

    Attributes:
        model: the planner's cloud (plant classes, voxel-downsampled), metres, world.
        cands: the candidate views of ``model``.
        vehicle: the vehicle's figures (the scenario's preset and limits).
        obstacle: the plant as routing sees it.
        routing: routing parameters.
        waypoints: the body waypoint that puts the camera at each candidate, in candidate order.
        routed: (M, M) float64 metres of collision-safe route between the candidates' body positions.
    """

    model: PlantCloud
    cands: CandidateSet
    vehicle: QuadParams
    obstacle: Obstacle
    routing: RoutingParams
    waypoints: tuple[Waypoint, ...]
    routed: np.ndarray

    @property
    def limits(self) -> Limits:
        return limits_of(self.vehicle)

    def route(self, sequence) -> RoutePlan:
        """Collision-safe Ruckig legs visiting the candidates ``sequence`` (indices) in order."""
        return plan_route([self.waypoints[i] for i in sequence], self.obstacle, self.limits, self.routing)

    def chord(self, a: int, b: int) -> float:
        """Straight-line distance between two candidates' camera positions, metres (the paper's cost)."""
        return float(np.linalg.norm(self.cands.views[b].position - self.cands.views[a].position))


def _model(s: MissionScenario, cloud: PlantCloud) -> PlantCloud:
    model = cloud.crop_classes(PLANT_CLASSES)
    return model.voxel_downsample(s.plant.voxel) if s.plant.voxel else model


def mission_geometry(s: MissionScenario, cloud: PlantCloud, obstacle_cloud: PlantCloud | None = None) -> MissionGeometry:
    """The geometry of scenario ``s`` on the full labelled ``cloud`` (metres, world); routing keeps away from
    ``obstacle_cloud`` instead when given (a planner that plans on a prior, flying near the true plant)."""
    model = _model(s, cloud)
    cands = quarter_cylinder(*model.bounds(), s.views)
    vehicle = preset(s.vehicle.preset, max_speed=s.vehicle.max_speed, max_accel=s.vehicle.max_accel,
                     max_jerk=s.vehicle.max_jerk)
    solid = model if obstacle_cloud is None or obstacle_cloud is cloud else _model(s, obstacle_cloud)
    obstacle = Obstacle.from_points(solid.points, cands.centre[:2])
    rparams = RoutingParams(clearance=s.routing.clearance)
    wps = tuple(camera_waypoint(v.position, v.forward, vehicle.camera_offset) for v in cands.views)
    routed = routed_distances(np.array([w.position for w in wps]), obstacle, rparams)
    return MissionGeometry(model, cands, vehicle, obstacle, rparams, wps, routed)
