"""MAVLink: frames, mission <-> QGC WPL, tlog round trip, the upload protocol under faults, a stalled vehicle."""

import os
import threading
import time

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from leafnbv.flight.mavlink.faults import Faults, add_faults  # noqa: E402
from leafnbv.flight.mavlink.frames import (Home, enu_to_geodetic, enu_to_ned, geodetic_to_enu, heading_deg_to_yaw_enu,  # noqa: E402
                                   ned_to_enu, yaw_enu_to_heading_deg)
from leafnbv.flight.mavlink.link import (GroundLink, LinkParams, MavlinkTimeout, Tlog, attach_tlog, frame_per_datagram,
                                 open_connection)  # noqa: E402
from leafnbv.flight.mavlink.mission import (CMD_IMAGE_START_CAPTURE, CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT,  # noqa: E402
                                    MissionFileError, build_mission, read_wpl, write_wpl)
from leafnbv.flight.mavlink.mission_server import TransferTimeouts  # noqa: E402
from leafnbv.flight.mavlink.vehicle import SimVehicle, VehicleParams  # noqa: E402
from leafnbv.flight.trajectory import Limits, Waypoint  # noqa: E402
from leafnbv.scenarios.mavlink.dry_run import free_udp_port  # noqa: E402
from waiting import wait_until  # noqa: E402


def test_enu_ned_and_headings():
    v = np.array([[1.0, 2.0, 3.0], [-0.5, 0.1, -2.0]])
    assert enu_to_ned(v).tolist() == [[2.0, 1.0, -3.0], [0.1, -0.5, 2.0]]
    np.testing.assert_allclose(ned_to_enu(enu_to_ned(v)), v)
    assert yaw_enu_to_heading_deg(0.0) == 90.0  # facing east
    assert yaw_enu_to_heading_deg(np.pi / 2) == 0.0  # facing north
    for yaw in np.linspace(-3, 3, 13):
        assert heading_deg_to_yaw_enu(yaw_enu_to_heading_deg(yaw)) == pytest.approx(yaw)


def test_geodetic_round_trip_and_degE7_quantisation():
    home = Home(52.0, -0.5, 20.0)
    enu = np.random.default_rng(0).uniform(-3, 3, (50, 3))
    np.testing.assert_allclose(geodetic_to_enu(enu_to_geodetic(enu, home), home), enu, atol=1e-9)
    north, east = home.degE7_step_m()
    assert north == pytest.approx(0.01113, rel=0.01) and east == pytest.approx(north * np.cos(np.radians(52)), rel=0.01)
    one_m_north = enu_to_geodetic(np.array([0, 1.0, 0]), home)
    assert (one_m_north[0] - 52.0) * 1e7 == pytest.approx(1 / north, rel=1e-3)


def mission(n_views=3):
    wps = [Waypoint(np.array([0.3 + 0.05 * k, 0.1 * k, 0.2 + 0.01 * k]), 0.3 * k, 0.2) for k in range(n_views)]
    return build_mission(wps)


def test_mission_layout():
    """As Mission Planner writes it: home at 0, take-off at 1, the waypoints as given, landing last."""
    it = mission(2)
    cmds = [i.command for i in it]
    assert cmds[0] == CMD_NAV_WAYPOINT and it[0].frame == 0 and cmds[1] == CMD_NAV_TAKEOFF and cmds[-1] == CMD_NAV_LAND
    assert cmds.count(CMD_IMAGE_START_CAPTURE) == 2 and cmds.count(CMD_NAV_WAYPOINT) == 3  # home + 2 views
    assert [i.seq for i in it] == list(range(len(it))) and it[0].current == 1 and it[1].current == 0


@pytest.mark.parametrize("frame", ["global", "local"])
def test_wpl_round_trip_is_exact(tmp_path, frame):
    wps = [Waypoint(np.array([0.31234, 0.1, 0.2]), 1.0, 0.3), Waypoint(np.array([0.1, 0.35678, 0.25]), 2.0, 0.1)]
    items = build_mission(wps, frame=frame)
    back = read_wpl(write_wpl(items, tmp_path / "m.waypoints"))
    assert len(back) == len(items) and all(a.same_as(b) for a, b in zip(items, back))
    assert [(a.x, a.y) for a in items] == [(b.x, b.y) for b in back]  # degE7 / 1e-4 m exact
    (tmp_path / "bad.waypoints").write_text("QGC WPL 110\n0\t1\t2\n")
    with pytest.raises(MissionFileError, match="bad.waypoints"):
        read_wpl(tmp_path / "bad.waypoints")


