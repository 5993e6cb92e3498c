"""How the simulated vehicle flies: mission items, take-off, landing, RTL, braking, GUIDED targets.

Every movement is one rest-to-rest Ruckig leg flown by :func:`flight.fly.fly`
with an ``on_step`` hook that paces real time, streams telemetry and reads
the link after the physics steps; a mode change (or a new mission, or
disarming) stops the leg, and the new mode takes over from where the body
is.  A flight that ends in a collision or a loss of control is a crash: the
vehicle disarms, says so in a STATUSTEXT, refuses to re-arm, and goes on
answering the link.  Targets outside the geofence are refused, not flown.
"""

from __future__ import annotations

import math
import time

import numpy as np

from leafnbv.flight.fly import COLLISION, DIVERGED, OK, FlightStatus, fly
from leafnbv.flight.mavlink import telemetry as tm
from leafnbv.flight.mavlink.frames import enu_to_geodetic, heading_deg_to_yaw_enu
from leafnbv.flight.mavlink.items import Kind, command_name, has_position, kind_of, target_enu
from leafnbv.flight.mavlink.mission import MissionItem
from leafnbv.flight.mavlink.modes import Behaviour
from leafnbv.flight.trajectory import TrajectoryError, Waypoint, plan_leg

SEVERITY_CRITICAL, SEVERITY_ERROR, SEVERITY_WARNING, SEVERITY_INFO = 2, 3, 4, 6
STATE_NOT_STARTED, STATE_ACTIVE, STATE_PAUSED, STATE_COMPLETE = 2, 3, 4, 5
GROUNDED = (Kind.TAKEOFF, Kind.GIMBAL, Kind.JUMP, Kind.SET_HOME, Kind.SPEED, Kind.SKIP, Kind.LAND, Kind.RTL)
"""Items that may run while landed without a take-off first."""


def _i(x: float, default: int = 0) -> int:
    return int(x) if math.isfinite(x) else default


def _yaw(state) -> float:
    r = state.rotation
    return float(np.arctan2(r[1, 0], r[0, 0]))


