"""The simulated vehicle flying in pybullet (lockstep): frames, items, commands, modes, geofence, crashes.

A ground station (our GroundLink, 255/190) talks to a vehicle standing on a pad at the world origin of a
world with only a ground plane.  Every test checks what the body did, not only what was said.
"""

import dataclasses
import os
import threading

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from leafnbv.flight.mavlink.frames import Home, enu_to_geodetic, enu_to_ned  # noqa: E402
from leafnbv.flight.mavlink.items import Geofence  # noqa: E402
from leafnbv.flight.mavlink.link import GroundLink, LinkParams, MavlinkRejected, open_connection  # noqa: E402
from leafnbv.flight.mavlink.mission import MissionItem, build_mission, home_item  # noqa: E402
from leafnbv.flight.mavlink.modes import Behaviour  # noqa: E402
from leafnbv.flight.mavlink.vehicle import SimVehicle, VehicleParams  # noqa: E402
from leafnbv.flight.route_plan import limits_of  # noqa: E402
from leafnbv.flight.trajectory import Waypoint  # noqa: E402
from leafnbv.scenarios.mavlink.dry_run import free_udp_port  # noqa: E402
from waiting import wait_until  # noqa: E402

mav = mavutil.mavlink
ORIGIN = Home(52.0, -0.5, 20.0)
FENCE = Geofence((0.0, 0.0), 1.0, -0.01, 1.0)


class Rig:
    """A vehicle on the pad at (0, 0, 0) (body at the landed height) and a ground link to it."""

    def __init__(self, flavour="ardupilot", fence=FENCE, obstacle=None, speed=None, heartbeat_hz=1.0):
        from leafnbv.sim.quadrotor import QuadrotorBody
        from leafnbv.sim.vehicles import preset
        from leafnbv.sim.world import SimWorld

        self.world = SimWorld()
        self.world.add_ground(0.0)
        if obstacle is not None:  # a box (centre, half extents) to fly into
            pb, c = self.world.pb, self.world.client
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=obstacle[1], physicsClientId=c)
            pb.createMultiBody(0, col, -1, basePosition=obstacle[0], physicsClientId=c)
        p = preset("crazyflie")
        self.body = QuadrotorBody(self.world, p, np.array([0.0, 0.0, 0.05]), 0.0)
        port = free_udp_port()
        self.gcs = open_connection(f"udpin:127.0.0.1:{port}", 255, 190)
        self.vconn = open_connection(f"udpout:127.0.0.1:{port}", 1, 1)
        self.v = SimVehicle(self.vconn, self.world, self.body, ORIGIN, limits_of(p),
                            params=VehicleParams(flavour=flavour, takeoff_alt=0.3, rtl_alt=0.4, speed=speed,
                                                 heartbeat_hz=heartbeat_hz), fence=fence,
                            home_enu=np.zeros(3))
        self.thread = threading.Thread(target=self.v.serve, kwargs={"wall_timeout": 120}, daemon=True)
        self.thread.start()
        self.link = GroundLink(self.gcs, 1, 1, LinkParams(timeout=1.0, retries=5))
        self.link.wait_heartbeat(10)

    def wait(self, cond, timeout=30.0, what="condition"):
        wait_until(cond, timeout, what, detail=lambda: f"; statustexts {self.v.statustexts[-6:]}")

    def wait_vehicle_time(self, seconds: float, what: str = "vehicle time"):
        """Until the vehicle's own clock has run ``seconds`` on: a loaded machine slows it, never skips it."""
        t0 = self.v.t
        self.wait(lambda: self.v.t >= t0 + seconds, what=f"{seconds:g} s of {what}")

    def wait_msg(self, kind, cond=lambda m: True, timeout=5.0):
        def heard():
            m = self.gcs.recv_match(type=kind, blocking=True, timeout=0.1)
            return m if m is not None and cond(m) else None

        return wait_until(heard, timeout, f"a {kind}", poll=0.0)

    def position(self):
        return self.body.state().position

    def close(self):
        self.v.stop()
        self.thread.join(30)
        self.gcs.close()
        self.vconn.close()
        self.world.close()