class Link:
    """A ground connection and a protocol-only simulated vehicle on UDP loopback."""

    def __init__(self, faults=Faults(), seed=0, tlog=None, world=None, body=None, limits=Limits(),
                 params=LinkParams(timeout=0.2, retries=12), vehicle_params=VehicleParams()):
        port = free_udp_port()
        self.gcs = open_connection(f"udpin:127.0.0.1:{port}", 255, 190)
        self.vconn = open_connection(f"udpout:127.0.0.1:{port}", 1, 1)
        if tlog:
            attach_tlog(self.gcs, tlog)
        self.gcs_faults = {}
        """The ground side's fault counters (``add_faults``: packets sent, dropped, duplicated...)."""
        if faults.any:
            self.gcs_faults = add_faults(self.gcs, faults, np.random.default_rng([seed, 1]))
            add_faults(self.vconn, faults, np.random.default_rng([seed, 2]))
        self.vehicle = SimVehicle(self.vconn, world, body, Home(), limits, params=vehicle_params)
        self.thread = threading.Thread(target=self.vehicle.serve, kwargs={"wall_timeout": 60}, daemon=True)
        self.thread.start()
        self.link = GroundLink(self.gcs, 1, 1, params)
        self.link.wait_heartbeat(10)

    def close(self):
        self.vehicle.stop()
        self.thread.join(5)
        self.gcs.close()
        self.vconn.close()


def sixty_items():
    return build_mission([Waypoint(np.array([0.3, 0.01 * k, 0.2]), 0.1 * k, 0.1) for k in range(19)])


def _noise_then_heartbeats(framed: bool) -> int:
    """A noise datagram whose bytes start a 255-byte MAVLink 2 frame, then ten heartbeats; how many arrive."""
    port = free_udp_port()
    rx = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1)
    if framed:
        frame_per_datagram(rx)
    try:
        tx.write(bytes([0xFD, 255, 0, 0, 7, 1, 1]))
        for _ in range(10):
            tx.mav.heartbeat_send(2, 3, 0, 0, 0)
        got, end = 0, time.monotonic() + 1.0
        while time.monotonic() < end and got < 10:
            m = rx.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
            got += m is not None
        return got
    finally:
        rx.close()
        tx.close()


def test_noise_datagram_does_not_swallow_the_packets_after_it():
    assert _noise_then_heartbeats(framed=False) < 10  # plain pymavlink: the bogus frame eats real packets
    assert _noise_then_heartbeats(framed=True) == 10


@pytest.mark.slow
@pytest.mark.parametrize("faults", [Faults(), Faults(loss=0.2), Faults(duplicate=0.2, reorder=0.2, garbage=0.1)],
                         ids=["clean", "20pct-loss", "dup-reorder-garbage"])
def test_upload_download_survive_faults(faults):
    items = sixty_items()
    assert len(items) == 60
    # every lost packet costs one item timeout, the ground's or the vehicle's (at 20 % loss, about 34 for the 60
    # items each way); on loopback an answer takes well under a millisecond, so 20 ms (not the protocol's 250 ms
    # for a radio), with retries enough for a 2 s stall of a loaded machine (a late answer is one more duplicate)
    lk = Link(faults, params=LinkParams(timeout=0.2, retries=100, item_timeout=0.02),
              vehicle_params=VehicleParams(transfer=TransferTimeouts(item=0.02, retries=100)))
    try:
        lk.link.clear()
        lk.link.upload(items)
        back = lk.link.download()
    finally:
        lk.close()
    assert len(back) == 60 and all(a.same_as(b) for a, b in zip(items, back))
    assert all(a.same_as(b) for a, b in zip(items, lk.vehicle.mission))
    if faults.duplicate:
        # regression: the vehicle answered every repeated item with another request, the ground answered that
        # with the item again, and each duplicate started an echo: 17,371 packets from the ground for the
        # ~125 an upload and a download of 60 items take (about 160 now at the protocol's timeouts, about 190 at
        # the 20 ms ones here: a late answer is one more duplicate)
        assert lk.gcs_faults["sent"] < 3 * 125, lk.gcs_faults


def test_vehicle_that_stops_answering_mid_upload():
    lk = Link(params=LinkParams(timeout=0.2, retries=12, item_timeout=0.05))  # gives up after 0.65 s, not 3.25
    try:
        first = mission(2)
        lk.link.upload(first)
        real = lk.vehicle.handle
        seen = {"n": 0}

        def stall(m):
            if m.get_type() == "MISSION_ITEM_INT":
                seen["n"] += 1
                if seen["n"] > 5:  # after five items the vehicle goes silent: it reads and sends nothing
                    lk.vehicle.poll = lambda timeout=0.0: time.sleep(timeout)  # the vehicle's own wait, idle
                    return
            real(m)

        lk.vehicle.handle = stall
        with pytest.raises(MavlinkTimeout, match=r"mission upload \(item 5 of 60\)"):
            lk.link.upload(sixty_items())
        # nothing half-applied: the vehicle still holds the first mission
        assert len(lk.vehicle.mission) == len(first) and all(a.same_as(b) for a, b in zip(first, lk.vehicle.mission))
    finally:
        lk.close()


