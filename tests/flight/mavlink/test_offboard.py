"""Streamed setpoints (flight/mavlink/offboard.py): the reference they make, the flavours' OFFBOARD / GUIDED
rules, and DO_CHANGE_SPEED."""

import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from leafnbv.flight.mavlink.companion_link import MASK_POSITION_ONLY  # noqa: E402
from leafnbv.flight.mavlink.frames import enu_to_ned  # noqa: E402
from leafnbv.flight.mavlink.link import MavlinkRejected  # noqa: E402
from leafnbv.flight.mavlink.offboard import Sample, StreamedLeg  # noqa: E402
from leafnbv.flight.trajectory import Limits, Waypoint, plan_leg  # noqa: E402

from test_mavlink_vehicle import record_on_assignment, rig  # noqa: E402,F401 (rig: the fixture)

mav = mavutil.mavlink


def _s(t, p, v=(0, 0, 0), a=(0, 0, 0), yaw=0.0):
    return Sample(t, np.array(p, float), np.array(v, float), np.array(a, float), yaw, 0.0)


def test_streamed_leg_is_exact_on_a_cubic_open_until_a_sample_at_rest_and_held_after_it():
    # x(t) = t^3 - t (v = 3t^2 - 1): cubic Hermite between samples reproduces a cubic exactly
    x = lambda t: t**3 - t  # noqa: E731
    leg = StreamedLeg(_s(10.0, [x(0), 0, 0], [-1, 0, 0], [1e-3, 0, 0]), pitch=0.2)
    for t in (0.5, 1.0):
        assert leg.add(_s(10.0 + t, [x(t), 0, 0], [3 * t * t - 1, 0, 0], [6 * t, 0, 0]))
    assert leg.duration == float("inf") and not leg.ended  # no sample at rest yet: fly() must not settle
    p, v, a, yaw, _, pitch = leg.at(0.75)
    assert p[0] == pytest.approx(x(0.75), abs=1e-12) and pitch == 0.2
    assert v[0] == pytest.approx(3 * 0.75**2 - 1, abs=1e-12) and a[0] == pytest.approx(6 * 0.75, abs=1e-12)
    assert not leg.add(_s(10.5, [9, 9, 9]))  # older than the last: a late or repeated packet
    assert leg.add(_s(11.2, [0.5, 0, 0]))  # at rest: the stream has arrived
    assert leg.ended and leg.duration == pytest.approx(1.2)
    p, v, a, *_ = leg.at(5.0)
    assert np.allclose(p, [0.5, 0, 0]) and not v.any() and not a.any()
    assert not leg.add(_s(12.0, [1, 1, 1], [1, 0, 0]))  # nothing joins an ended stream


def test_a_lost_sample_on_a_constant_jerk_piece_changes_nothing_the_vehicle_flies():
    # regression: velocity and yaw were interpolated linearly between samples, so the reference over the gap a
    # lost sample leaves differed from the one with it (a demo leg: up to 0.7 mm/s, 0.6 mrad), the vehicle
    # settled at s1 some 30 um elsewhere and the companion's next choice could flip (test_companion)
    x = lambda t: 0.4 * t**3 - 0.3 * t**2 + 0.2 * t  # noqa: E731  a constant-jerk piece in x and in yaw
    dx = lambda t: 1.2 * t**2 - 0.6 * t + 0.2  # noqa: E731
    ddx = lambda t: 2.4 * t - 0.6  # noqa: E731

    def sample(t):
        return Sample(3.0 + t, np.array([x(t), 0.5 * x(t), 0.1]), np.array([dx(t), 0.5 * dx(t), 0.0]),
                      np.array([ddx(t), 0.5 * ddx(t), 0.0]), 0.3 + x(t), dx(t))

    def streamed(drop):
        ts = [k * 0.02 for k in range(11) if k not in drop]
        leg = StreamedLeg(sample(ts[0]), pitch=0.0)
        for t in ts[1:]:
            assert leg.add(sample(t))
        return leg

    full, gapped = streamed(set()), streamed({4, 5})  # 60 ms without a sample
    for t in np.arange(0.0, 0.2, 1 / 240):
        for got, want in zip(gapped.at(t)[:5], full.at(t)[:5]):
            assert np.allclose(got, want, rtol=0, atol=1e-12)
        p, v, a, yaw, yaw_rate, _ = full.at(t)
        assert np.allclose([p[0], v[0], a[0], yaw, yaw_rate], [x(t), dx(t), ddx(t), 0.3 + x(t), dx(t)], rtol=0, atol=1e-12)


def _stream_leg(r, leg, dt=0.02, base_ms=5000):
    """The reference of ``leg`` as position + velocity + acceleration setpoints, all at once."""
    n = int(np.floor(leg.duration / dt))
    times = [k * dt for k in range(n + 1)] + [leg.duration]
    for k, t in enumerate(times):
        p, v, a, yaw, yaw_rate, _ = leg.at(t)
        if k == len(times) - 1:
            v, a = np.zeros(3), np.zeros(3)
        r.gcs.mav.set_position_target_local_ned_send(base_ms + int(round(t * 1000)), 1, 1, mav.MAV_FRAME_LOCAL_NED, 0,
                                                     *map(float, enu_to_ned(p)), *map(float, enu_to_ned(v)),
                                                     *map(float, enu_to_ned(a)), float(np.pi / 2 - yaw), float(-yaw_rate))


