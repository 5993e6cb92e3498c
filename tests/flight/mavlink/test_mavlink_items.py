"""Pure parts of the MAVLink layer: frames of mission items, item checks, modes, QGC WPL with and without home."""

import numpy as np
import pytest

from leafnbv.flight.mavlink.frames import Home, enu_to_geodetic
from leafnbv.flight.mavlink.items import (MISSION_INVALID_PARAM5_X, MISSION_INVALID_PARAM7, MISSION_UNSUPPORTED,
                                          MISSION_UNSUPPORTED_FRAME, Geofence, Kind, Place, check_item, kind_of,
                                          target_enu)
from leafnbv.flight.mavlink.mission import (CMD_NAV_TAKEOFF, MissionItem, build_mission, ensure_home, home_item,
                                            is_home_item, read_wpl, write_wpl)
from leafnbv.flight.mavlink.modes import ARDUPILOT, PX4, Behaviour, flavour_of, px4_custom_mode
from leafnbv.flight.trajectory import Waypoint

ORIGIN = Home(52.0, -0.5, 20.0)
PLACE = Place(ORIGIN, (0.1, 0.2, 0.05))  # home on a 5 cm pad


def test_target_enu_reads_every_frame_to_the_same_point():
    p = np.array([0.3, -0.2, 0.4])
    lat, lon, alt = enu_to_geodetic(p, ORIGIN)
    x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
    amsl, rel = ORIGIN.alt + p[2], p[2] - PLACE.home_enu[2]
    items = [MissionItem(0, 0, 16, x=x, y=y, z=amsl), MissionItem(0, 5, 16, x=x, y=y, z=amsl),
             MissionItem(0, 3, 16, x=x, y=y, z=rel), MissionItem(0, 6, 16, x=x, y=y, z=rel),
             MissionItem(0, 1, 16, x=int(round(p[1] * 1e4)), y=int(round(p[0] * 1e4)), z=-p[2])]
    for it in items:
        np.testing.assert_allclose(target_enu(it, PLACE), p, atol=0.012)  # degE7 is 1.1 cm
    with pytest.raises(ValueError, match="frame 2"):
        target_enu(MissionItem(0, 2, 16), PLACE)


def test_item_kinds():
    assert kind_of(16) == Kind.WAYPOINT and kind_of(22) == Kind.TAKEOFF and kind_of(93) == Kind.DELAY
    assert kind_of(1001) == kind_of(2500) == kind_of(112) == Kind.SKIP
    assert kind_of(178) == Kind.SPEED  # DO_CHANGE_SPEED changes the cruise speed, as autopilots do
    assert kind_of(1000) == kind_of(205) == Kind.GIMBAL and kind_of(2000) == Kind.CAPTURE
    assert kind_of(18) is None and kind_of(192) is None and kind_of(31000) is None  # loiter turns, reposition


def test_check_item_codes():
    fence = Geofence((0.0, 0.0), 1.0, 0.0, 1.0)
    lat, lon, _ = enu_to_geodetic(np.array([0.2, 0.0, 0.0]), ORIGIN)
    far_lat, _, _ = enu_to_geodetic(np.array([0.0, 2.0, 0.0]), ORIGIN)
    ok = MissionItem(3, 3, 16, x=int(lat * 1e7), y=int(lon * 1e7), z=0.3)
    assert check_item(ok, PLACE, fence, 0.05) is None
    assert check_item(MissionItem(3, 3, 18, x=1, y=1, z=1), PLACE, fence, 0.05)[0] == MISSION_UNSUPPORTED
    assert check_item(MissionItem(3, 10, 16, x=1, y=1, z=1), PLACE, fence, 0.05)[0] == MISSION_UNSUPPORTED_FRAME
    out = MissionItem(3, 3, 16, x=int(far_lat * 1e7), y=int(lon * 1e7), z=0.3)
    code, text = check_item(out, PLACE, fence, 0.05)
    assert code == MISSION_INVALID_PARAM5_X and "item 3" in text and "geofence" in text
    assert check_item(MissionItem(3, 3, 16, x=ok.x, y=ok.y, z=2.0), PLACE, fence, 0.05)[0] == MISSION_INVALID_PARAM7
    assert check_item(MissionItem(3, 3, 16, x=ok.x, y=ok.y, z=0.0), PLACE, fence, 0.05)[0] == MISSION_INVALID_PARAM7
    assert check_item(MissionItem(3, 3, 22, z=2.0), PLACE, fence, 0.05)[0] == MISSION_INVALID_PARAM7  # take-off
    assert check_item(MissionItem(3, 3, 21), PLACE, fence, 0.05) is None  # land here
    assert check_item(MissionItem(0, 0, 16, z=-5.0), PLACE, fence, 0.05, home_slot=True) is None  # ArduPilot's item 0
    assert check_item(MissionItem(3, 2, 178, param1=1, param2=5), PLACE, fence, 0.05) is None