def test_ground_station_that_goes_silent_mid_upload_is_cancelled():
    """The vehicle re-requests the missing item every 250 ms and after 5 retries cancels with
    MAV_MISSION_OPERATION_CANCELLED and a STATUSTEXT, keeping its previous mission; a new upload then works."""
    lk = Link()
    try:
        first = mission(2)
        lk.link.upload(first)
        items = sixty_items()
        gcs = lk.gcs
        gcs.mav.mission_count_send(1, 1, len(items), 0)
        requests, ack, texts = [], None, []
        end = time.monotonic() + 10
        while time.monotonic() < end and ack is None:
            m = gcs.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK", "STATUSTEXT"], blocking=True, timeout=0.2)
            if m is None:
                continue
            if m.get_type() == "MISSION_REQUEST_INT":
                requests.append((time.monotonic(), m.seq, m.target_system, m.target_component))
                if m.seq < 3 and len(requests) == m.seq + 1:  # answer items 0..2 once, then say nothing
                    it = items[m.seq]
                    gcs.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue,
                                                  it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0)
            elif m.get_type() == "MISSION_ACK":
                ack = m
            else:
                texts.append(m.text)
        assert ack is not None and ack.type == mavutil.mavlink.MAV_MISSION_OPERATION_CANCELLED
        assert (ack.target_system, ack.target_component) == (255, 190)
        stalled = [r for r in requests if r[1] == 3]
        assert len(stalled) == 6  # the first request and 5 retries
        gaps = np.diff([r[0] for r in stalled])
        assert np.all(gaps > 0.2) and np.all(gaps < 1.0)
        assert all(r[2:] == (255, 190) for r in requests)
        wait_until(lambda: any("timed out" in t for _, t in lk.vehicle.statustexts), 10, "the vehicle's STATUSTEXT")
        assert len(lk.vehicle.mission) == len(first)
        lk.link.upload(items)
        assert len(lk.vehicle.mission) == 60
    finally:
        lk.close()


def test_a_late_ack_mid_upload_does_not_end_it():
    """A MISSION_ACK that arrives while items are still going out (a late answer to the earlier clear)
    must not make the ground think the upload is done."""
    lk = Link()
    try:
        lk.link.clear()
        real = lk.vehicle.handle
        seen = {"n": 0}

        def late_ack(m):
            if m.get_type() == "MISSION_ITEM_INT":
                seen["n"] += 1
                if seen["n"] == 5:
                    lk.vehicle.server._ack((255, 190), 0)  # a stale ACCEPTED, just before the real request for item 5
            real(m)

        lk.vehicle.handle = late_ack
        lk.link.upload(sixty_items())
        assert len(lk.vehicle.mission) == 60
    finally:
        lk.close()


def test_tlog_reads_back_with_mavutil(tmp_path):
    tl = Tlog(tmp_path / "link.tlog")
    lk = Link(tlog=tl)
    try:
        lk.link.upload(mission(2))
        lk.link.set_mode("GUIDED")
        lk.link.arm(True)
    finally:
        lk.close()
        tl.close()
    mlog = mavutil.mavlink_connection(str(tmp_path / "link.tlog"))
    kinds = []
    while True:
        m = mlog.recv_match()
        if m is None:
            break
        kinds.append(m.get_type())
    for k in ("HEARTBEAT", "MISSION_COUNT", "MISSION_REQUEST_INT", "MISSION_ITEM_INT", "MISSION_ACK", "COMMAND_LONG", "COMMAND_ACK"):
        assert k in kinds, k
    assert lk.vehicle.armed and lk.vehicle.mode.name == "GUIDED"


def test_auto_without_a_mission_is_refused():
    from leafnbv.flight.mavlink.link import MavlinkRejected

    lk = Link()
    try:
        with pytest.raises(MavlinkRejected, match="refused"):
            lk.link.set_mode("AUTO")
    finally:
        lk.close()