@pytest.fixture
def rig(request):
    made = []

    def make(**kw):
        made.append(Rig(**kw))
        return made[-1]

    yield make
    for r in made:
        r.close()


def record_on_assignment(obj, name, when, record):
    """A list that gets ``record()`` each time ``obj.<name>`` is assigned a value for which ``when(old, new)``
    holds, at that moment, on the assigning thread (``obj``'s class is swapped for a subclass that watches)."""
    seen = []

    class Watched(type(obj)):
        def __setattr__(self, attr, value):
            if attr == name and when(getattr(self, attr, None), value):
                seen.append(record())
            super().__setattr__(attr, value)

    obj.__class__ = Watched
    return seen


def _wp(seq, frame, x, y, z, cmd=16, p1=0.0, p4=float("nan")):
    return MissionItem(seq, frame, cmd, param1=p1, param4=p4, x=x, y=y, z=z)


def _global(p, frame):
    lat, lon, alt = enu_to_geodetic(np.asarray(p, float), ORIGIN)
    return int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt + (ORIGIN.alt if frame in (0, 5) else 0.0))


def _mission_to(target, frame):
    """Home, take-off to 0.3 m, one waypoint to ``target`` in ``frame``; no landing (it ends hovering there)."""
    items = [home_item(ORIGIN, np.zeros(3)), MissionItem(1, 3, 22, z=0.3)]
    if frame == 1:
        n, e, d = enu_to_ned(np.asarray(target, float))
        items.append(_wp(2, 1, int(round(n * 1e4)), int(round(e * 1e4)), float(d)))
    else:
        items.append(_wp(2, frame, *_global(target, frame)))
    return items


@pytest.mark.parametrize("frame", [0, 3, 5, 6, 1], ids=["GLOBAL", "GLOBAL_RELATIVE_ALT", "GLOBAL_INT",
                                                       "GLOBAL_RELATIVE_ALT_INT", "LOCAL_NED"])
def test_each_frame_flies_to_the_same_point(rig, frame):
    """Regression for issue 12: a frame-0 item was read as local NED (a target 52 km away) and a frame-3
    take-off at -0.118 m (into the ground)."""
    r = rig()
    target = np.array([0.25, -0.15, 0.35])
    r.link.upload(_mission_to(target, frame))
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.set_mode("AUTO")
    r.wait(lambda: r.v.status == "COMPLETED", what="mission complete")
    assert np.linalg.norm(r.position() - target) < 0.015  # within degE7 (1.1 cm) and the settle tolerance
    assert not r.v.crashed and r.v.armed  # the mission ends hovering, as ArduCopter does


def test_do_and_camera_items_are_skipped_with_a_statustext_and_unsupported_ones_refused(rig):
    r = rig()
    items = [home_item(ORIGIN, np.zeros(3)), MissionItem(1, 3, 22, z=0.3),
             MissionItem(2, 2, 178, param1=1, param2=0.3), MissionItem(3, 2, 1001), MissionItem(4, 2, 2500),
             MissionItem(5, 2, 2000, param3=1, param4=7)]
    r.link.upload(items)
    with pytest.raises(MavlinkRejected, match="at item 2: MISSION_ACK MAV_MISSION_UNSUPPORTED$"):
        r.link.upload(items[:2] + [MissionItem(2, 3, 18, x=1, y=1, z=0.3)])  # NAV_LOITER_TURNS: not ours
    with pytest.raises(MavlinkRejected, match="UNSUPPORTED_FRAME"):
        r.link.upload(items[:2] + [_wp(2, 10, *_global([0.1, 0, 0.3], 3))])  # terrain frame
    assert len(r.v.mission) == len(items)  # each refusal left the accepted mission in place
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.set_mode("AUTO")
    r.wait(lambda: r.v.status == "COMPLETED", what="mission complete")
    texts = [t for _, t in r.v.statustexts]
    for name in ("DO_GIMBAL_MANAGER_CONFIGURE", "VIDEO_START_CAPTURE"):
        assert any(name in t and "skipped" in t for t in texts), name
    assert not any("DO_CHANGE_SPEED" in t for t in texts) and "cruise speed 0.30 m/s" in texts
    assert r.v.limits.velocity == pytest.approx(0.3) and r.v.limits.velocity < r.v.max_limits.velocity  # item 2 slowed the legs planned after it
    assert any("NAV_LOITER_TURNS unsupported" in t for t in texts)
    assert len(r.v.captures) == 1 and r.v.reached == [1, 2, 3, 4, 5]


