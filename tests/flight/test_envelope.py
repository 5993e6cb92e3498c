"""The vehicle's envelope: a box at the right heading, kept clear along routes."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from leafnbv.flight.envelope import (COARSE_VOXEL, Envelope, box_gaps, coarse_tree, envelope_of, headings_along,
                                     route_clear, turn_fractions)
from leafnbv.flight.route_plan import box_clear, turning_chain
from leafnbv.flight.routing import Obstacle
from leafnbv.flight.trajectory import Waypoint
from leafnbv.scenarios.cli.plant_jobs import BUNDLED_PLANT
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.mission.geometry import mission_geometry
from leafnbv.sim.plant.io import read_plant
from leafnbv.sim.vehicles import hummingbird


def test_the_envelope_reaches_the_camera_and_grows_with_the_tilt():
    p = hummingbird()
    env = envelope_of(p)
    assert env.half_extent[0] == pytest.approx(max(p.collision_half_extent[0], p.camera_offset[0] + 0.03))
    assert env.half_extent[1] == pytest.approx(p.collision_half_extent[1])
    tilt = math.atan2(p.max_accel, 9.81)
    assert env.margin == pytest.approx(max(env.half_extent[:2]) * math.sin(tilt) + 0.01)
    import dataclasses

    assert envelope_of(dataclasses.replace(p, max_accel=2 * p.max_accel)).margin > env.margin


def test_box_gaps_turn_with_the_heading():
    """A point 0.30 m ahead of a 0.2 x 0.1 box is 0.10 m off heading along x, 0.20 m off heading along y."""
    tree = cKDTree(np.array([[0.30, 0.0, 0.0]]))
    at = np.zeros((2, 3))
    g = box_gaps(tree, at, np.array([0.0, math.pi / 2]), (0.2, 0.1, 0.05))
    np.testing.assert_allclose(g, [0.10, 0.20], atol=1e-12)
    assert np.isinf(box_gaps(tree, np.array([[5.0, 0, 0]]), np.zeros(1), (0.2, 0.1, 0.05))).all()


def test_a_route_is_clear_only_if_the_box_keeps_its_margin():
    """A wall of points beside a straight route: the box passes at 0.1 m lateral half-width; the wall at 0.13 m
    is clear by 0.03 m, enough for a 0.01 m margin but not for 0.05 m."""
    xs = np.arange(-0.5, 0.5, 0.002)
    wall = np.stack([xs, np.full_like(xs, 0.13), np.zeros_like(xs)], 1)
    coarse = coarse_tree(wall)
    path = np.array([[-0.3, 0.0, 0.0], [0.3, 0.0, 0.0]])
    slack = math.sqrt(3) * COARSE_VOXEL  # the coarse tree's allowance
    assert route_clear(path, 0.0, 0.0, coarse, Envelope((0.2, 0.1, 0.05), 0.03 - slack - 1e-3))
    assert not route_clear(path, 0.0, 0.0, coarse, Envelope((0.2, 0.1, 0.05), 0.05))
    # turned side-on (yaw 90 degrees) the 0.2 m half-length faces the wall: not clear at any margin
    assert not route_clear(path, math.pi / 2, math.pi / 2, coarse, Envelope((0.2, 0.1, 0.05), 0.0))


def test_routes_turn_where_the_legs_turn():
    pts = [np.zeros(3), np.array([1.0, 0, 0]), np.array([2.0, 0, 0]), np.array([3.0, 0, 0])]
    a, b = Waypoint(pts[0], 0.0, 0.0), Waypoint(pts[-1], 1.0, 0.2)
    chain = turning_chain(a, b, pts)
    np.testing.assert_allclose([w.yaw for w in chain], headings_along(np.array(pts), 0.0, 1.0))
    assert [w.yaw for w in chain] == [0.0, 0.0, 1.0, 1.0]  # turned on the inner points, arrives turned
    np.testing.assert_allclose(turn_fractions(3), [0.0, 1.0, 1.0])
    # the short way round: from 170 to -170 degrees is +20 degrees
    assert headings_along(np.zeros((2, 3)), math.radians(170), math.radians(-170))[-1] == pytest.approx(
        math.radians(190))


def test_a_cross_plant_route_keeps_the_body_box_off_the_bundled_plant():
    geo = mission_geometry(MissionScenario(), read_plant(BUNDLED_PLANT))
    env = geo.envelope
    assert (geo.body_clear >= env.margin).all()  # at the flown standoff every view is reachable
    plan = geo.route([3, 19])
    assert box_clear(plan.legs, geo.obstacle, env)
    # the same legs with a box reaching 0.15 m farther forward, into the standoff, would hit: not vacuous
    long = Envelope((env.half_extent[0] + 0.15, env.half_extent[1], env.half_extent[2]), env.margin)
    assert not box_clear(plan.legs, Obstacle.from_points(geo.obstacle.tree.data), long)