def test_setpoint_stream_reaches_the_vehicle():
    from leafnbv.flight.trajectory import plan_leg

    lk = Link()
    try:
        lk.link.set_mode("GUIDED")
        lk.link.arm(True)
        leg = plan_leg(Waypoint(np.array([0.0, 0.0, 0.5]), 0.0), Waypoint(np.array([0.3, 0.2, 0.6]), np.pi / 2))
        n = lk.link.stream_reference([leg], rate_hz=20)
        wait_until(lambda: lk.vehicle.setpoints_received >= n, 5, f"{n} setpoints received")
    finally:
        lk.close()
    assert n == int(leg.duration * 20) + 2 and lk.vehicle.setpoints_received == n  # 20 Hz samples + the end
    # position + velocity + acceleration setpoints are samples of one streamed reference (flight/mavlink/offboard)
    samples = lk.vehicle.offboard.leg.samples
    assert len(samples) == n and lk.vehicle.guided_target is None
    last = samples[-1]  # the leg's end, back in ENU, at rest
    np.testing.assert_allclose(last.p, [0.3, 0.2, 0.6], atol=1e-6)
    assert last.yaw == pytest.approx(np.pi / 2, abs=1e-5) and last.at_rest  # float32 on the wire


def test_guided_setpoints_fly_the_vehicle_and_telemetry_reports_it():
    """End to end: GUIDED + armed, a streamed Ruckig reference flies the simulated body in pybullet to the
    leg's end, and the ground hears LOCAL_POSITION_NED (NED) saying so."""
    from leafnbv.flight.trajectory import plan_leg
    from leafnbv.sim.quadrotor import QuadrotorBody
    from leafnbv.sim.vehicles import preset
    from leafnbv.sim.world import SimWorld

    start, goal = np.array([0.0, 0.0, 0.5]), np.array([0.3, 0.2, 0.6])
    with SimWorld() as world:
        p = preset("crazyflie")
        body = QuadrotorBody(world, p, start, 0.0)
        lk = Link(world=world, body=body, limits=Limits(p.max_speed, p.max_accel, p.max_jerk, p.max_yaw_rate))
        try:
            lk.link.set_mode("GUIDED")
            lk.link.arm(True)
            leg = plan_leg(Waypoint(start, 0.0), Waypoint(goal, np.pi / 2))
            n = lk.link.stream_reference([leg], rate_hz=20)
            v = lk.vehicle
            wait_until(lambda: v.setpoints_received == n and v.guided_target is None, 30,
                       "the last setpoint (the leg's end) taken as the target")

            last = {}

            def at_rest_at_the_goal():
                m = lk.gcs.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.2)
                if m is None:
                    return False
                last["heard"] = np.array([m.x, m.y, m.z])
                at_rest = np.linalg.norm([m.vx, m.vy, m.vz]) < 0.01
                return at_rest and np.linalg.norm(ned_to_enu(last["heard"]) - goal) < 0.005

            wait_until(at_rest_at_the_goal, 30, "LOCAL_POSITION_NED at rest at the goal", poll=0.0)
            heard = last["heard"]
        finally:
            lk.close()  # joins the vehicle thread: the body is read only after it stopped flying
        reached = body.state().position
    assert np.linalg.norm(reached - goal) < 0.005, reached
    assert heard is not None and np.linalg.norm(ned_to_enu(heard) - goal) < 0.005, heard
    assert lk.vehicle.flown >= np.linalg.norm(goal - start) - 1e-3 and lk.vehicle.status == "IDLE"


def _closed_tcp_port() -> int:
    import socket

    with socket.socket() as s:  # bound, never listening: a connect is refused
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_refused_tcp_connection_says_so_at_once_and_quietly(capfd, monkeypatch):
    """Regression (issue 22, item 15): a TCP vehicle that is not there came out as 'no HEARTBEAT' (after
    pymavlink's own retries, printed to standard output)."""
    from leafnbv.flight.mavlink.link import MavlinkConnectError, open_connection

    port = _closed_tcp_port()
    naps = []
    monkeypatch.setattr(time, "sleep", naps.append)  # pymavlink sleeps between its connect retries
    with pytest.raises(MavlinkConnectError, match=rf"cannot connect to tcp:127.0.0.1:{port}: connection refused"):
        open_connection(f"tcp:127.0.0.1:{port}", 255, 190)
    assert naps == []  # one attempt, no retry sleeps
    assert "sleeping" not in capfd.readouterr().out


def test_a_tcp_address_that_never_answers_fails_naming_the_connect_timeout(monkeypatch):
    """An unroutable address: the connect is bounded and named (simulated here; no traffic leaves loopback)."""
    import socket

    import leafnbv.flight.mavlink.link as link

    def never(address, timeout=None):
        assert timeout == link.TCP_CONNECT_TIMEOUT_S
        raise socket.timeout("timed out")

    monkeypatch.setattr(link.socket, "create_connection", never)
    with pytest.raises(link.MavlinkConnectError, match=r"cannot connect to tcp:127.0.0.1:5760: no answer within 5 s"):
        link.open_connection("tcp:127.0.0.1:5760", 255, 190)