def test_targets_outside_the_geofence_are_refused_not_flown(rig):
    r = rig()
    base = [home_item(ORIGIN, np.zeros(3)), MissionItem(1, 3, 22, z=0.3)]
    with pytest.raises(MavlinkRejected, match="INVALID_PARAM5_X"):
        r.link.upload(base + [_wp(2, 3, *_global([1.5, 0, 0.3], 3))])  # 1.5 m out, fence 1 m
    with pytest.raises(MavlinkRejected, match="INVALID_PARAM7"):
        r.link.upload(base + [_wp(2, 3, *_global([0.2, 0, 1.5], 3))])  # above the fence
    with pytest.raises(MavlinkRejected, match="INVALID_PARAM7"):
        r.link.upload(base + [_wp(2, 3, *_global([0.2, 0, 0.0], 3))])  # on the ground
    assert not r.v.mission and any("outside geofence" in t for _, t in r.v.statustexts)
    # a GUIDED reposition outside the fence is denied, one inside is flown
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0.3)
    r.wait(lambda: r.position()[2] > 0.29 and not r.v.pilot.phase, what="take-off")
    with pytest.raises(MavlinkRejected, match="DENIED"):
        lat, lon, alt = _global([2.0, 0.0, 0.3], 0)
        r.link.command(mav.MAV_CMD_DO_REPOSITION, -1, 0, 0, float("nan"), lat / 1e7, lon / 1e7, alt)
    assert np.hypot(*r.position()[:2]) < 0.02


@pytest.mark.slow
def test_takeoff_brake_land_and_rtl_as_commands(rig):
    # paced (three times real time), so that BRAKE arrives mid-leg even on a loaded machine: under two busy
    # processes on 2 cores it took hold 0.15-0.18 m out in 15 runs (0.15-0.16 in real time), against 0.5 m allowed
    r = rig(speed=3.0)
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0.3)
    r.wait(lambda: abs(r.position()[2] - 0.3) < 0.01 and r.v.pilot.phase is None, what="take-off")
    lat, lon, alt = _global([0.6, 0.0, 0.3], 0)
    r.link.command(mav.MAV_CMD_DO_REPOSITION, -1, 0, 0, float("nan"), lat / 1e7, lon / 1e7, alt)
    r.wait(lambda: r.position()[0] > 0.15, what="moving")
    r.link.set_mode("BRAKE")  # mid-leg: the leg stops, the vehicle brakes and holds
    # braked: the brake flown and the body slow (the ACK of BRAKE can come before the leg has stopped and
    # need_brake is set: the body is still at cruise speed then)
    r.wait(lambda: not r.v.pilot.need_brake and r.v.pilot.phase is None
           and np.linalg.norm(r.body.state().velocity) < 0.03, what="braked")
    r.wait_vehicle_time(0.2, "braked vehicle time")
    stopped = r.position()
    assert 0.15 < stopped[0] < 0.5  # stopped short of the reposition target (0.6 m)
    r.wait_vehicle_time(0.3, "braked vehicle time")
    assert np.linalg.norm(r.position() - stopped) < 0.005  # and holds there
    r.link.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    r.wait(lambda: r.v.landed and not r.v.armed, what="RTL landed")
    assert np.hypot(*r.position()[:2]) < 0.02 and abs(r.position()[2] - 0.05) < 0.01
    assert max(p[:, 2].max() for p in r.v.path[-3:]) > 0.39  # climbed to the RTL altitude (0.4 m) first
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0.25)
    r.wait(lambda: abs(r.position()[2] - 0.25) < 0.01 and r.v.pilot.phase is None, what="second take-off")
    r.link.command(mav.MAV_CMD_NAV_LAND)
    r.wait(lambda: r.v.landed and not r.v.armed, what="landed")
    assert r.v.mode.name == "LAND" and not r.v.crashed
    ext = r.wait_msg("EXTENDED_SYS_STATE", lambda m: m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)
    assert ext.get_srcSystem() == 1


