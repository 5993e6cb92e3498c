"""Legs for a sequence of stops: collision-safe routes between them, flown as one smooth Ruckig chain.

A *stop* is a body waypoint where the vehicle must hold (a view, where the
camera captures).  Between two stops :func:`~leafnbv.flight.routing.route`
finds a path clear of the plant (straight, or an arc around it).  The
vehicle flies through that path's inner points without stopping: each
segment is a jerk-limited leg that ends with the velocity
:func:`~leafnbv.flight.trajectory.pass_through_speeds` gives there, so the
chain is one trajectory whose velocity and acceleration are continuous, at
rest only at the stops.  A smooth chain cuts the corners of the polyline a
little; it is sampled and must keep the same clearance from the plant that
routing kept (``min(clearance, 0.95 x the end points' own)``), or its
pass-through speeds are lowered until it does (at worst, rest at every
point).  Heading and gimbal pitch stay those of the departing stop until the
last segment, which turns them to the arriving stop's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.flight.envelope import Envelope, box_gaps, route_clear, turn_fractions, yaw_step
from leafnbv.flight.routing import Obstacle, RoutingParams, route
from leafnbv.flight.smooth import smooth_legs
from leafnbv.flight.trajectory import Leg, Limits, TrajectoryError, Waypoint, plan_chain
from leafnbv.sim.quadrotor import QuadParams

MERGE_DISTANCE = 1e-3
"""Metres: consecutive route points closer than this are one point (an arc starts where its view is)."""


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
    """The travel limits a vehicle's figures allow (checked: :func:`~leafnbv.flight.limits.check_limits`)."""
    from leafnbv.flight.limits import check_limits

    check_limits(p)
    return Limits(p.max_speed, p.max_accel, p.max_jerk, p.max_yaw_rate)


def _reference_clearance(legs: list[Leg], obstacle: Obstacle, dt: float = 0.01) -> float:
    pts = np.vstack([leg.sample(dt).position for leg in legs])
    return float(obstacle.tree.query(pts, k=1)[0].min())


def box_clear(legs: list, obstacle: Obstacle, env: Envelope, dt: float = 0.02) -> bool:
    """Whether the envelope at the legs' sampled reference and heading keeps its margin from every point."""
    for leg in legs:
        smp = leg.sample(dt)
        if (box_gaps(obstacle.tree, smp.position, smp.yaw, env.half_extent, env.margin) < env.margin).any():
            return False
    return True


def smooth_chain(a: Waypoint, b: Waypoint, path: np.ndarray, limits: Limits, obstacle: Obstacle | None = None,
                 need: float = 0.0, envelope: Envelope | None = None) -> list:
    """Legs from stop ``a`` through the inner points of ``path`` (K, 3) to stop ``b``, clear by ``need`` metres.

    One smooth trajectory (:func:`~leafnbv.flight.smooth.smooth_legs`) if one can be timed within the
    limits and its reference keeps ``need`` (and, given the vehicle's ``envelope``, that stays clear too),
    else rest-to-rest legs along the polyline, turning on its inner points.
    """
    pts = [np.asarray(a.position, float)]
    for q in np.asarray(path, float)[1:-1]:
        if np.linalg.norm(q - pts[-1]) > MERGE_DISTANCE:
            pts.append(q)
    if np.linalg.norm(np.asarray(b.position, float) - pts[-1]) <= MERGE_DISTANCE and len(pts) > 1:
        pts.pop()
    pts.append(np.asarray(b.position, float))
    if len(pts) > 2:
        try:
            legs = smooth_legs(a, b, np.array(pts), limits)
        except TrajectoryError:  # no timing of the smooth path kept the limits: fly the polyline instead
            legs = None
        if legs is not None and (obstacle is None or (
                _reference_clearance(legs, obstacle) >= need
                and (envelope is None or box_clear(legs, obstacle, envelope)))):
            return legs
    return plan_chain(turning_chain(a, b, pts), limits)


def turning_chain(a: Waypoint, b: Waypoint, pts: list) -> list[Waypoint]:
    """Rest-to-rest waypoints ``a``, the inner points of ``pts``, ``b``: heading and gimbal turn from ``a``'s to
    ``b``'s over the inner points (:func:`~leafnbv.flight.envelope.turn_fractions`: on the arc, away from the
    plant), so the last leg arrives already turned (a wide body turning beside the plant sweeps its corners
    into the leaves)."""
    if len(pts) <= 2:
        return [a, b]
    f = turn_fractions(len(pts))
    dyaw = yaw_step(a.yaw, b.yaw)
    return [a] + [Waypoint(q, a.yaw + fk * dyaw, a.pitch + fk * (b.pitch - a.pitch))
                  for q, fk in zip(pts[1:-1], f[1:-1])] + [b]


def plan_route(stops: list[Waypoint], obstacle: Obstacle, limits: Limits,
               routing: RoutingParams = RoutingParams(), envelope: Envelope | None = None) -> RoutePlan:
    """Collision-safe legs from ``stops[0]`` through every stop in order, at rest only at the stops.

    With the vehicle's ``envelope`` (:mod:`~leafnbv.flight.envelope`) every route keeps the body's box, at the
    heading it will have there, clear of the plant: routed by it, and a smooth route checked against it.
    """
    legs, ends = [], []
    for a, b in zip(stops[:-1], stops[1:]):
        accept = None if envelope is None else (
            lambda path, a=a, b=b: route_clear(path, a.yaw, b.yaw, obstacle.coarse, envelope))
        path = route(a.position, b.position, obstacle, routing, accept)
        d_end = float(obstacle.tree.query(np.vstack([a.position, b.position]), k=1)[0].min())
        legs.extend(smooth_chain(a, b, path, limits, obstacle, min(routing.clearance, 0.95 * d_end), envelope))
        ends.append(len(legs) - 1)
    return RoutePlan(tuple(stops), tuple(legs), tuple(ends))