def test_modes_in_both_encodings():
    assert ARDUPILOT.decode_set_mode(1, 3, 0).name == "AUTO" and ARDUPILOT.decode_set_mode(1, 17, 0).name == "BRAKE"
    assert PX4.decode_set_mode(1, 4, 4).name == "AUTO.MISSION" and PX4.decode_set_mode(1, 6, float("nan")).name == "OFFBOARD"
    assert PX4.decode_set_mode(1, 4, 0).name == "AUTO.LOITER"  # AUTO without a sub mode
    assert ARDUPILOT.decode_set_mode(0, 3, 0) is None and PX4.decode_set_mode(float("nan"), 4, 4) is None
    assert px4_custom_mode(4, 3) == 0x03040000  # as MAVSDK's server sends AUTO.LOITER
    for f in (ARDUPILOT, PX4):
        for m in f.modes:
            assert f.decode_set_mode(*f.set_mode_params(m)) == m
            assert f.by_custom(m.custom_mode) == m
    assert flavour_of(3) is ARDUPILOT and flavour_of(12) is PX4 and flavour_of(0) is PX4
    assert ARDUPILOT.for_role(Behaviour.MISSION).name == "AUTO" and PX4.for_role(Behaviour.HOLD).name == "AUTO.LOITER"


def _scan():
    return [Waypoint(np.array([0.3, 0.0, 0.2]), 0.5, 0.2), Waypoint(np.array([0.2, 0.25, 0.3]), 1.5, 0.1),
            Waypoint(np.array([0.3, 0.0, 0.2]), 0.5, 0.0)]


def test_build_mission_takes_the_home_pad():
    pad = np.array([0.5, -0.4, 0.02])
    items = build_mission(_scan(), ORIGIN, is_view=[True, True, False], home_enu=pad)
    assert is_home_item(items[0]) and items[0].frame == 0 and abs(items[0].z - (ORIGIN.alt + 0.02)) < 1e-9
    assert items[1].command == CMD_NAV_TAKEOFF and items[1].z == pytest.approx(0.2 - 0.02)
    assert (items[1].x, items[1].y) == (items[0].x, items[0].y) == (items[-1].x, items[-1].y)
    place = Place(ORIGIN, tuple(pad))
    wps = [it for it in items[2:] if it.command == 16]
    for it, w in zip(wps, _scan()):
        np.testing.assert_allclose(target_enu(it, place), w.position, atol=0.012)
    assert [it.command for it in items].count(2000) == 2
    default = build_mission(_scan(), ORIGIN)  # default pad: the ground below the first waypoint
    np.testing.assert_allclose(target_enu(default[0], Place(ORIGIN, (0.3, 0.0, 0.0))), [0.3, 0.0, 0.0], atol=0.012)


def test_wpl_with_and_without_a_home_line(tmp_path):
    items = build_mission(_scan(), ORIGIN, home_enu=np.array([0.3, 0.0, 0.0]))
    f = write_wpl(items, tmp_path / "with.waypoints")
    lines = f.read_text().splitlines()
    assert lines[1].split("\t")[:4] == ["0", "1", "0", "16"] and lines[2].split("\t")[3] == "22"
    back = read_wpl(f)
    assert all(a.same_as(b) for a, b in zip(items, back)) and is_home_item(back[0])
    old = tmp_path / "without.waypoints"  # the old export: the take-off at line 0
    old.write_text("QGC WPL 110\n" + "".join(
        "\t".join([str(k)] + ln.split("\t")[1:]) + "\n" for k, ln in enumerate(lines[2:])))
    without = read_wpl(old)
    assert not is_home_item(without[0]) and without[0].command == CMD_NAV_TAKEOFF
    fixed = ensure_home(without, home_item(ORIGIN, np.array([0.3, 0.0, 0.0])))
    assert len(fixed) == len(items) and all(a.same_as(b) for a, b in zip(items, fixed))
    assert ensure_home(back, items[0]) == back  # already has one


def test_attitude_in_ned_frd_is_scipys_rotation_of_the_same_quaternion():
    """The streamed ATTITUDE is read off the rotation matrix by hand; scipy's ZYX angles are the reference."""
    from scipy.spatial.transform import Rotation

    from leafnbv.flight.mavlink.telemetry import attitude_frd

    rng = np.random.default_rng(7)
    flip, enu_to_ned = np.diag([1.0, -1.0, -1.0]), np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)
    for _ in range(500):
        q, om = rng.normal(size=4), rng.normal(size=3)
        rot = Rotation.from_quat(q).as_matrix()
        yaw, pitch, roll = Rotation.from_matrix(enu_to_ned @ rot @ flip).as_euler("ZYX")
        if abs(np.cos(pitch)) < 1e-3:
            continue  # gimbal lock: roll and yaw are not unique
        r, p, y, rates = attitude_frd(q, om)
        assert np.allclose(np.unwrap([roll, r]), [roll, roll], atol=1e-9) and p == pytest.approx(pitch, abs=1e-9)
        assert np.allclose(np.unwrap([yaw, y]), [yaw, yaw], atol=1e-9)
        np.testing.assert_allclose(rates, flip @ rot.T @ om, atol=1e-12)