def test_mission_start_command_and_pause_continue(rig):
    r = rig(flavour="px4")
    r.link.wait_heartbeat()
    assert r.link.flavour.name == "px4"
    items = build_mission([Waypoint(np.array([0.2, 0.1, 0.3]), 0.0), Waypoint(np.array([-0.2, 0.1, 0.3]), 1.0)],
                          ORIGIN, home_enu=np.zeros(3))
    r.link.upload(items)
    r.link.arm()
    r.link.command(mav.MAV_CMD_MISSION_START, 0, 0)
    assert r.v.mode.name == "AUTO.MISSION"
    r.wait(lambda: r.v.current >= 4 and not r.v.landed, what="mission under way")
    r.link.command(mav.MAV_CMD_DO_PAUSE_CONTINUE, 0)
    assert r.v.behaviour == Behaviour.HOLD
    r.wait(lambda: np.linalg.norm(r.body.state().velocity) < 0.01, what="paused")
    here, seq = r.position(), r.v.current
    r.wait_vehicle_time(0.3, "paused vehicle time")
    assert np.linalg.norm(r.position() - here) < 0.005 and r.v.current == seq
    r.link.command(mav.MAV_CMD_DO_PAUSE_CONTINUE, 1)
    r.wait(lambda: r.v.status == "COMPLETED", what="mission complete")
    assert r.v.landed and not r.v.armed and len(r.v.captures) == 2


def test_do_set_mode_in_both_encodings(rig):
    # PX4 boots in AUTO.LOITER, so its sub-mode encoding is checked on the way back from POSCTL (main mode only)
    for flavour, changes in (("ardupilot", [((1, 17, 0), "BRAKE")]), ("ardupilot", [((1, 5, 0), "LOITER")]),
                             ("px4", [((1, 3, 0), "POSCTL"), ((1, 4, 3), "AUTO.LOITER")]),
                             ("ardupilot", [((1, 4, 0), "GUIDED")])):
        r = rig(flavour=flavour, heartbeat_hz=10.0)  # each mode is read back from a HEARTBEAT sent after it
        for params, name in changes:
            assert r.v.mode.name != name  # a change, not the mode it was in
            r.link.command(mav.MAV_CMD_DO_SET_MODE, *params)
            assert r.v.mode.name == name
            hb = r.wait_msg("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == r.v.mode.custom_mode)
            assert hb.autopilot == (mav.MAV_AUTOPILOT_PX4 if flavour == "px4" else mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
        with pytest.raises(MavlinkRejected, match="DENIED"):
            r.link.command(mav.MAV_CMD_DO_SET_MODE, 1, 99, 0)  # no such mode


def test_requests_are_answered_to_the_requester(rig):
    """Every reply carries the requester's system and component: a second ground station (MAVSDK's
    245/190) gets its own, and the first never takes them for its own."""
    r = rig()
    r.gcs.mav.srcSystem, r.gcs.mav.srcComponent = 245, 190  # the same socket, speaking as MAVSDK
    r.gcs.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    av = r.wait_msg("AUTOPILOT_VERSION")
    ack = r.wait_msg("COMMAND_ACK", lambda m: m.command == mav.MAV_CMD_REQUEST_MESSAGE)
    assert ack.result == mav.MAV_RESULT_ACCEPTED and (ack.target_system, ack.target_component) == (245, 190)
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    r.gcs.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)
    home = r.wait_msg("HOME_POSITION")
    lat, lon, _ = enu_to_geodetic(np.zeros(3), ORIGIN)
    assert abs(home.latitude - lat * 1e7) <= 1 and abs(home.altitude - ORIGIN.alt * 1000) <= 1
    r.gcs.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 12345, 0, 0, 0, 0, 0, 0)
    ack = r.wait_msg("COMMAND_ACK", lambda m: m.command == mav.MAV_CMD_REQUEST_MESSAGE and m.result != 0)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    r.gcs.mav.mission_request_list_send(1, 1, 0)
    count = r.wait_msg("MISSION_COUNT")
    assert (count.target_system, count.target_component) == (245, 190)
    # the 255/190 ground link ignores replies addressed to 245/190
    r.gcs.mav.srcSystem = 255
    r.gcs.mav.mission_request_list_send(1, 1, 0)
    assert r.link._recv("MISSION_COUNT", 1.0) is not None
    r.gcs.mav.srcSystem = 245
    r.gcs.mav.mission_request_list_send(1, 1, 0)
    r.gcs.mav.srcSystem = 255
    assert r.link._recv("MISSION_COUNT", 1.0) is None


