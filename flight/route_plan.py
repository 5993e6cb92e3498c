"""Legs for a sequence of stops: collision-safe routes between them, flown as Ruckig legs.

A *stop* is a body waypoint where the vehicle must hold (a view, where the
camera captures).  Between two stops :func:`~leafnbv.flight.routing.route`
finds a path clear of the plant (straight, or an arc around it); each
segment of that path is a jerk-limited leg.  Heading and gimbal pitch stay
those of the departing stop until the last segment, which turns them to the
arriving stop's.
"""

from __future__ import annotations

from dataclasses import dataclass

from leafnbv.flight.routing import Obstacle, RoutingParams, route
from leafnbv.flight.trajectory import Leg, Limits, Waypoint, plan_chain
from leafnbv.sim.quadrotor import QuadParams


@dataclass(frozen=True, eq=False)
class RoutePlan:
    """Legs visiting ``stops`` in order; ``stop_leg_end[k]`` is the index of the leg that arrives at stop k+1."""

    stops: tuple[Waypoint, ...]
    legs: tuple[Leg, ...]
    stop_leg_end: tuple[int, ...]

    @property
    def planned_length(self) -> float:
        """Metres of reference path over all legs."""
        return float(sum(leg.planned_length for leg in self.legs))


def limits_of(p: QuadParams) -> Limits:
    """The travel limits a vehicle's figures allow."""
    return Limits(p.max_speed, p.max_accel, p.max_jerk, p.max_yaw_rate)


def plan_route(stops: list[Waypoint], obstacle: Obstacle, limits: Limits,
               routing: RoutingParams = RoutingParams()) -> RoutePlan:
    """Collision-safe legs from ``stops[0]`` through every stop in order."""
    legs, ends = [], []
    for a, b in zip(stops[:-1], stops[1:]):
        path = route(a.position, b.position, obstacle, routing)
        chain = [a] + [Waypoint(p, a.yaw, a.pitch) for p in path[1:-1]] + [b]
        legs.extend(plan_chain(chain, limits))
        ends.append(len(legs) - 1)
    return RoutePlan(tuple(stops), tuple(legs), tuple(ends))
