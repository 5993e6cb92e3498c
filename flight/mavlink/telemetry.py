"""What a vehicle streams to ground stations, and when: HEARTBEAT, SYS_STATUS, positions, attitude, home.

:class:`Snapshot` is the vehicle's state at one instant (world ENU, SI);
the ``send_*`` functions pack it into MAVLink messages (NED, degE7,
millimetres, centidegrees as each message wants).  :class:`Streams` keeps
each streamed message's interval and next due time on the vehicle clock,
and changes them on SET_MESSAGE_INTERVAL (MAVSDK) or REQUEST_DATA_STREAM
(MAVProxy, ArduPilot-style).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink import mavutil

from leafnbv.flight.mavlink.frames import Home, enu_to_geodetic, enu_to_ned, yaw_enu_to_heading_deg

mav = mavutil.mavlink

# SYS_STATUS sensor bits: gyro, accelerometer, magnetometer, barometer, GPS, rate / attitude / yaw /
# altitude / position control, motor outputs, AHRS, and ArduPilot's pre-arm check bit (MAVSDK reads it as
# "armable")
SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
           | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | mav.MAV_SYS_STATUS_SENSOR_GPS
           | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | mav.MAV_SYS_STATUS_AHRS | mav.MAV_SYS_STATUS_PREARM_CHECK)
BATTERY_MV = 4000
"""A guess, not a model: a 1S LiPo (Crazyflie class) part-charged; there is no battery simulation."""

LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The vehicle at one instant: ``t`` s since boot; ``position``, ``velocity`` (3,) world ENU SI;
    ``quat_xyzw`` (4,); ``omega`` (3,) rad/s world; ``home_enu`` (3,) metres world."""

    t: float
    position: np.ndarray
    velocity: np.ndarray
    quat_xyzw: np.ndarray
    omega: np.ndarray
    armed: bool
    custom_mode: int
    base_flags: int
    """MAV_MODE_FLAG bits besides CUSTOM_MODE_ENABLED and SAFETY_ARMED (GUIDED / AUTO enabled)."""
    system_status: int
    landed_state: int
    home_enu: np.ndarray
    mission_seq: int
    mission_total: int
    mission_state: int
    in_mission_mode: bool


def _ms(t: float) -> int:
    return int(t * 1000) & 0xFFFFFFFF


def attitude_frd(quat_xyzw, omega_world) -> tuple[float, float, float, np.ndarray]:
    """Roll, pitch, yaw (rad, NED / FRD, yaw from north in (-pi, pi]) and body rates (3,) FRD rad/s.

    With R the body FLU -> world ENU rotation, NED-from-FRD is ``[[0,1,0],[1,0,0],[0,0,-1]] R diag(1,-1,-1)``,
    whose ZYX angles are read off R's entries directly (Python floats: the vehicle sends this at its
    telemetry rate, where scipy's Rotation cost more than the message).
    """
    x, y, z, w = (float(c) for c in quat_xyzw)
    n = x * x + y * y + z * z + w * w
    x, y, z, w = (c / math.sqrt(n) for c in (x, y, z, w))
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r20, r21, r22 = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    yaw = math.atan2(r00, r10)
    pitch = math.asin(min(max(r20, -1.0), 1.0))
    roll = math.atan2(r21, r22)
    ox, oy, oz = (float(c) for c in omega_world)
    rates = np.array([r00 * ox + r10 * oy + r20 * oz, -(r01 * ox + r11 * oy + r21 * oz), -(r02 * ox + r12 * oy + r22 * oz)])
    return roll, pitch, yaw, rates


def send_heartbeat(m, s: Snapshot, autopilot: int) -> None:
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED | s.base_flags
    if s.armed:
        base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    m.heartbeat_send(mav.MAV_TYPE_QUADROTOR, autopilot, base, s.custom_mode, s.system_status)


def send_sys_status(m, s: Snapshot, fence: bool = False, battery=None) -> None:
    """With ``fence`` the GEOFENCE bit is present, enabled and healthy (the vehicle is never let out); ``battery``
    (a :class:`~.battery_report.BatteryLink`) gives the modelled battery's figures, else the fixed guess."""
    bits = SENSORS | (mav.MAV_SYS_STATUS_GEOFENCE if fence else 0)
    if battery is None:
        m.sys_status_send(bits, bits, bits, 0, BATTERY_MV, -1, -1, 0, 0, 0, 0, 0, 0)
        return
    mv, ca, pct = battery.sys_status()
    bits |= mav.MAV_SYS_STATUS_SENSOR_BATTERY
    healthy = bits if battery.monitor.level == 0 else bits & ~mav.MAV_SYS_STATUS_SENSOR_BATTERY
    m.sys_status_send(bits, bits, healthy, 0, mv, ca, pct, 0, 0, 0, 0, 0, 0)


def send_gps_raw(m, s: Snapshot, origin: Home) -> None:
    lat, lon, alt = enu_to_geodetic(s.position, origin)
    speed = float(np.hypot(s.velocity[0], s.velocity[1]))
    cog = int(yaw_enu_to_heading_deg(float(np.arctan2(s.velocity[1], s.velocity[0]))) * 100) if speed > 0.01 else 65535
    m.gps_raw_int_send(int(s.t * 1e6), 3, int(round(lat * 1e7)), int(round(lon * 1e7)), int((origin.alt + alt) * 1000),
                       80, 120, int(speed * 100), cog, 12)