def _keep_alive(r, p):
    n, e, d = enu_to_ned(np.asarray(p, float))
    r.gcs.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, MASK_POSITION_ONLY, float(n), float(e), float(d),
                                                 0, 0, 0, 0, 0, 0, float(np.pi / 2), 0)


def test_px4_offboard_needs_a_stream_then_follows_the_streamed_reference_and_fails_safe_when_it_stops(rig):
    r = rig(flavour="px4")
    r.link.arm()
    with pytest.raises(MavlinkRejected, match="TEMPORARILY_REJECTED"):
        r.link.set_mode("OFFBOARD")  # no setpoints yet
    assert any("no setpoint stream" in t for _, t in r.v.statustexts)
    start = r.position()
    for _ in range(3):
        _keep_alive(r, start)
    r.link.set_mode("OFFBOARD")
    assert r.v.mode.name == "OFFBOARD" and r.v.offboard.flights == 0  # keep-alives at the pad move nothing
    up = plan_leg(Waypoint(start, 0.0, 0.0), Waypoint(start + [0.2, 0.1, 0.3], 0.0, 0.0), Limits(0.5, 1.0, 4.0, 1.0))
    before = r.v.flight_seconds
    paths = len(r.v.path)  # (flight_seconds, paths, paths before) the moment a flight's ``flying`` clears
    seen = record_on_assignment(r.v.offboard, "flying", lambda old, new: new is False and r.v.offboard.flights,
                                lambda: (r.v.flight_seconds, len(r.v.path), paths))
    _stream_leg(r, up)
    r.wait(lambda: r.v.offboard.flights == 1 and not r.v.offboard.flying, what="the streamed leg flown")
    # the ground station's thread may look the moment ``flying`` clears: the leg's time and path are in by then
    assert seen and seen[0][0] > before and seen[0][1] == seen[0][2] + 1
    assert up.duration < r.v.flight_seconds - before < up.duration + 2.0  # the stream's timing, then settling
    path = np.vstack(r.v.path[-1:])
    ref = np.array([up.at(t)[0] for t in np.linspace(0, up.duration, 200)])
    gap = np.linalg.norm(path[:, None, :] - ref[None], axis=2).min(axis=1)
    assert gap.max() < 0.02  # the Crazyflie tracks the streamed reference within 2 cm on a 0.5 m/s climb
    assert np.linalg.norm(r.position() - up.end.position) < 0.01
    # the stream stops: PX4 leaves OFFBOARD for position mode (COM_OF_LOSS_T), with a STATUSTEXT
    r.wait(lambda: r.v.mode.name == "POSCTL", timeout=10, what="offboard loss failsafe")
    assert any("offboard setpoints lost" in t for _, t in r.v.statustexts)


def test_ardupilot_guided_holds_without_a_stream_and_drops_stale_samples(rig):
    r = rig(flavour="ardupilot")
    r.link.set_mode("GUIDED")  # no stream needed
    r.link.arm()
    r.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 0.3)
    r.wait(lambda: not r.v.landed and abs(r.position()[2] - 0.3) < 0.01 and r.v.pilot.takeoff_alt is None,
           what="take-off")
    here = r.position()
    over = plan_leg(Waypoint(here, 0.0, 0.0), Waypoint(here + [0.25, 0, 0], 0.0, 0.0), Limits(0.5, 1.0, 4.0, 1.0))
    _stream_leg(r, over)
    r.wait(lambda: r.v.offboard.flights == 1 and not r.v.offboard.flying, what="the streamed leg flown")
    end = r.position()
    _stream_leg(r, over)  # the same stream again (the same stamps): stale, not a new flight
    r.wait_vehicle_time(1.5)
    assert r.v.offboard.flights == 1 and np.linalg.norm(r.position() - end) < 1e-9
    assert r.v.mode.name == "GUIDED"  # ArduCopter stays in GUIDED without setpoints


def test_do_change_speed_sets_the_cruise_speed_below_the_vehicles_limit(rig):
    r = rig()
    top = r.v.max_limits.velocity
    r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 0.2)
    assert r.v.limits.velocity == pytest.approx(0.2)  # a float32 parameter
    r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 50.0)  # faster than the vehicle can: its own limit
    assert r.v.limits.velocity == top
    r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 0, 0.1)
    r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, -1)  # -1: no change
    assert r.v.limits.velocity == pytest.approx(0.1)
    r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, -2)  # -2: the default
    assert r.v.limits.velocity == top
    with pytest.raises(MavlinkRejected, match="UNSUPPORTED"):
        r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 2, 0.3)  # climb speed: no limit of its own here
    with pytest.raises(MavlinkRejected, match="DENIED"):
        r.link.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 0.0)
