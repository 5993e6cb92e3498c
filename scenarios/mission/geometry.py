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
from leafnbv.scenarios.config.mission import VIEW_MARGIN, MissionScenario
from leafnbv.sim.plant.cloud import PLANT_CLASSES, PlantCloud
from leafnbv.sim.quadrotor import QuadParams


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
        view_clearance: metres; candidates whose ``body_clear`` is below this are not flown to.
        body_clear: (M,) float64 metres between each candidate's body and the plant: the gap from
            its collision box (level, at the waypoint's heading) when the clearances come from the
            vehicle, else the distance from its centre.
    """

    model: PlantCloud
    cands: CandidateSet
    vehicle: QuadParams
    obstacle: Obstacle
    routing: RoutingParams
    waypoints: tuple[Waypoint, ...]
    routed: np.ndarray
    view_clearance: float = 0.0
    body_clear: np.ndarray | None = None

    @property
    def limits(self) -> Limits:
        return limits_of(self.vehicle)

    def route(self, sequence) -> RoutePlan:
        """Collision-safe Ruckig legs visiting the candidates ``sequence`` (indices) in order."""
        return plan_route([self.waypoints[i] for i in sequence], self.obstacle, self.limits, self.routing,
                          self.vehicle.collision_half_extent)

    def chord(self, a: int, b: int) -> float:
        """Straight-line distance between two candidates' camera positions, metres (the paper's cost)."""
        return float(np.linalg.norm(self.cands.views[b].position - self.cands.views[a].position))


def mission_geometry(s: MissionScenario, cloud: PlantCloud) -> MissionGeometry:
    """The geometry of scenario ``s`` on the full labelled ``cloud`` (metres, world)."""
    model = cloud.crop_classes(PLANT_CLASSES)
    model = model.voxel_downsample(s.plant.voxel) if s.plant.voxel else model
    cands = quarter_cylinder(*model.bounds(), s.views)
    vehicle = s.vehicle.params()
    obstacle = Obstacle.from_points(model.points, cands.centre[:2])
    clearance, view_clearance = s.routing.resolved(vehicle)  # 0 in the scenario: from the vehicle's size
    rparams = RoutingParams(clearance=clearance)
    wps = tuple(camera_waypoint(v.position, v.forward, vehicle.camera_offset) for v in cands.views)
    centres = np.array([w.position for w in wps])
    if s.routing.view_clearance:
        body_clear = obstacle.tree.query(centres, k=1)[0]
    else:
        body_clear = np.array([box_gap(model.points, w, vehicle.collision_half_extent) for w in wps])
        view_clearance = VIEW_MARGIN
    routed = routed_distances(centres, obstacle, rparams)
    return MissionGeometry(model, cands, vehicle, obstacle, rparams, wps, routed, view_clearance, body_clear)


def box_gap(points: np.ndarray, at: Waypoint, half_extent) -> float:
    """Metres between ``points`` (N, 3) world and a level box of ``half_extent`` (body frame) at a waypoint
    (0 if a point is inside)."""
    p = np.asarray(points, float) - at.position
    c, s_ = np.cos(at.yaw), np.sin(at.yaw)
    local = np.abs(np.stack([c * p[:, 0] + s_ * p[:, 1], -s_ * p[:, 0] + c * p[:, 1], p[:, 2]], 1))
    out = np.maximum(local - np.asarray(half_extent, float), 0.0)
    return float(np.sqrt((out**2).sum(1)).min()) if len(p) else float("inf")
