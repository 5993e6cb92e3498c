"""The simulated vehicle's answers to COMMAND_LONG / COMMAND_INT, offboard setpoints and parameter requests.

Every command gets one COMMAND_ACK addressed to its sender (MAVLink 2
``target_system`` / ``target_component``), with the MAV_RESULT the command
protocol defines: ACCEPTED, TEMPORARILY_REJECTED (valid, not now), DENIED
(invalid values), UNSUPPORTED (a command we do not implement), FAILED.
A refusal that needs explaining also gets a STATUSTEXT.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink import mavutil

from leafnbv.flight.mavlink.frames import heading_deg_to_yaw_enu, ned_to_enu
from leafnbv.flight.mavlink.items import FRAME_GLOBAL, FRAME_GLOBAL_INT, GLOBAL_FRAMES
from leafnbv.flight.mavlink.mission_server import SEVERITY_INFO, SEVERITY_WARNING
from leafnbv.flight.mavlink.modes import Behaviour
from leafnbv.flight.mavlink.offboard import Sample

mav = mavutil.mavlink
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED = (mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_TEMPORARILY_REJECTED,
                                                mav.MAV_RESULT_DENIED, mav.MAV_RESULT_UNSUPPORTED)
REQUESTABLE = {0: "HEARTBEAT", 1: "SYS_STATUS", 24: "GPS_RAW_INT", 30: "ATTITUDE", 32: "LOCAL_POSITION_NED",
               33: "GLOBAL_POSITION_INT", 42: "MISSION_CURRENT", 148: "AUTOPILOT_VERSION", 242: "HOME_POSITION",
               245: "EXTENDED_SYS_STATE"}


def _position(v, m, is_int: bool, amsl_default: bool) -> np.ndarray | None:
    """ENU of a command's params 5-7 (None if they give no latitude/longitude).  COMMAND_INT names its
    frame; COMMAND_LONG carries degrees, altitude AMSL when ``amsl_default`` else above home."""
    x, y, z = (m.x, m.y, m.z) if is_int else (m.param5, m.param6, m.param7)
    if not is_int:
        if any(map(math.isnan, (x, y))) or (x == 0 and y == 0):
            return None
        frame, x, y = (FRAME_GLOBAL if amsl_default else 3), int(round(x * 1e7)), int(round(y * 1e7))
    else:
        frame = int(m.frame)
        if frame in GLOBAL_FRAMES and x == 0 and y == 0:
            return None
    p = v.target_of(frame, x, y, 0.0 if math.isnan(z) else z)
    if math.isnan(z):
        p[2] = v.snapshot().position[2]
    return p


def _i(x: float, default: int = 0) -> int:
    """A float parameter as an integer; NaN (PX4 and MAVSDK send it for "unused") and infinities give ``default``."""
    return int(x) if math.isfinite(x) else default


def command(v, m) -> None:
    c = int(m.command)
    is_int = m.get_type() == "COMMAND_INT"
    try:
        result = _run(v, m, c, is_int)
    except (ValueError, OverflowError) as exc:  # a value we cannot read (out of range, not a number where one is needed)
        v.statustext(SEVERITY_WARNING, f"command {c}: bad parameter ({exc})"[:100])
        result = DENIED
    v.conn.mav.command_ack_send(c, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())


def _run(v, m, c: int, is_int: bool) -> int:
    p1, p2, p3, p4 = m.param1, m.param2, m.param3, m.param4
    f = v.flavour
    if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
        return v.arm(p1 > 0.5, force=_i(p2) == 21196)
    if c == mav.MAV_CMD_DO_SET_MODE:
        mode = f.decode_set_mode(p1, p2, p3)
        if mode is None:
            v.statustext(SEVERITY_WARNING, f"no {f.name} mode for DO_SET_MODE {p1:g}/{p2:g}/{p3:g}")
            return DENIED
        return v.request_mode(mode)
    if c == mav.MAV_CMD_MISSION_START:
        if not v.flyable_items():
            v.statustext(SEVERITY_WARNING, "mission start: no mission")
            return DENIED
        first = _i(p1)
        if first > 0 and not v.set_current(first):
            return DENIED
        return v.set_mode(f.for_role(Behaviour.MISSION))
    if c == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
        return ACCEPTED if v.set_current(_i(p1, -1)) else DENIED
    if c == mav.MAV_CMD_NAV_TAKEOFF:
        if not v.armed:
            v.statustext(SEVERITY_WARNING, "take-off: arm first")
            return TEMP_REJECTED
        z = m.z if is_int else m.param7
        if f.name == "px4":  # PX4: param7 is the altitude above mean sea level, NaN for its default
            alt = None if math.isnan(z) else z - v.origin.alt - v.home_enu[2]
        else:  # ArduCopter: metres above home, in GUIDED
            if v.behaviour != Behaviour.GUIDED:
                v.statustext(SEVERITY_WARNING, "take-off needs GUIDED")
                return TEMP_REJECTED
            if not v.landed:  # Mode::do_user_takeoff: "can't takeoff again!", MAV_RESULT_FAILED (a re-sent
                # NAV_TAKEOFF whose first copy's ACK was late must not restart the climb from mid-air)
                v.statustext(SEVERITY_WARNING, "take-off refused: already flying")
                return mav.MAV_RESULT_FAILED
            alt = None if math.isnan(z) or z <= 0 else float(z)
        ok = v.pilot.request_takeoff(alt)
        if not ok:
            return DENIED
        if f.name == "px4":
            v.set_mode(f.for_role(Behaviour.TAKEOFF))
            v.pilot.request_takeoff(alt)
        return ACCEPTED
    if c == mav.MAV_CMD_NAV_LAND:
        v.pilot.land_at = _position(v, m, is_int, amsl_default=False)
        return v.set_mode(f.for_role(Behaviour.LAND))
    if c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return v.set_mode(f.for_role(Behaviour.RTL))
    if c == mav.MAV_CMD_DO_PAUSE_CONTINUE:
        if _i(p1, 1) == 0:
            return v.set_mode(f.for_role(Behaviour.HOLD))
        return v.set_mode(f.for_role(Behaviour.MISSION))
    if c == mav.MAV_CMD_DO_REPOSITION:
        target = _position(v, m, is_int, amsl_default=True)
        if target is None or not v.armed or v.landed:
            return TEMP_REJECTED if target is not None else DENIED
        bad = v.fence.violation(target) if v.fence else None
        if bad is not None:
            v.statustext(SEVERITY_WARNING, f"reposition outside geofence ({bad[1]})")
            return DENIED
        if v.behaviour != Behaviour.GUIDED:
            v.set_mode(f.for_role(Behaviour.GUIDED))
        v.guided_target = (target, None if math.isnan(p4) else heading_deg_to_yaw_enu(p4))
        v.interrupt = True
        return ACCEPTED
    if c == mav.MAV_CMD_DO_SET_HOME:
        if _i(p1) == 1:
            v.home_enu = v.snapshot().position - ([0, 0, v.p.landed_height] if v.landed else [0, 0, 0])
        else:
            p = _position(v, m, is_int, amsl_default=True)
            if p is None:
                return DENIED
            v.home_enu = p
        v.send_message("HOME_POSITION")
        return ACCEPTED
    if c in (mav.MAV_CMD_DO_MOUNT_CONTROL, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW):
        if not math.isnan(p1):
            v.pilot.pitch_target = -math.radians(p1)
        return ACCEPTED
    if c == mav.MAV_CMD_DO_CHANGE_SPEED:
        return change_speed(v, p1, p2)
    if c == mav.MAV_CMD_REQUEST_MESSAGE:
        return _request_message(v, _i(p1, -1))
    if c == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return _request_message(v, 148)
    if c == mav.MAV_CMD_GET_HOME_POSITION:
        return _request_message(v, 242)
    if c == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
        return ACCEPTED if math.isfinite(p2) and v.streams.set_interval(_i(p1, -1), p2) else UNSUPPORTED
    return UNSUPPORTED


def change_speed(v, speed_type: float, speed: float) -> int:
    """MAV_CMD_DO_CHANGE_SPEED (command or mission item): param1 the speed type (0 airspeed, 1 ground speed:
    both set the one cruise-speed limit our legs are planned with; 2 climb and 3 descent speeds have no limit of
    their own here), param2 m/s (-1 no change, -2 back to the default), capped at the vehicle's own limit.
    The legs planned after it fly at the new speed, as ArduCopter's WPNAV_SPEED and PX4's MPC_XY_CRUISE do."""
    from dataclasses import replace

    kind = _i(speed_type, 1)
    if kind not in (0, 1):
        v.statustext(SEVERITY_WARNING, f"DO_CHANGE_SPEED: speed type {kind} (climb/descent) not supported")
        return UNSUPPORTED
    if not math.isfinite(speed) or speed == -1:
        return ACCEPTED
    top = v.max_limits.velocity
    if speed == -2:
        speed = top
    if speed <= 0:
        v.statustext(SEVERITY_WARNING, f"DO_CHANGE_SPEED: {speed:g} m/s is not a speed")
        return DENIED
    v.limits = replace(v.max_limits, velocity=min(float(speed), top))
    v.statustext(SEVERITY_INFO, f"cruise speed {v.limits.velocity:.2f} m/s" + (" (the vehicle's limit)" if speed > top else ""))
    return ACCEPTED


def _request_message(v, msg_id: int) -> int:
    name = REQUESTABLE.get(msg_id)
    if name is None:
        return UNSUPPORTED
    v.send_message(name)  # sent before the ACK goes out: a client that waits for both sees both
    return ACCEPTED


def setpoint(v, m) -> None:
    """An offboard setpoint: flown in GUIDED (OFFBOARD) when armed; outside the fence, refused.  A local one
    that uses velocity (position + velocity + acceleration feed-forward) is a sample of a streamed trajectory
    (:mod:`.offboard`); a position-only one at the held position keeps the stream alive and moves nothing."""
    v.offboard.heard()
    if v.behaviour != Behaviour.GUIDED or not v.armed:
        return
    if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
        if int(m.coordinate_frame) != mav.MAV_FRAME_LOCAL_NED:
            return
        pos = ned_to_enu([m.x, m.y, m.z])
    else:
        frame = int(m.coordinate_frame)
        frame = {mav.MAV_FRAME_GLOBAL_INT: FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 6}.get(frame, frame)
        if frame not in GLOBAL_FRAMES:
            return
        pos = v.target_of(frame, int(m.lat_int), int(m.lon_int), float(m.alt))
    bad = v.fence.violation(pos) if v.fence else None
    if bad is not None:
        v.statustext(SEVERITY_WARNING, f"setpoint outside geofence ignored ({bad[1]})")
        return
    mask = int(m.type_mask)
    ignore_yaw = mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    vel_ignored = mask & (mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
                          | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
    if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and not vel_ignored:
        acc_ignored = mask & (mav.POSITION_TARGET_TYPEMASK_AX_IGNORE | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
                              | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
        vals = [m.vx, m.vy, m.vz] + ([] if acc_ignored else [m.afx, m.afy, m.afz]) + [m.yaw, m.yaw_rate]
        if not all(map(math.isfinite, vals)):
            raise ValueError("a streamed setpoint with a value that is not a number")
        yaw = heading_deg_to_yaw_enu(np.degrees(m.yaw)) if not ignore_yaw else v.pilot.current_yaw()
        v.offboard.sample(Sample(int(m.time_boot_ms) / 1000.0, np.asarray(pos, float), ned_to_enu([m.vx, m.vy, m.vz]),
                                 np.zeros(3) if acc_ignored else ned_to_enu([m.afx, m.afy, m.afz]), yaw,
                                 -float(m.yaw_rate) if not mask & mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE else 0.0))
        v.setpoints_received += 1
        return
    if v.guided_target is None and v.offboard.keep_alive(pos):
        v.setpoints_received += 1
        return
    v.guided_target = (np.asarray(pos, float), None if ignore_yaw else heading_deg_to_yaw_enu(np.degrees(m.yaw)))
    v.setpoints_received += 1


def _param_table(v) -> list[tuple[str, float]]:
    """A few read-only parameters, so that ground stations that load parameters find some."""
    rtl = v.p.rtl_alt if v.p.rtl_alt is not None else 0.0
    fence_r = v.fence.radius if v.fence else 0.0
    if v.flavour.name == "px4":
        return [("MAV_SYS_ID", float(v.p.system)), ("MIS_TAKEOFF_ALT", v.p.takeoff_alt), ("RTL_RETURN_ALT", rtl),
                ("MPC_XY_VEL_MAX", v.limits.velocity), ("GF_MAX_HOR_DIST", fence_r)]
    return [("SYSID_THISMAV", float(v.p.system)), ("RTL_ALT", rtl * 100), ("WPNAV_SPEED", v.limits.velocity * 100),
            ("FENCE_RADIUS", fence_r), ("FENCE_ENABLE", float(v.fence is not None)), ("ARMING_CHECK", 1.0)]


def params(v, m) -> None:
    table = _param_table(v)
    t = m.get_type()

    def send(k):
        name, value = table[k]
        v.conn.mav.param_value_send(name.encode(), float(value), mav.MAV_PARAM_TYPE_REAL32, len(table), k)

    if t == "PARAM_REQUEST_LIST":
        for k in range(len(table)):
            send(k)
        return
    pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
    pid = pid.rstrip("\x00")
    idx = int(getattr(m, "param_index", -1))
    for k, (name, _) in enumerate(table):
        if name == pid or (t == "PARAM_REQUEST_READ" and idx == k and idx >= 0):
            if t == "PARAM_SET":
                v.statustext(SEVERITY_INFO, f"{name} is read-only here")
            send(k)
            return
