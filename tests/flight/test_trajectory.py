"""Ruckig legs: straight, rest to rest, norms within limits; yaw the short way; routing around a plant."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafnbv.flight.routing import Obstacle, RoutingError, RoutingParams, min_clearance, path_length, route
from leafnbv.flight.trajectory import Limits, Waypoint, plan_chain, plan_leg, wrap_angle

vec = st.tuples(*[st.floats(-1, 1)] * 3)


@settings(max_examples=40, deadline=None)
@given(vec, vec, st.floats(-3, 3), st.floats(-3, 3))
def test_leg_is_straight_rest_to_rest_and_within_norm_limits(a, b, ya, yb):
    a, b = np.array(a), np.array(b)
    lim = Limits(velocity=0.5, acceleration=1.0, jerk=4.0)
    leg = plan_leg(Waypoint(a, ya), Waypoint(b, yb), lim)
    s = leg.sample(0.01)
    np.testing.assert_allclose(s.position[0], a, atol=1e-9)
    np.testing.assert_allclose(s.position[-1], b, atol=1e-6)
    assert np.linalg.norm(s.velocity[0]) < 1e-9 and np.linalg.norm(s.velocity[-1]) < 1e-6
    assert np.linalg.norm(s.velocity, axis=1).max() <= lim.velocity * (1 + 1e-6)
    assert np.linalg.norm(s.acceleration, axis=1).max() <= lim.acceleration * (1 + 1e-6)
    d = b - a
    if np.linalg.norm(d) > 1e-3:  # every sample on the segment
        u = d / np.linalg.norm(d)
        off = (s.position - a) - np.outer((s.position - a) @ u, u)
        assert np.abs(off).max() < 1e-6
    assert leg.planned_length == pytest.approx(np.linalg.norm(d))
    assert wrap_angle(s.yaw[-1] - yb) == pytest.approx(0.0, abs=1e-6)
    if len(s.yaw) > 1:
        assert np.abs(np.diff(s.yaw)).max() <= np.pi / 2  # no unwrapping jump


def test_yaw_takes_the_short_way_round():
    leg = plan_leg(Waypoint(np.zeros(3), 3.0), Waypoint(np.array([0.1, 0, 0]), -3.0))
    s = leg.sample(0.01)
    assert s.yaw.max() - s.yaw.min() < 0.3  # 2 pi - 6 = 0.28 rad, not 6 rad


def test_chain_duration_adds_up():
    wps = [Waypoint(np.array(p, float)) for p in ([0, 0, 0], [0.2, 0, 0], [0.2, 0.2, 0.1])]
    legs = plan_chain(wps)
    assert len(legs) == 2 and all(leg.duration > 0 for leg in legs)


def ring_plant(r=0.2, n=2000, seed=0):
    """A cylinder of points about the z axis, radius r, z in [0, 0.2]."""
    rng = np.random.default_rng(seed)
    th, rr, z = rng.uniform(0, 2 * np.pi, n), r * np.sqrt(rng.random(n)), rng.uniform(0, 0.2, n)
    return np.c_[rr * np.cos(th), rr * np.sin(th), z]


def test_blocked_chord_is_routed_around_the_plant():
    obs = Obstacle.from_points(ring_plant(), axis_xy=(0, 0))
    a, b = np.array([0.3, 0, 0.1]), np.array([0, 0.3, 0.1])  # chord passes 0.21 m from the axis
    assert min_clearance(np.vstack([a, b]), obs) < 0.06
    path = route(a, b, obs, RoutingParams(clearance=0.06))
    assert len(path) > 2
    assert min_clearance(path, obs) >= 0.06 * 0.999 or min_clearance(path, obs) >= 0.95 * 0.1
    assert path_length(path) > np.linalg.norm(b - a)
    np.testing.assert_allclose(path[0], a)
    np.testing.assert_allclose(path[-1], b)


def test_clear_chord_stays_straight_and_impossible_route_raises():
    obs = Obstacle.from_points(ring_plant(), axis_xy=(0, 0))
    a, b = np.array([0.5, 0, 0.1]), np.array([0.5, 0.2, 0.1])
    assert len(route(a, b, obs)) == 2
    gx, gz = np.meshgrid(np.linspace(-3, 3, 300), np.linspace(-1, 1, 100))
    wall = Obstacle.from_points(np.c_[gx.ravel(), np.full(gx.size, 0.15), gz.ravel()], axis_xy=(0, 0.15))
    with pytest.raises(RoutingError, match="no route"):
        route(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.3, 0.0]), wall)
