"""The quadrotor in pybullet: hover, tracking, motor-lag robustness, wind, collisions, tracking-error status."""

import dataclasses

import numpy as np
import pytest

from leafnbv.flight.control import Gains, GeometricController, Reference, design_gains
from leafnbv.flight.fly import COLLISION, DIVERGED, OK, TIMEOUT, TRACKING_ERROR, FlightStatus, FlyParams, fly
from leafnbv.flight.trajectory import Limits, Waypoint, plan_chain, plan_leg
from leafnbv.scenarios.mission.record import MissionStatus
from leafnbv.sim.quadrotor import QuadrotorBody, drag_body, rotor_wrench
from leafnbv.sim.vehicles import crazyflie, hummingbird
from leafnbv.sim.wind import Wind, WindParams
from leafnbv.sim.world import SimWorld

P = crazyflie()
PRESETS = {"crazyflie": crazyflie(), "hummingbird": hummingbird()}


def run_reference(ref_fn, seconds, p=P, wind=WindParams(), seed=0, ctl=None):
    """Fly a reference function t -> Reference; returns (t, positions, references)."""
    with SimWorld() as w:
        w.add_ground(0.0)
        start = ref_fn(0.0).position
        q = QuadrotorBody(w, p, start, wind=wind, rng=np.random.default_rng(seed))
        ctl = ctl or GeometricController(p)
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


def test_hover_rotor_speed_balances_weight_and_sourced_thrust_to_weight():
    for p, ttw in ((P, 1.95), (PRESETS["hummingbird"], 9.13)):  # RotorPy's k_f and w_max
        thrust, torque = rotor_wrench(np.full(4, p.hover_speed), p)
        assert thrust == pytest.approx(p.mass * 9.81)
        np.testing.assert_allclose(torque, 0, atol=1e-12)
        assert p.thrust_to_weight == pytest.approx(ttw, abs=0.01)
    assert P.motor_tau == 0.072  # RotorPy / Bitcraze, not the old 0.03 s guess
    # the Hummingbird carries the D405 (Intel: 60 g), within the AscTec's 200 g payload
    assert PRESETS["hummingbird"].payload_mass == 0.060 and PRESETS["hummingbird"].mass == pytest.approx(0.56)


def test_hover_holds_within_millimetres():
    hold = np.array([0.1, -0.2, 0.5])
    t, p, _ = run_reference(lambda t: Reference(hold, np.zeros(3), np.zeros(3), 0.4), 5.0)
    assert np.linalg.norm(p[t > 3.0] - hold, axis=1).max() < 0.002


@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize("factor", [0.5, 1.0, 2.0])
def test_stable_from_half_to_twice_the_sourced_motor_lag(name, factor):
    """Gains designed for the sourced tau; the motors really lag factor x tau; a 0.5 m Ruckig leg, then hover."""
    base = PRESETS[name]
    p = dataclasses.replace(base, motor_tau=base.motor_tau * factor)
    a, b = Waypoint(np.array([0, 0, 1.0])), Waypoint(np.array([0.5, 0, 1.0]), yaw=0.5)
    with SimWorld() as w:
        w.add_ground(0.0)
        q = QuadrotorBody(w, p, a.position)
        log = fly(w, q, [plan_leg(a, b)], GeometricController(base))
    assert log.status == OK
    assert log.tracking_error.max() < 0.03
    assert np.linalg.norm(log.position[-1] - b.position) < 0.01


def test_design_keeps_the_loop_damped_and_the_old_gains_were_not():
    from leafnbv.flight.control import LAG_RANGE, MIN_DAMPING, min_damping

    taus = [f * P.motor_tau for f in LAG_RANGE]
    assert min_damping(design_gains(P), P.motor_tau, taus, 1 / 240) >= MIN_DAMPING
    old = Gains(kp=30, kv=10, ki=0, kr=1100, kw=60, lead=1.0)  # the hand-tuned gains of before
    assert min_damping(old, P.motor_tau, taus, 1 / 240) < 0  # unstable at the sourced lag


def test_circle_tracked_within_stated_error():
    rad, period, c = 0.2, 6.0, np.array([0, 0, 0.5])
    om = 2 * np.pi / period

    def ref(t):
        ph = om * t
        return Reference(c + rad * np.array([np.cos(ph), np.sin(ph), 0]), rad * om * np.array([-np.sin(ph), np.cos(ph), 0]),
                         -rad * om**2 * np.array([np.cos(ph), np.sin(ph), 0]), 0.0)

    t, p, r = run_reference(ref, 2 * period, PRESETS["hummingbird"])
    err = np.linalg.norm(p - r, axis=1)[t > 2.0]
    assert err.max() < 0.005  # 0.21 m/s on a 0.2 m circle: within 5 mm