def test_one_transfer_at_a_time(rig):
    """A second ground station's MISSION_COUNT during an upload is denied; the first upload goes on."""
    r = rig()
    items = build_mission([Waypoint(np.array([0.1 * k, 0.1, 0.3])) for k in range(5)], ORIGIN, home_enu=np.zeros(3))
    g = r.gcs.mav
    g.mission_count_send(1, 1, len(items), 0)  # as 255/190
    req = r.wait_msg("MISSION_REQUEST_INT")
    assert req.seq == 0 and (req.target_system, req.target_component) == (255, 190)
    g.srcSystem, g.srcComponent = 245, 190
    g.mission_count_send(1, 1, 3, 0)
    ack = r.wait_msg("MISSION_ACK", lambda m: m.target_system == 245)
    assert ack.type == mav.MAV_MISSION_DENIED and ack.target_component == 190
    g.srcSystem = 255
    r.link.upload(items)  # restarts its own transfer from MISSION_COUNT and completes it
    assert len(r.v.mission) == len(items)


def test_a_crash_is_reported_and_the_vehicle_keeps_answering(rig):
    r = rig(obstacle=([0.4, 0.0, 0.3], [0.05, 0.3, 0.3]))  # a wall between the pad and the waypoint
    items = [home_item(ORIGIN, np.zeros(3)), MissionItem(1, 3, 22, z=0.3), _wp(2, 3, *_global([0.8, 0.0, 0.3], 3))]
    r.link.upload(items)
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.set_mode("AUTO")
    r.wait(lambda: r.v.crashed, what="crash")
    assert not r.v.armed and r.v.status.startswith("COLLISION")
    text = r.wait_msg("STATUSTEXT", lambda m: "crash" in m.text)
    assert text.severity == mav.MAV_SEVERITY_CRITICAL
    hb = r.wait_msg("HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    assert hb.system_status == mav.MAV_STATE_EMERGENCY and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    with pytest.raises(MavlinkRejected, match="FAILED"):
        r.link.arm()
    assert len(r.link.download()) == len(items)  # still serving


def test_a_mission_without_a_home_line_loses_its_take_off_on_ardupilot(rig):
    """The old export put the take-off at item 0, which ArduPilot keeps for home: ArduCopter refuses to
    start ("missing take-off"), and so does the vehicle; with the home line the same scan flies."""
    r = rig()
    items = build_mission([Waypoint(np.array([0.2, 0.0, 0.3]))], ORIGIN, home_enu=np.zeros(3))
    old = [dataclasses.replace(it, seq=it.seq - 1) for it in items[1:]]
    r.link.upload(old)
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.set_mode("AUTO")
    r.wait(lambda: not r.v.armed, what="disarmed")
    assert r.v.landed and any("missing take-off" in t for _, t in r.v.statustexts) and r.v.flown == 0.0
    r.link.upload(items)
    r.link.set_mode("GUIDED")
    r.link.arm()
    r.link.set_mode("AUTO")
    r.wait(lambda: r.v.status == "COMPLETED", what="mission complete")
    assert r.v.landed and len(r.v.captures) == 1


def test_streams_follow_set_message_interval(rig):
    r = rig()
    r.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 50_000)  # GLOBAL_POSITION_INT at 20 Hz
    r.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1)  # no ATTITUDE
    r.wait_vehicle_time(0.2)  # the new intervals in force
    while r.gcs.recv_match(blocking=False) is not None:
        pass
    # 2 s of the vehicle's clock (GLOBAL_POSITION_INT.time_boot_ms), which the streams are scheduled on
    counts, clock = {}, {}  # clock: time_boot_ms of the first and the last GLOBAL_POSITION_INT heard

    def two_seconds_heard():
        m = r.gcs.recv_match(blocking=True, timeout=0.05)
        if m is not None:
            if m.get_type() == "GLOBAL_POSITION_INT":
                clock.setdefault("first", m.time_boot_ms)
                clock["last"] = m.time_boot_ms
            if clock:
                counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
        return bool(clock) and clock["last"] - clock["first"] >= 2000

    wait_until(two_seconds_heard, 60, "2 s of vehicle time")
    # 41 and 4-5 expected from 0 to 2 s inclusive; the default would give 21
    assert 38 <= counts.get("GLOBAL_POSITION_INT", 0) <= 43 and counts.get("ATTITUDE", 0) == 0
    assert 1 <= counts.get("HEARTBEAT", 0) <= 3 and counts.get("SYS_STATUS", 0) >= 3
    assert counts.get("EXTENDED_SYS_STATE", 0) >= 3 and counts.get("MISSION_CURRENT", 0) >= 3
    with pytest.raises(MavlinkRejected, match="UNSUPPORTED"):
        r.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 241, 100_000)  # VIBRATION: not streamed here


