"""The quadrotor in pybullet: hover, step and circle tracking, collisions, flown length, determinism."""

import numpy as np
import pytest

from leafnbv.flight.control import GeometricController, Reference
from leafnbv.flight.fly import COLLISION, DIVERGED, OK, fly
from leafnbv.flight.trajectory import Waypoint, plan_chain, plan_leg
from leafnbv.sim.quadrotor import QuadrotorBody, WindParams, crazyflie, rotor_wrench
from leafnbv.sim.world import SimWorld

P = crazyflie()


def run_reference(ref_fn, seconds, wind=WindParams(), seed=0):
    """Fly a reference function t -> Reference; returns (t, positions, references)."""
    with SimWorld() as w:
        w.add_ground(0.0)
        start = ref_fn(0.0).position
        q = QuadrotorBody(w, P, start, wind=wind, rng=np.random.default_rng(seed))
        ctl = GeometricController(P)
        dt = w.params.timestep
        ts, ps, rs = [], [], []
        for k in range(int(seconds / dt)):
            t = k * dt
            s = q.state()
            ref = ref_fn(t)
            ts.append(t)
            ps.append(s.position)
            rs.append(ref.position)
            q.apply(ctl.command(s, ref), s.rotation, s.velocity, dt)
            w.pb.stepSimulation(physicsClientId=w.client)
    return np.array(ts), np.array(ps), np.array(rs)


def test_hover_rotor_speed_balances_weight():
    thrust, torque = rotor_wrench(np.full(4, P.hover_speed), P)
    assert thrust == pytest.approx(P.mass * 9.81)
    np.testing.assert_allclose(torque, 0, atol=1e-12)
    assert P.w_max / P.hover_speed == pytest.approx(np.sqrt(2.25))


def test_hover_holds_within_millimetres():
    hold = np.array([0.1, -0.2, 0.5])
    t, p, _ = run_reference(lambda t: Reference(hold, np.zeros(3), np.zeros(3), 0.4), 6.0)
    late = t > 2.0
    assert np.linalg.norm(p[late] - hold, axis=1).max() < 0.002


def test_step_leg_tracked_within_a_centimetre():
    leg = plan_leg(Waypoint(np.array([0, 0, 0.5])), Waypoint(np.array([0.3, 0.1, 0.6]), yaw=1.0))

    def ref(t):
        p, v, a, yaw, yr, _ = leg.at(t)
        return Reference(p, v, a, yaw, yr)

    t, p, r = run_reference(ref, leg.duration + 2.0)
    err = np.linalg.norm(p - r, axis=1)
    assert err.max() < 0.01
    assert np.linalg.norm(p[-1] - [0.3, 0.1, 0.6]) < 0.002


def test_circle_tracked_within_stated_error():
    rad, period, c = 0.2, 6.0, np.array([0, 0, 0.5])
    om = 2 * np.pi / period

    def ref(t):
        ph = om * t
        return Reference(c + rad * np.array([np.cos(ph), np.sin(ph), 0]), rad * om * np.array([-np.sin(ph), np.cos(ph), 0]),
                         -rad * om**2 * np.array([np.cos(ph), np.sin(ph), 0]), 0.0)

    t, p, r = run_reference(ref, 2 * period)
    err = np.linalg.norm(p - r, axis=1)[t > 1.0]
    assert err.max() < 0.005  # 0.21 m/s on a 0.2 m circle: within 5 mm


def test_wind_is_seeded():
    hold = np.array([0.0, 0.0, 0.5])
    f = lambda t: Reference(hold, np.zeros(3), np.zeros(3), 0.0)
    _, a, _ = run_reference(f, 2.0, WindParams(sigma=0.01), seed=3)
    _, b, _ = run_reference(f, 2.0, WindParams(sigma=0.01), seed=3)
    _, c, _ = run_reference(f, 2.0, WindParams(sigma=0.01), seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.linalg.norm(a[-1] - hold) > 1e-4  # the gust moved it


def test_fly_reports_flown_vs_planned_and_collisions():
    with SimWorld() as w:
        w.add_ground(0.0)
        q = QuadrotorBody(w, P, [0, 0, 0.5])
        wps = [Waypoint(np.array([0, 0, 0.5])), Waypoint(np.array([0.3, 0, 0.5])), Waypoint(np.array([0.3, 0.2, 0.55]))]
        log = fly(w, q, plan_chain(wps), GeometricController(P))
    assert log.status == OK
    assert log.planned_length == pytest.approx(0.3 + np.hypot(0.2, 0.05))
    assert log.planned_length <= log.flown_length < 1.05 * log.planned_length
    assert all(r.settle_time >= 0.25 - 2 / 240 for r in log.legs)  # at least the dwell
    assert len(log.t) == len(log.position) == len(log.tracking_error)
    # a wall in the way: the flight stops with what was hit
    with SimWorld() as w:
        w.add_ground(0.0)
        pb = w.pb
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.01, 0.3, 0.3], physicsClientId=w.client)
        wall = pb.createMultiBody(0, col, basePosition=[0.15, 0, 0.5], physicsClientId=w.client)
        q = QuadrotorBody(w, P, [0, 0, 0.5])
        log = fly(w, q, plan_chain(wps[:2]), GeometricController(P))
    assert log.status == COLLISION and log.hit == f"body {wall}"
    assert log.position[-1][0] < 0.15


def test_descending_into_the_ground_is_a_collision_and_a_dead_controller_diverges():
    with SimWorld() as w:
        w.add_ground(0.0)
        q = QuadrotorBody(w, P, [0, 0, 0.3])
        log = fly(w, q, [plan_leg(Waypoint(np.array([0, 0, 0.3])), Waypoint(np.array([0, 0, -0.1])))], GeometricController(P))
    assert log.status == COLLISION and log.hit == "ground"

    class Dead:
        def command(self, state, reference):
            return np.zeros(4)

    with SimWorld() as w:
        q = QuadrotorBody(w, P, [0, 0, 2.0])
        log = fly(w, q, [plan_leg(Waypoint(np.array([0, 0, 2.0])), Waypoint(np.array([0.1, 0, 2.0])))], Dead())
    assert log.status == DIVERGED
