"""Smooth routed flight (one trajectory through the routing points), flyable limits, vehicle size against its URDF."""

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from leafnbv import ASSETS_DIR
from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import OK, fly
from leafnbv.flight.limits import VehicleLimitError, check_limits, max_acceleration
from leafnbv.flight.route_plan import limits_of, plan_route
from leafnbv.flight.routing import Obstacle, RoutingParams, min_clearance, route
from leafnbv.flight.trajectory import Waypoint, plan_chain
from leafnbv.sim.quadrotor import QuadrotorBody
from leafnbv.sim.vehicles import crazyflie, hummingbird
from leafnbv.sim.world import SimWorld

HB = hummingbird()


def ring_plant(r=0.2, n=3000, seed=0):
    """A cylinder of points about the z axis, radius r, z in [0, 0.2]."""
    rng = np.random.default_rng(seed)
    th, rr, z = rng.uniform(0, 2 * np.pi, n), r * np.sqrt(rng.random(n)), rng.uniform(0, 0.2, n)
    return np.c_[rr * np.cos(th), rr * np.sin(th), z]


def routed(clearance=0.1):
    obs = Obstacle.from_points(ring_plant(), axis_xy=(0, 0))
    a, b = Waypoint(np.array([0.33, 0, 0.1]), np.pi), Waypoint(np.array([0, 0.33, 0.1]), -np.pi / 2)
    rp = RoutingParams(clearance=clearance)
    return obs, a, b, rp, plan_route([a, b], obs, limits_of(HB), rp)


def test_a_routed_arc_is_one_smooth_trajectory_within_the_limits():
    obs, a, b, rp, plan = routed()
    legs = plan.legs
    assert len(legs) > 2 and plan.stop_leg_end == (len(legs) - 1,)
    # it flies through the routing points: moving at every inner leg end, at rest at the stops
    assert all(np.linalg.norm(leg.end_velocity) > 0.02 for leg in legs[:-1])
    assert np.linalg.norm(legs[-1].end_velocity) == 0
    smp = [leg.sample(0.002) for leg in legs]
    for x, y in zip(smp[:-1], smp[1:]):  # velocity and acceleration continuous where legs join
        np.testing.assert_allclose(x.velocity[-1], y.velocity[0], atol=1e-9)
        np.testing.assert_allclose(x.acceleration[-1], y.acceleration[0], atol=1e-9)
    v = np.vstack([s.velocity for s in smp])
    acc = np.vstack([s.acceleration for s in smp])
    lim = limits_of(HB)
    assert np.linalg.norm(v, axis=1).max() <= lim.velocity * 1.01
    assert np.linalg.norm(acc, axis=1).max() <= lim.acceleration * 1.01
    pos = np.vstack([s.position for s in smp])
    np.testing.assert_allclose(pos[0], a.position, atol=1e-9)
    np.testing.assert_allclose(pos[-1], b.position, atol=1e-6)
    assert min_clearance(pos, obs) >= 0.1 - 1e-3  # the routing clearance (the ends are 0.13 m from the ring)
    # the smooth path is no longer than the routed polyline, and quicker than stopping at each point
    poly = route(a.position, b.position, obs, rp)
    assert plan.planned_length <= np.linalg.norm(np.diff(poly, axis=0), axis=1).sum()
    rest = plan_chain([a] + [Waypoint(p, a.yaw, a.pitch) for p in poly[1:-1]] + [b], limits_of(HB))
    assert sum(leg.duration for leg in legs) < 0.7 * sum(leg.duration for leg in rest)


def test_smooth_route_is_flown_within_three_percent_of_plan():
    obs, a, b, rp, plan = routed()
    with SimWorld() as w:
        w.add_ground(0.0)
        q = QuadrotorBody(w, HB, a.position, a.yaw)
        log = fly(w, q, list(plan.legs), GeometricController(HB), settle_after=set(plan.stop_leg_end))
    assert log.status == OK
    assert log.flown_length <= 1.03 * log.planned_length
    assert np.all(np.diff(log.t) > 0)  # one continuous reference: no instant recorded twice
    assert all(np.isnan(r.settle_time) for r in log.legs[:-1]) and log.legs[-1].settle_time >= 0.25 - 2 / 240


