"""The companion's link (flight/mavlink/companion_link.py) against a simulated ArduCopter: a NAV_TAKEOFF re-sent
after a wall-clock timeout must not change what is flown."""

import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from leafnbv.flight.mavlink.companion_link import CompanionLink, CompanionParams  # noqa: E402
from leafnbv.flight.mavlink.link import MavlinkRejected  # noqa: E402
from leafnbv.flight.mavlink.modes import Behaviour  # noqa: E402

from test_mavlink_vehicle import ORIGIN, record_on_assignment, rig  # noqa: E402,F401 (rig: the fixture)

mav = mavutil.mavlink
NAN = float("nan")


def test_ardupilot_refuses_a_second_take_off_in_flight_and_flies_the_first_once(rig):
    r = rig(speed=1.0)  # paced: the climb takes its vehicle seconds of wall time, so the repeat comes mid-climb
    r.link.set_mode("GUIDED")
    r.link.arm()
    # (paths, flight_seconds) each time a flight phase ends
    seen = record_on_assignment(r.v.pilot, "phase", lambda old, new: new is None and old is not None,
                                lambda: (len(r.v.path), r.v.flight_seconds))
    r.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 0.3)
    r.wait(lambda: not r.v.landed and r.position()[2] > 0.1, what="climbing")
    with pytest.raises(MavlinkRejected, match="FAILED"):  # ArduCopter: "can't takeoff again!"
        r.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 0.3)
    r.wait(lambda: r.v.pilot.phase is None and abs(r.position()[2] - 0.3) < 0.01, what="the climb's end")
    assert len(r.v.path) == 1  # one take-off leg, never restarted from mid-air
    # this thread may look the moment the phase clears: the leg's path and time are in by then
    assert seen and seen[0][0] == 1 and seen[0][1] > 0.0
    assert any("already flying" in t for _, t in r.v.statustexts)


def test_the_companion_takes_off_once_when_the_first_take_off_ack_is_lost(rig):
    # regression: the companion re-sends a command after `command_timeout` wall seconds without its ACK; a
    # re-sent NAV_TAKEOFF reached a vehicle already climbing and restarted the climb from there (another flight
    # on a loaded machine).  Now the vehicle refuses it as ArduCopter does, and the companion, seeing the climb,
    # takes the refusal for the first copy's success.
    r = rig(speed=1.0, heartbeat_hz=10.0)  # the companion reads its mode and arming from HEARTBEATs
    send_ack = r.v.conn.mav.command_ack_send
    lost = []

    def ack(command, result, *rest):
        if command == mav.MAV_CMD_NAV_TAKEOFF and not lost:
            lost.append(result)  # the first NAV_TAKEOFF runs, its ACK never arrives
            return None
        return send_ack(command, result, *rest)

    r.v.conn.mav.command_ack_send = ack
    link = CompanionLink(r.gcs, 1, ORIGIN, CompanionParams(command_timeout=0.3))
    try:
        link.connect(10)
        link.set_mode(Behaviour.GUIDED)
        link.arm()
        link.take_off(0.25, np.array([0.0, 0.0, 0.25]))
    finally:
        link.close()
    assert lost == [mav.MAV_RESULT_ACCEPTED]
    assert (mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_RESULT_FAILED) in [(c, res) for _, c, res in link.tel.acks]  # the retry
    assert len(r.v.path) == 1 and abs(r.position()[2] - 0.25) < 0.01  # climbed once, to the height asked for


def test_a_streamed_flight_is_over_only_once_its_reference_has_ended_on_the_vehicle(rig):
    # regression: the companion judged arrival on position and speed alone, so a reference whose heading still
    # turned after its position had arrived (or a slow final approach) counted as arrived while the vehicle was
    # still flying it; the capture that followed was rendered mid-turn, at a pose that depended on timing
    from leafnbv.flight.trajectory import Limits, Waypoint, plan_leg

    # paced: the vehicle's clock is the wall clock, so "still flying" lasts long enough to see; the companion
    # reads its mode and arming from HEARTBEATs, ten a second here
    r = rig(speed=1.0, heartbeat_hz=10.0)
    link = CompanionLink(r.gcs, 1, ORIGIN)
    try:
        link.connect(10)
        link.set_mode(Behaviour.GUIDED)
        link.arm()
        link.take_off(0.25, np.array([0.0, 0.0, 0.25]))
        here, yaw0 = link.position(), link._yaw_now()
        turn = plan_leg(Waypoint(here, yaw0, 0.0), Waypoint(here + [0.02, 0, 0], yaw0 + 1.5, 0.0), Limits(0.5, 1.0, 4.0, 1.5))
        assert turn._ang.duration > turn._pos.duration + 0.5  # the heading turns on after the position arrives
        link.fly([turn])
        flying, yaw = r.v.offboard.flying, r.v.pilot.current_yaw()
    finally:
        link.close()
    assert not flying and r.v.offboard.flights == 1  # the vehicle had finished the streamed flight
    assert abs(np.angle(np.exp(1j * (yaw - (yaw0 + 1.5))))) < 0.02  # and turned to the heading asked for