def test_never_dies_on_bad_input(rig):
    """NaN and out-of-range values in every command we handle, in MISSION_ITEM floats and in setpoints:
    each is answered (or ignored) and the vehicle goes on serving."""
    r = rig()
    nan = float("nan")
    g = r.gcs.mav
    for c in (400, 176, 300, 224, 22, 21, 20, 193, 192, 179, 205, 1000, 512, 520, 410, 511, 31337):
        g.command_long_send(1, 1, c, 0, nan, nan, nan, nan, nan, nan, nan)
        ack = r.wait_msg("COMMAND_ACK", lambda m, c=c: m.command == c)
        assert (ack.target_system, ack.target_component) == (255, 190)
        g.command_int_send(1, 1, 6, c, 0, 0, nan, 1e30, -1e30, nan, 2**31 - 1, -(2**31), nan)
        r.wait_msg("COMMAND_ACK", lambda m, c=c: m.command == c)
    g.mission_count_send(1, 1, 2, 0)
    r.wait_msg("MISSION_REQUEST_INT")
    g.mission_item_send(1, 1, 0, 3, 16, 0, 1, nan, nan, nan, nan, nan, 1e12, nan, 0)  # float item, NaN / huge
    ack = r.wait_msg(["MISSION_REQUEST_INT", "MISSION_ACK"])
    assert ack.get_type() == "MISSION_ACK" or ack.seq in (0, 1)
    r.link.set_mode("GUIDED")
    r.link.arm()
    g.set_position_target_global_int_send(0, 1, 1, 6, 0, 2**31 - 1, 0, nan, 0, 0, 0, 0, 0, 0, nan, 0)
    g.set_position_target_local_ned_send(0, 1, 1, 1, 0, 50.0, 0, -0.3, 0, 0, 0, 0, 0, 0, 0, 0)  # outside the fence
    r.wait(lambda: any("geofence" in t for _, t in r.v.statustexts), what="the last setpoint refused")
    assert r.thread.is_alive() and not r.v.crashed and r.v.landed
    r.link.arm(False)
    assert len(r.link.download()) == len(r.v.mission)  # still serving
    assert any("geofence" in t for _, t in r.v.statustexts)