def test_limits_the_vehicle_cannot_fly_are_rejected_naming_the_limit():
    check_limits(HB)
    check_limits(crazyflie())
    # the 35 degree tilt cap alone would allow 6.9 m/s^2 sideways; the Crazyflie's thrust allows 5.5
    assert max_acceleration(crazyflie()) == pytest.approx(9.81 * (0.8 * crazyflie().thrust_to_weight - 1))
    for key, value in (("max_accel", 8.0), ("max_speed", 8.3), ("max_jerk", 500.0), ("max_speed", -1.0)):
        with pytest.raises(VehicleLimitError, match=key):
            check_limits(dataclasses.replace(HB, **{key: value}))


def test_a_scenario_with_an_unflyable_limit_names_the_key(tmp_path):
    from leafnbv.scenarios.config.mission import load_scenario
    from leafnbv.scenarios.config.schema import ConfigError

    with pytest.raises(ConfigError, match=r"\[vehicle\] max_accel = 8 m/s\^2 is more than the hummingbird"):
        load_scenario("scenarios/demo.toml", ["vehicle.max_accel=8.0"])


@pytest.mark.parametrize("make", [crazyflie, hummingbird])
def test_the_urdf_collision_box_and_gimbal_match_the_figures(make):
    p = make()
    root = ET.parse(ASSETS_DIR / p.urdf).getroot()
    box = root.find("link[@name='base_link']/collision/geometry/box")
    np.testing.assert_allclose([float(x) / 2 for x in box.get("size").split()], p.collision_half_extent, atol=1e-4)
    joint = root.find("joint[@name='gimbal_pitch']/origin")
    np.testing.assert_allclose([float(x) for x in joint.get("xyz").split()], p.camera_offset, atol=1e-4)
    # the box spans the rotor discs (arm / sqrt 2 + rotor radius), and body_radius is its half-diagonal
    assert p.collision_half_extent[0] == pytest.approx(p.arm / np.sqrt(2) + p.rotor_radius)
    assert p.body_radius == pytest.approx(np.hypot(*p.collision_half_extent[:2]))


def test_our_body_flies_like_rotorpys_with_the_same_figures():
    """RotorPy 3.0's Multirotor (the reference simulator) and our pybullet body, same figures and controller."""
    pytest.importorskip("rotorpy")
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("fidelity", ASSETS_DIR.parent / "benchmarks" / "fidelity.py")
    if spec is None or not (ASSETS_DIR.parent / "benchmarks" / "fidelity.py").exists():
        pytest.skip("benchmarks/ is not installed with the package")
    fid = importlib.util.module_from_spec(spec)
    sys.modules["fidelity"] = fid
    spec.loader.exec_module(fid)
    fid.HOLD = 1.0
    leg = plan_chain([Waypoint(fid.START), Waypoint(fid.START + [0.2, 0, 0])], limits_of(HB))[0]
    ours = np.array([r[1] for r in fid.fly_ours(HB, HB, "leg", leg)])
    theirs = np.array([r[1] for r in fid.fly_rotorpy(HB, HB, "leg", leg, True)])
    assert len(ours) == len(theirs)
    assert np.abs(ours - theirs).max() < 1e-3  # within a millimetre over the whole leg and hover


def test_a_route_whose_smooth_timing_fails_is_flown_rest_to_rest(monkeypatch):
    """Regression: a smooth path that no timing kept within the limits ended the mission in a TrajectoryError."""
    import leafnbv.flight.route_plan as rp
    from leafnbv.flight.trajectory import Limits, TrajectoryError, Waypoint

    def untimable(*a, **k):
        raise TrajectoryError("no timing of a 0.5 m path keeps the limits")

    monkeypatch.setattr(rp, "smooth_legs", untimable)
    a, b = Waypoint(np.zeros(3)), Waypoint(np.array([0.4, 0.0, 0.0]))
    path = np.array([[0.0, 0, 0], [0.1, 0.1, 0], [0.3, 0.1, 0], [0.4, 0, 0]])
    legs = rp.smooth_chain(a, b, path, Limits())
    assert len(legs) == 3 and all(np.allclose(leg.at(leg.duration)[1], 0) for leg in legs)  # at rest at each point