def send_position(m, s: Snapshot, origin: Home) -> None:
    """GLOBAL_POSITION_INT (relative altitude above home), LOCAL_POSITION_NED (from the world origin), VFR_HUD."""
    n, e, d = enu_to_ned(s.position)
    vn, ve, vd = enu_to_ned(s.velocity)
    m.local_position_ned_send(_ms(s.t), n, e, d, vn, ve, vd)
    lat, lon, alt = enu_to_geodetic(s.position, origin)
    _, _, yaw, _ = attitude_frd(s.quat_xyzw, s.omega)
    hdg = float(np.degrees(yaw)) % 360.0
    rel = alt - float(s.home_enu[2])
    m.global_position_int_send(_ms(s.t), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((origin.alt + alt) * 1000)),
                               int(round(rel * 1000)), int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)),
                               int(hdg * 100) % 36000)
    m.vfr_hud_send(float(np.hypot(vn, ve)), float(np.hypot(vn, ve)), int(hdg) % 360, 50 if s.armed else 0,
                   float(origin.alt + alt), float(-vd))


def send_attitude(m, s: Snapshot) -> None:
    roll, pitch, yaw, rates = attitude_frd(s.quat_xyzw, s.omega)
    m.attitude_send(_ms(s.t), roll, pitch, yaw, float(rates[0]), float(rates[1]), float(rates[2]))


def send_home(m, s: Snapshot, origin: Home) -> None:
    lat, lon, alt = enu_to_geodetic(s.home_enu, origin)
    n, e, d = enu_to_ned(s.home_enu)
    m.home_position_send(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((origin.alt + alt) * 1000)),
                         float(n), float(e), float(d), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(s.t * 1e6))


def send_extended_state(m, s: Snapshot) -> None:
    m.extended_sys_state_send(mav.MAV_VTOL_STATE_UNDEFINED, s.landed_state)


def send_mission_current(m, s: Snapshot) -> None:
    m.mission_current_send(s.mission_seq, s.mission_total, s.mission_state, int(s.in_mission_mode))


def send_autopilot_version(m, flavour_name: str, system: int) -> None:
    caps = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE)
    version = (4 << 24) | (5 << 16) | (0 << 8) | 255 if flavour_name == "ardupilot" else (1 << 24) | (15 << 16) | 255
    # flight_sw_version: major.minor.patch.type (255 = official); a simulated vehicle claims a recent release
    # of the flavour it imitates so that clients pick their matching code paths
    m.autopilot_version_send(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x1EAF0000 + system)


STREAMS = {  # message name -> (MAVLink id, REQUEST_DATA_STREAM stream that carries it in ArduPilot)
    "HEARTBEAT": (0, None), "SYS_STATUS": (1, 2), "GPS_RAW_INT": (24, 2), "MISSION_CURRENT": (42, 2),
    "EXTENDED_SYS_STATE": (245, 2), "HOME_POSITION": (242, None), "GLOBAL_POSITION_INT": (33, 6),
    "LOCAL_POSITION_NED": (32, 6), "ATTITUDE": (30, 10), "BATTERY_STATUS": (147, 12),
}


class Streams:
    """Interval (s) and next due time (vehicle clock, s) of each streamed message."""

    def __init__(self, heartbeat_hz: float, status_hz: float, position_hz: float, attitude_hz: float,
                 home_hz: float = 0.5):
        hz = {"HEARTBEAT": heartbeat_hz, "SYS_STATUS": status_hz, "GPS_RAW_INT": status_hz, "MISSION_CURRENT": status_hz,
              "EXTENDED_SYS_STATE": status_hz, "HOME_POSITION": home_hz, "GLOBAL_POSITION_INT": position_hz,
              "LOCAL_POSITION_NED": position_hz, "ATTITUDE": attitude_hz, "BATTERY_STATUS": status_hz}
        self.default = {k: 1.0 / v for k, v in hz.items()}
        self.interval: dict[str, float | None] = dict(self.default)
        self.due: dict[str, float] = {k: 0.0 for k in hz}  # all due at once: a new vehicle announces itself

    def due_now(self, t: float, wall: float) -> list[str]:
        """Names due at vehicle time ``t`` (s), HEARTBEAT at wall time ``wall`` (s): ground stations judge
        the link by heartbeats on their own clock, whatever the simulation's speed."""
        out = []
        for k, iv in self.interval.items():
            now = wall if k == "HEARTBEAT" else t
            if iv is not None and now >= self.due[k]:
                out.append(k)
                self.due[k] = self.due[k] + iv if now - self.due[k] < iv else now + iv  # no burst after a stall
        return out

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL: -1 stops, 0 restores the default, > 0 sets microseconds; False if not ours."""
        for k, (mid, _) in STREAMS.items():
            if mid == msg_id:
                self.interval[k] = None if interval_us < 0 else self.default[k] if interval_us == 0 else interval_us * 1e-6
                return True
        return False

    def request_stream(self, stream_id: int, rate_hz: int, start: bool) -> None:
        """REQUEST_DATA_STREAM (stream 0 = all): the messages of that stream at ``rate_hz``, or stopped."""
        for k, (_, sid) in STREAMS.items():
            if sid is not None and (stream_id == 0 or stream_id == sid):
                self.interval[k] = 1.0 / rate_hz if start and rate_hz > 0 else None if not start else self.interval[k]