def test_wind_is_air_velocity_acting_through_drag():
    p = PRESETS["hummingbird"]
    w = np.full(4, p.hover_speed)
    np.testing.assert_allclose(drag_body(w, np.zeros(3), p), 0)  # moving with the air: no force
    f = drag_body(w, np.array([1.0, 0, 0]), p)
    assert f[0] == pytest.approx(-(4 * p.hover_speed * p.rotor_drag[0] + p.parasitic_drag[0]))  # RotorPy's model
    # seeded Dryden-type gusts: same seed same air, stationary standard deviation as asked
    a, b, c = (Wind(WindParams(gust_sigma=(0.5, 0.5, 0.5)), np.random.default_rng(s)) for s in (3, 3, 4))
    air_a = np.array([a.step(1 / 240) for _ in range(24000)])
    air_b = np.array([b.step(1 / 240) for _ in range(10)])
    assert np.array_equal(air_a[:10], air_b) and not np.array_equal(air_b, c.step(1 / 240))
    assert air_a.std(0) == pytest.approx([0.5] * 3, rel=0.15)


@pytest.mark.parametrize("integral", [True, False])
def test_steady_wind_legs_finish_with_integral_action(integral):
    p = PRESETS["hummingbird"]
    gains = design_gains(p) if integral else dataclasses.replace(design_gains(p), ki=0.0)
    a, b = Waypoint(np.array([0, 0, 1.0])), Waypoint(np.array([0.3, 0, 1.0]))
    with SimWorld() as w:
        w.add_ground(0.0)
        q = QuadrotorBody(w, p, a.position, wind=WindParams(mean=(0.0, 2.0, 0.0)))
        log = fly(w, q, [plan_leg(a, b)], GeometricController(p, gains), FlyParams(settle_timeout=3.0))
    # 2 m/s of air pushes ~0.5 N on the Hummingbird: 3 cm of steady offset without the integral
    assert log.status == (OK if integral else TIMEOUT)


def test_fly_reports_flown_vs_planned_and_collisions():
    hb = PRESETS["hummingbird"]
    with SimWorld() as w:
        w.add_ground(0.0)
        q = QuadrotorBody(w, hb, [0, 0, 0.5])
        wps = [Waypoint(np.array([0, 0, 0.5])), Waypoint(np.array([0.3, 0, 0.5])), Waypoint(np.array([0.3, 0.2, 0.55]))]
        log = fly(w, q, plan_chain(wps), GeometricController(hb))
    assert log.status == OK
    assert log.planned_length == pytest.approx(0.3 + np.hypot(0.2, 0.05))
    assert log.planned_length <= log.flown_length < 1.1 * log.planned_length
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


def test_tracking_error_above_the_threshold_is_its_own_status():
    p = PRESETS["hummingbird"]
    a, b = Waypoint(np.array([0, 0, 1.0])), Waypoint(np.array([1.0, 0, 1.0]))
    fast = Limits(velocity=2.0, acceleration=6.0, jerk=29.0)
    with SimWorld() as w:
        q = QuadrotorBody(w, p, a.position)
        log = fly(w, q, [plan_leg(a, b, fast)], GeometricController(p), FlyParams(max_tracking_error=0.01))
    assert log.status == TRACKING_ERROR and "above 0.010 m" in log.hit
    assert 0.01 < log.tracking_error[-1] < 0.02
    # every flight status is a mission status of the same name (the mission maps them by value)
    assert {s.value for s in FlightStatus} - {"OK"} <= {s.value for s in MissionStatus}


def test_holding_a_few_millimetres_above_the_ground_is_no_collision():
    """Regression (issue 22, 1): pybullet lists speculative contact points (shapes still ~6 mm apart, no force);
    fly() took them for a touch and a landing at touchdown height ended COLLISION: ground."""
    from leafnbv.scenarios.mission.geometry import touchdown_height

    hb = PRESETS["hummingbird"]
    z = touchdown_height(hb)  # the lowest of the body's box and the camera's case 5 mm above the plane
    with SimWorld() as w:
        w.add_ground(0.0005)  # the plane's top at 0
        q = QuadrotorBody(w, hb, [0, 0, z])
        at = Waypoint(np.array([0, 0, z]))
        log = fly(w, q, [plan_leg(at, Waypoint(np.array([0.002, 0, z])))], GeometricController(hb))
        speculative = w.pb.getContactPoints(bodyA=q.uid, physicsClientId=w.client)
    assert speculative and min(cp[8] for cp in speculative) > 0  # what pybullet lists: apart, yet listed
    assert log.status == OK, log.hit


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