class Pilot:
    """Flies the vehicle ``v`` (a :class:`~.vehicle.SimVehicle`): one activity per :meth:`act`."""

    def __init__(self, v):
        self.v = v
        self.pitch_target = float(v.body.gimbal_target) if v.body is not None else 0.0
        self.takeoff_alt: float | None = None
        self.land_at = None
        self.need_brake = False
        self.phase: str | None = None
        self._jumps: dict[int, int] = {}
        self._loiter_seq: int | None = None
        self._steps = 0

    # --------------------------------------------------------------- status
    def landed_state(self) -> int:
        if self.v.landed:
            return tm.LANDED_ON_GROUND
        return {"takeoff": tm.LANDED_TAKEOFF, "landing": tm.LANDED_LANDING}.get(self.phase, tm.LANDED_IN_AIR)

    def current_yaw(self) -> float:
        """Radians ENU: the body's heading now."""
        return _yaw(self.v.body.state())

    def reset_mission(self) -> None:
        self._jumps, self._loiter_seq = {}, None

    def request_takeoff(self, alt: float | None) -> bool:
        """Ask for a take-off to ``alt`` metres above home (None: the default); False if the fence forbids it."""
        v = self.v
        alt = v.p.takeoff_alt if alt is None else float(alt)
        where = v.snapshot().position
        target = np.array([where[0], where[1], v.home_enu[2] + alt])
        bad = v.fence.violation(target) if v.fence else None
        if bad is not None:
            v.statustext(SEVERITY_WARNING, f"take-off outside geofence ({bad[1]})")
            return False
        self.takeoff_alt = alt
        v.interrupt = True
        return True

    def hold(self) -> None:
        v = self.v
        v.mode = v.flavour.for_role(Behaviour.HOLD)
        self.need_brake = True
        v.interrupt = True
        if v.mission_state == STATE_ACTIVE:
            v.mission_state = STATE_PAUSED

    # ---------------------------------------------------------------- flying
    def _on_step(self, t: float, state) -> bool:
        v = self.v
        v.t = t
        if v.battery is not None:
            v.battery.on_step(v, t, state)
        v.pace(t)
        v.stream(state)
        self._steps += 1
        if self._steps % v.p.poll_every == 0:
            v.poll()
        return not (v.interrupt or v.stopping)

    def fly_to(self, target, yaw: float | None = None, pitch: float | None = None, phase: str | None = None) -> str:
        """One leg to ``target`` (3,) ENU; "ok", "stopped" (interrupted), "refused" (fence) or "failed"."""
        v = self.v
        target = np.asarray(target, float)
        s = v.body.state()
        pitch = self.pitch_target if pitch is None else pitch
        if v.landed and target[2] <= s.position[2] + 0.01:  # nothing to fly on the ground: point the gimbal only
            v.body.set_gimbal(pitch)
            return "ok"
        bad = v.fence.violation(target) if v.fence else None
        if bad is not None:
            v.statustext(SEVERITY_WARNING, f"target outside geofence, not flown ({bad[1]})")
            self.hold()
            return "refused"
        a = Waypoint(s.position, _yaw(s), v.body.gimbal_target)
        b = Waypoint(target, _yaw(s) if yaw is None else yaw, pitch)
        try:
            leg = plan_leg(a, b, v.limits)
        except TrajectoryError as exc:
            v.statustext(SEVERITY_ERROR, f"cannot plan the leg: {exc}"[:150])
            self.hold()
            return "failed"
        self.phase, v.landed = phase, False
        log = fly(v.world, v.body, [leg], v.ctl, v.fly_params, t0=v.t, on_step=self._on_step)
        v.flown += log.flown_length
        v.flight_seconds += log.duration
        v.path.append(log.position)
        self.phase = None  # last: a thread that sees the leg over also sees its length, time and path
        if log.status == OK:
            return "ok"
        if log.status == FlightStatus.STOPPED:
            self.need_brake = True
            return "stopped"
        self._failed(log)
        return "failed"

    def _failed(self, log) -> None:
        v = self.v
        v.status = f"{log.status}: {log.hit}"
        if log.status in (COLLISION, DIVERGED):
            v.crashed, v.armed, v.landed = True, False, True
            v.statustext(SEVERITY_CRITICAL, f"crash: {log.status} ({log.hit}); disarmed")
            if v.mission_state == STATE_ACTIVE:
                v.mission_state = STATE_PAUSED
        else:
            v.statustext(SEVERITY_WARNING, f"{log.status}: {log.hit}; holding")
            self.hold()

    def hover(self, seconds: float, where) -> str:
        """Hold at ``where`` for ``seconds`` of vehicle time (settling legs of zero length)."""
        v = self.v
        end = v.t + seconds
        r = "ok"
        while v.t < end - 1e-9 and r == "ok":
            r = self.fly_to(where)
        return r

    def brake(self) -> bool:
        """Stop and hold where the body is now: the reference stays here while the controller brakes
        (it overshoots by the stopping distance and comes back)."""
        r = self.fly_to(self.v.body.state().position)
        self.need_brake = r == "stopped"  # interrupted again: brake again once the new mode allows it
        return True

    def _ground_z(self, xy) -> float:
        v = self.v
        if np.hypot(xy[0] - v.home_enu[0], xy[1] - v.home_enu[1]) < 0.2:
            return float(v.home_enu[2])
        g = getattr(getattr(v.world, "plant", None), "ground_z", float("nan"))
        return float(g) if g is not None and np.isfinite(g) else float(v.home_enu[2])

    def land(self, at=None) -> str:
        """Fly (at the present altitude) above ``at`` (2,) if given, descend, touch down, disarm."""
        v = self.v
        s = v.body.state()
        if at is not None and np.hypot(at[0] - s.position[0], at[1] - s.position[1]) > 0.02:
            r = self.fly_to([at[0], at[1], s.position[2]])
            if r != "ok":
                return r
            s = v.body.state()
        xy = s.position[:2]
        r = self.fly_to([xy[0], xy[1], self._ground_z(xy) + v.p.landed_height], phase="landing")
        if r == "ok":
            v.landed, v.armed, self.land_at = True, False, None
            v.statustext(SEVERITY_INFO, "landed; disarmed")
        return r

    def rtl(self) -> str:
        v = self.v
        s = v.body.state()
        z = s.position[2] if v.p.rtl_alt is None else max(s.position[2], v.home_enu[2] + v.p.rtl_alt)
        if z > s.position[2] + 0.01:
            r = self.fly_to([s.position[0], s.position[1], z])
            if r != "ok":
                return r
        r = self.fly_to([v.home_enu[0], v.home_enu[1], z])
        return r if r != "ok" else self.land(v.home_enu[:2])

    def take_off(self, alt: float, phase: str = "takeoff") -> str:
        v = self.v
        s = v.body.state()
        target = [s.position[0], s.position[1], v.home_enu[2] + alt]
        if target[2] <= s.position[2] + 0.005:
            return "ok"
        return self.fly_to(target, phase=phase)

    def fly_guided(self) -> bool:
        v = self.v
        if v.guided_target is None or v.body is None:
            return False
        pos, yaw = v.guided_target
        v.guided_target = None
        return self.fly_to(pos, yaw) == "ok"

    # --------------------------------------------------------------- deciding
    def act(self) -> bool:
        """Do the one thing the mode asks for now; True if something was flown or executed."""
        v = self.v
        b = v.behaviour
        if v.body is None or v.crashed or (not v.armed and b != Behaviour.MISSION):
            return False
        v.interrupt = False
        if b == Behaviour.MISSION:
            return self._mission_step()
        if self.takeoff_alt is not None and b in (Behaviour.GUIDED, Behaviour.TAKEOFF):
            alt, self.takeoff_alt = self.takeoff_alt, None
            r = self.take_off(alt)
            if r == "ok":
                v.statustext(SEVERITY_INFO, f"take-off complete: {alt:.2f} m")
                if b == Behaviour.TAKEOFF:  # PX4 holds after a take-off
                    v.mode = v.flavour.for_role(Behaviour.HOLD)
            return True
        if b == Behaviour.GUIDED and v.offboard.ready():  # a streamed trajectory (flight/mavlink/offboard.py)
            v.offboard.fly()
            return True
        if v.offboard.check_idle():  # PX4: the stream stopped while holding in OFFBOARD
            return True
        if b == Behaviour.GUIDED and v.guided_target is not None:
            self.fly_guided()
            return True
        if b in (Behaviour.HOLD, Behaviour.BRAKE) and self.need_brake and not v.landed:
            return self.brake()
        if b == Behaviour.RTL and not v.landed:
            self.rtl()
            return True
        if b == Behaviour.LAND and not v.landed:
            self.land(self.land_at)
            return True
        return False

    # ---------------------------------------------------------------- missions
    def _advance(self, it: MissionItem) -> None:
        """Item ``it`` is done: the state changes first, then the messages that announce it."""
        v = self.v
        v.reached.append(it.seq)
        done = it.seq + 1 >= len(v.mission)
        if done:
            v.mission_state, v.status = STATE_COMPLETE, "COMPLETED"
        else:
            v.current = it.seq + 1
        v.conn.mav.mission_item_reached_send(it.seq)
        if done:
            v.statustext(SEVERITY_INFO, "mission complete")
            v.finished.set()
        v.send_message("MISSION_CURRENT")

    def _mission_step(self) -> bool:
        v = self.v
        items = v.mission
        if v.mission_state == STATE_COMPLETE or v.current >= len(items) or self._loiter_seq == v.current:
            return False
        it = items[v.current]
        if not v.armed:  # landed by the mission: the items after the landing that need no flight still run
            if v.mission_state != STATE_ACTIVE or kind_of(it.command) not in (Kind.SKIP, Kind.GIMBAL, Kind.SET_HOME, Kind.SPEED):
                return False
        v.mission_state = STATE_ACTIVE
        if v.status == "IDLE" or v.status == "COMPLETED":
            v.status = "EXECUTING"
        if v._home_slot(it.seq):  # ArduPilot: item 0 is home, never flown
            v.current = 1
            v.send_message("MISSION_CURRENT")
            return True
        if v.is_home_position(it):
            v.statustext(SEVERITY_INFO, f"item {it.seq} is the home position: skipped")
            self._advance(it)
            return True
        kind = kind_of(it.command)
        if v.landed and kind not in GROUNDED and kind != Kind.CAPTURE:
            if v.flavour.name == "ardupilot":  # ArduCopter does not leave the ground without a take-off item
                v.statustext(SEVERITY_ERROR, f"Auto: missing take-off command (item {it.seq}); disarmed")
                v.armed = False
                v.mission_state = STATE_NOT_STARTED
                return True
            alt = v.p.takeoff_alt
            if kind in (Kind.WAYPOINT, Kind.LOITER_TIME, Kind.LOITER_UNLIM):
                alt = max(alt, float(target_enu(it, v.place())[2] - v.home_enu[2]))
            v.statustext(SEVERITY_INFO, f"taking off to {alt:.2f} m before item {it.seq}")
            if self.take_off(alt) != "ok":
                return True
        outcome = self._run(it, kind)
        if outcome == "ok":
            self._advance(it)
        return True

    def _target(self, it: MissionItem) -> np.ndarray:
        v = self.v
        if has_position(it):
            return target_enu(it, v.place())
        here = v.body.state().position
        return np.array([here[0], here[1], target_enu(it, v.place())[2]])

    def _run(self, it: MissionItem, kind: Kind) -> str:
        v = self.v
        if kind in (Kind.WAYPOINT, Kind.LOITER_TIME, Kind.LOITER_UNLIM):
            target = self._target(it)
            yaw = None if kind != Kind.WAYPOINT or math.isnan(it.param4) else heading_deg_to_yaw_enu(it.param4)
            r = self.fly_to(target, yaw)
            if r != "ok":
                return r
            if kind == Kind.LOITER_UNLIM:
                self._loiter_seq = it.seq
                v.conn.mav.mission_item_reached_send(it.seq)
                return "holding"
            hold = max(0.0, it.param1) if not math.isnan(it.param1) else 0.0
            return self.hover(hold, target) if hold > 0 else "ok"
        if kind == Kind.TAKEOFF:
            return self.take_off(float(target_enu(it, v.place())[2] - v.home_enu[2]))
        if kind == Kind.LAND:
            return self.land(target_enu(it, v.place())[:2] if has_position(it) else None) if not v.landed else "ok"
        if kind == Kind.RTL:
            return self.rtl() if not v.landed else "ok"
        if kind == Kind.DELAY:
            if not it.param1 >= 0:  # negative (a time of day) or NaN
                v.statustext(SEVERITY_INFO, f"item {it.seq}: NAV_DELAY to a time of day skipped")
                return "ok"
            return self.hover(it.param1, v.body.state().position) if not v.landed else "ok"
        if kind == Kind.GIMBAL:
            if not math.isnan(it.param1):
                self.pitch_target = -math.radians(it.param1)
            return "ok"
        if kind == Kind.SPEED:
            from leafnbv.flight.mavlink.vehicle_commands import change_speed

            change_speed(v, it.param1, it.param2)
            return "ok"
        if kind == Kind.CAPTURE:
            return self._capture(_i(it.param4) if it.param4 > 0 else len(v.captures) + 1)
        if kind == Kind.JUMP:
            left = self._jumps.get(it.seq, _i(it.param2))
            if left != 0 and 0 <= _i(it.param1, -1) < len(v.mission):
                self._jumps[it.seq] = left - 1 if left > 0 else left
                v.current = _i(it.param1)
                v.send_message("MISSION_CURRENT")
                return "jumped"
            return "ok"
        if kind == Kind.SET_HOME:
            if _i(it.param1) == 1 or not has_position(it):
                here = v.body.state().position
                v.home_enu = here - ([0.0, 0.0, v.p.landed_height] if v.landed else [0.0, 0.0, 0.0])
            else:
                v.home_enu = target_enu(it, v.place())
            v.send_message("HOME_POSITION")
            return "ok"
        v.statustext(SEVERITY_INFO, f"item {it.seq}: {command_name(it.command)} skipped (does not move the vehicle)")
        return "ok"

    def _capture(self, index: int) -> str:
        v = self.v
        if abs(v.body.gimbal_target - self.pitch_target) > 1e-6:
            r = self.fly_to(v.body.state().position)  # hold still while the gimbal turns
            if r != "ok":
                return r
        frame = v.camera(v.world, v.body) if v.camera is not None else None
        v.captures.append(frame)
        s = v.body.state()
        lat, lon, alt = enu_to_geodetic(s.position, v.origin)
        q = s.quat_xyzw
        v.conn.mav.camera_image_captured_send(int(v.t * 1000), int(time.time() * 1e6), 0, int(round(lat * 1e7)),
                                              int(round(lon * 1e7)), int(round((v.origin.alt + alt) * 1000)),
                                              int(round((alt - v.home_enu[2]) * 1000)),
                                              [float(q[3]), float(q[0]), float(q[1]), float(q[2])], index, 1,
                                              f"depth://capture_{index:03d}".encode())
        return "ok"
