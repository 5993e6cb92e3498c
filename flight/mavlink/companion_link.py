"""A companion computer's side of the MAVLink link: telemetry, commands, streamed setpoints, the camera.

One reader thread takes everything the vehicle sends (its autopilot component and its camera component)
into a :class:`~leafnbv.flight.mavlink.companion_telemetry.Telemetry`.  A keeper thread sends the
companion's HEARTBEAT (``MAV_TYPE_ONBOARD_CONTROLLER``) and, while no trajectory is being streamed, the
setpoint that holds the vehicle where the last one ended (PX4 leaves OFFBOARD when setpoints stop;
ArduCopter ignores the repeats).

:meth:`CompanionLink.fly` streams a chain of Ruckig legs as SET_POSITION_TARGET_LOCAL_NED samples
(position, velocity, acceleration, yaw, yaw rate; every ``sample_dt`` s of the chain, stamped on the
chain's own clock), at most ``lead`` s ahead of the vehicle's clock, waits until the vehicle has settled at
the end (the settle rule of :class:`~leafnbv.flight.fly.FlyParams`, judged on telemetry), and returns a
:class:`~leafnbv.flight.fly.FlightLog` built from the telemetry, whose flown length is what the vehicle's
own position reports add up to.

Anything that is not the companion's to decide ends a wait with :class:`CompanionStopped`: no HEARTBEAT
for ``link_timeout`` s (the link is lost), a mode the companion did not ask for (the pilot or a ground
station took over, or the autopilot's failsafe), disarming, a crash STATUSTEXT.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
from pymavlink import mavutil
from scipy.spatial.transform import Rotation

from leafnbv.flight.fly import FlightLog, FlyParams
from leafnbv.flight.mavlink.frames import Home, enu_to_ned
from leafnbv.flight.mavlink import companion_camera
from leafnbv.flight.mavlink.companion_stop import CompanionStopped, authority_lost
from leafnbv.flight.mavlink.companion_telemetry import (Telemetry, chain_reference, is_settled, record, sample_times,
                                                        telemetry_log)
from leafnbv.flight.mavlink.modes import Behaviour, Flavour, flavour_of

mav = mavutil.mavlink
COMPANION_COMPONENT = mav.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
MASK_POSITION_ONLY = (mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
                      | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
                      | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                      | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


@dataclass(frozen=True)
class CompanionParams:
    sample_dt: float = 0.02
    """Seconds between streamed samples (50 Hz; PX4 wants more than 2 Hz)."""
    lead: float = 0.5
    """Seconds of reference sent ahead of the vehicle's clock."""
    keep_alive_hz: float = 10.0
    link_timeout: float = 3.0
    """Wall seconds without a HEARTBEAT from the autopilot before the link counts as lost."""
    command_timeout: float = 1.0
    retries: int = 5
    capture_timeout: float = 2.0
    """Wall seconds to wait for CAMERA_IMAGE_CAPTURED before asking the camera for it again."""
    telemetry_hz: float = 50.0
    """LOCAL_POSITION_NED / ATTITUDE rate asked for (SET_MESSAGE_INTERVAL)."""
    settle_margin: float = 0.2
    """Vehicle seconds of steadiness beyond the settle dwell before a flight counts as arrived."""
    flight_timeout: float = 120.0
    """Wall seconds a single flight may take."""
    low_battery: float = 20.0
    """Percent: SYS_STATUS battery_remaining at or below this names a failsafe as a low-battery one."""


class CompanionLink:
    """The companion's link to system ``target_system`` over ``conn`` (a pymavlink connection)."""

    def __init__(self, conn, target_system: int, origin: Home, params: CompanionParams = CompanionParams(),
                 fly_params: FlyParams = FlyParams()):
        self.conn, self.ts, self.origin, self.p, self.fp = conn, target_system, origin, params, fly_params
        conn.mav.srcSystem, conn.mav.srcComponent = target_system, COMPANION_COMPONENT
        self.tel = Telemetry()
        self.flavour: Flavour | None = None
        self.expected_mode: int | None = None
        """The custom_mode the companion asked for; another one seen on a HEARTBEAT stops it."""
        self.hold: tuple | None = None
        """What the keeper re-sends: ("sample", t_ms, p, yaw) the last streamed sample, or ("position", p, yaw)."""
        self.streaming = False
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._cond = threading.Condition()
        self._threads = [threading.Thread(target=self._read, name="companion-reader", daemon=True),
                         threading.Thread(target=self._keep, name="companion-keeper", daemon=True)]
        self.t_stream = 0
        """Milliseconds of the stream clock used so far (every flight's samples continue it)."""
        self.captures_seen = 0
        self.setpoints_sent = 0
        for th in self._threads:
            th.start()

    # ------------------------------------------------------------- threads
    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.05)
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                continue
            if m is None or m.get_type() == "BAD_DATA" or m.get_srcSystem() != self.ts:
                continue
            self._take(m)

    def _take(self, m) -> None:
        own = self.conn.mav.srcComponent
        if getattr(m, "target_component", 0) not in (0, own) or getattr(m, "target_system", 0) not in (0, self.ts):
            return
        with self._cond:
            record(self.tel, m, time.monotonic())
            self._cond.notify_all()

    def _keep(self) -> None:
        next_hb = 0.0
        period = 1.0 / self.p.keep_alive_hz
        while not self._stop.wait(period):
            now = time.monotonic()
            with self._send_lock:
                if now >= next_hb:
                    next_hb = now + 1.0
                    self.conn.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                                 mav.MAV_STATE_ACTIVE)
                if not self.streaming and self.hold is not None:
                    self._send_hold()

    def _send_hold(self) -> None:
        h = self.hold
        if h[0] == "sample":
            _, t_ms, p, yaw = h
            self._send_sample(t_ms, p, np.zeros(3), np.zeros(3), yaw, 0.0)
        else:
            _, p, yaw = h
            n, e, d = enu_to_ned(p)
            self.conn.mav.set_position_target_local_ned_send(0, self.ts, 1, mav.MAV_FRAME_LOCAL_NED, MASK_POSITION_ONLY,
                                                             float(n), float(e), float(d), 0, 0, 0, 0, 0, 0,
                                                             float(np.pi / 2 - yaw), 0)
            self.setpoints_sent += 1

    def _send_sample(self, t_ms: int, p, v, a, yaw: float, yaw_rate: float) -> None:
        n, e, d = enu_to_ned(p)
        vn, ve, vd = enu_to_ned(v)
        an, ae, ad = enu_to_ned(a)
        self.conn.mav.set_position_target_local_ned_send(int(t_ms) & 0xFFFFFFFF, self.ts, 1, mav.MAV_FRAME_LOCAL_NED, 0,
                                                         float(n), float(e), float(d), float(vn), float(ve), float(vd),
                                                         float(an), float(ae), float(ad), float(np.pi / 2 - yaw),
                                                         float(-yaw_rate))
        self.setpoints_sent += 1

    def close(self) -> None:
        """Stop both threads (the companion stops commanding: no more keep-alives)."""
        self._stop.set()
        for th in self._threads:
            th.join(2.0)

    def capture(self, sequence: int):
        """One image through the camera protocol: :func:`~.companion_camera.capture`."""
        return companion_camera.capture(self, sequence)

    def camera_pose(self, img, frame_pose=None):
        """The capture's camera pose: :func:`~.companion_camera.camera_pose`."""
        return companion_camera.camera_pose(img, self.origin, frame_pose)

    def stop_commanding(self) -> None:
        """Stop sending setpoints (the keeper goes on with the companion's HEARTBEAT only)."""
        self.hold = None
        self.streaming = False

    # ------------------------------------------------------------- waiting
    def now(self) -> float:
        """Vehicle seconds of the newest position report (0 before any)."""
        with self._cond:
            return self.tel.positions[-1][0] if self.tel.positions else 0.0

    def problem(self) -> CompanionStopped | None:
        """What ends the companion's authority now, if anything (:func:`~.companion_stop.authority_lost`)."""
        return authority_lost(self.tel, self.expected_mode, self.flavour, self.p.link_timeout, self.p.low_battery,
                              time.monotonic())

    def wait_for(self, cond, timeout: float, what: str, check: bool = True):
        """Wait (wall seconds) until ``cond()`` is truthy; raise :class:`CompanionStopped` on a problem first."""
        end = time.monotonic() + timeout
        while True:
            with self._cond:
                got = cond()
                if got:
                    return got
                self._cond.wait(0.02)
            if check:
                bad = self.problem()
                if bad is not None:
                    raise bad
            if time.monotonic() > end:
                if time.monotonic() - self.tel.heartbeat_wall > self.p.link_timeout:
                    raise CompanionStopped("link lost", f"{what}: no answer, and no HEARTBEAT for "
                                           f"{self.p.link_timeout:.0f} s: the link is lost")
                raise CompanionStopped("refused", f"{what}: nothing within {timeout:.1f} s")

    # ------------------------------------------------------------ commands
    def connect(self, timeout: float = 30.0):
        """Wait for the autopilot's HEARTBEAT (sending ours meanwhile); its flavour; faster telemetry asked for."""
        end = time.monotonic() + timeout
        while self.tel.autopilot is None and time.monotonic() < end:
            with self._send_lock:
                self.conn.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                             mav.MAV_STATE_ACTIVE)
            with self._cond:
                self._cond.wait(0.25)
        if self.tel.autopilot is None:
            raise CompanionStopped("link lost", f"no HEARTBEAT from system {self.ts} within {timeout:.0f} s")
        self.flavour = flavour_of(self.tel.autopilot)
        us = 1e6 / self.p.telemetry_hz
        for msg_id in (33, 32, 30):  # GLOBAL_POSITION_INT (carries LOCAL_POSITION_NED here), LOCAL_POSITION_NED, ATTITUDE
            self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us, check=False, required=False)
        self.wait_for(lambda: len(self.tel.positions) > 0, 10.0, "position telemetry", check=False)
        return self.flavour

    def command(self, command: int, *params: float, component: int = 1, check: bool = True,
                required: bool = True, took_effect=None) -> int:
        """COMMAND_LONG with retries until its COMMAND_ACK; the MAV_RESULT (raises when ``required`` and refused).
        ``took_effect()``, for a command that must not run twice: when a re-sent copy is refused, True if the
        first copy did run (its ACK was lost or late), waited for up to ``command_timeout``; it then counts as
        accepted."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(self.p.retries + 1):
            with self._cond:
                n = len(self.tel.acks)
            with self._send_lock:
                self.conn.mav.command_long_send(self.ts, component, command, min(attempt, 255), *p)
            try:
                ack = self.wait_for(lambda: next((a for a in list(self.tel.acks)[n:] if a[0] == component
                                                  and a[1] == command and a[2] != mav.MAV_RESULT_IN_PROGRESS), None),
                                    self.p.command_timeout, f"command {command}", check=check)
            except CompanionStopped as exc:
                if exc.why != "refused":
                    raise
                continue
            if ack[2] != mav.MAV_RESULT_ACCEPTED and attempt > 0 and took_effect is not None:
                try:
                    self.wait_for(took_effect, self.p.command_timeout, f"command {command} taking effect",
                                  check=check)
                    return mav.MAV_RESULT_ACCEPTED
                except CompanionStopped as exc:
                    if exc.why != "refused":
                        raise
            if ack[2] != mav.MAV_RESULT_ACCEPTED and required:
                e = mav.enums["MAV_CMD"].get(command)
                name = e.name.removeprefix("MAV_CMD_") if e is not None else str(command)
                texts = "; ".join(t for _, t in self.tel.statustexts[-2:])
                raise CompanionStopped("refused", f"{name} refused ({mav.enums['MAV_RESULT'][ack[2]].name}): {texts}")
            return ack[2]
        raise CompanionStopped("link lost" if time.monotonic() - self.tel.heartbeat_wall > self.p.link_timeout
                               else "refused", f"command {command}: no COMMAND_ACK after {self.p.retries + 1} tries")

    def set_mode(self, behaviour: Behaviour) -> None:
        mode = self.flavour.for_role(behaviour)
        self.expected_mode = None  # no alarm while it changes
        self.command(mav.MAV_CMD_DO_SET_MODE, *self.flavour.set_mode_params(mode), check=False)
        self.wait_for(lambda: self.tel.custom_mode == mode.custom_mode, 5.0, f"mode {mode.name}", check=False)
        self.expected_mode = mode.custom_mode

    def position(self) -> np.ndarray:
        with self._cond:
            return np.array(self.tel.positions[-1][1])

    def hold_here(self, yaw: float) -> None:
        """Keep-alive setpoints at the vehicle's position now (before any streamed flight)."""
        self.hold = ("position", self.position(), float(yaw))

    def set_gimbal(self, pitch: float) -> None:
        """MAV_CMD_DO_MOUNT_CONTROL: ``pitch`` radians down (ours) as degrees up (MAVLink's)."""
        self.command(mav.MAV_CMD_DO_MOUNT_CONTROL, float(-np.degrees(pitch)), 0, 0, 0, 0, 0, 2)

    def arm(self) -> None:
        self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, check=False)
        self.wait_for(lambda: self.tel.armed, 5.0, "arming", check=False)

    def wait_stream(self, seconds: float = 0.5) -> None:
        """Let the keeper's setpoints run for ``seconds`` (PX4 enters OFFBOARD only on a stream above 2 Hz)."""
        n = self.setpoints_sent
        self.wait_for(lambda: self.setpoints_sent >= n + max(3, int(seconds * self.p.keep_alive_hz)), 10 * seconds + 2,
                      "the setpoint stream", check=False)

    def take_off(self, alt: float, target) -> None:
        """MAV_CMD_NAV_TAKEOFF (ArduCopter, GUIDED): climb ``alt`` metres above home; wait until steady at
        ``target`` (3,) ENU."""
        t_begin = self.now()
        z0 = float(self.position()[2])

        def climbing() -> bool:  # a re-sent NAV_TAKEOFF is refused once the first copy's climb has begun
            return self.tel.landed_state in (mav.MAV_LANDED_STATE_IN_AIR, mav.MAV_LANDED_STATE_TAKEOFF) or \
                float(self.position()[2]) > z0 + 0.01

        self.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, alt, took_effect=climbing)
        self.wait_steady(np.asarray(target, float), t_begin, 0.0)

    def land(self) -> None:
        """The flavour's LAND mode; wait until the autopilot has landed and disarmed."""
        mode = self.flavour.for_role(Behaviour.LAND)
        self.stop_commanding()
        self.expected_mode = None
        self.command(mav.MAV_CMD_DO_SET_MODE, *self.flavour.set_mode_params(mode), check=False)
        self.wait_for(lambda: not self.tel.armed and self.tel.custom_mode == mode.custom_mode, self.p.flight_timeout,
                      "landing", check=False)
        with self._cond:  # the last reports, at rest on the pad
            self._cond.wait(0.2)

    def _yaw_now(self) -> float:
        with self._cond:
            if not self.tel.attitudes:
                return 0.0
            q = self.tel.attitudes[-1][1]
        r = Rotation.from_quat(q).as_matrix()
        return float(np.arctan2(r[1, 0], r[0, 0]))

    def wait_steady(self, target, t_begin: float, min_time: float, reference_s: float | None = None) -> None:
        """Wait until the telemetry after ``t_begin`` (vehicle s) is settled at ``target`` (3,) ENU for the
        settle dwell and margin (:func:`~leafnbv.flight.mavlink.companion_telemetry.is_settled`)."""
        need = self.fp.dwell + self.p.settle_margin
        self.wait_for(lambda: is_settled(self.tel.positions, target, t_begin, min_time, need, self.fp, reference_s),
                      self.p.flight_timeout, "settling at the end of the reference")

    def log_since(self, legs, t_begin: float) -> FlightLog:
        """The telemetry since ``t_begin`` as the flight of ``legs`` (their reference in order)."""
        legs = list(legs)
        ref, total = chain_reference(legs)
        return self._log(legs, ref, t_begin, total)

    # -------------------------------------------------------------- flying
    def fly(self, legs, t_begin: float | None = None, log_legs=None) -> FlightLog:
        """Stream ``legs`` (a chain, at rest at its end) and wait until the vehicle settles there; the flight's
        log from telemetry since ``t_begin`` (vehicle s; default now), against the reference of ``log_legs``
        (default ``legs``: a take-off's climb flown on NAV_TAKEOFF belongs to it too)."""
        p = self.p
        legs = list(legs)
        ref, total = chain_reference(legs)
        times = sample_times(total, p.sample_dt)
        base = self.t_stream + 1000  # a second after the previous stream ended on the stream clock
        stamps = [base + int(round(t * 1000)) for t in times]
        t_start = self.now()
        t_begin = t_start if t_begin is None else t_begin
        end_ref = ref(total)
        self.set_gimbal(float(end_ref[5]))
        self.streaming = True
        sent = 0
        wall_end = time.monotonic() + p.flight_timeout
        try:
            while sent < len(times):
                progress = self.now() - t_start
                with self._send_lock:
                    while sent < len(times) and times[sent] <= progress + p.lead:
                        r = ref(times[sent])
                        v, a = (np.zeros(3), np.zeros(3)) if sent == len(times) - 1 else (r[1], r[2])
                        self._send_sample(stamps[sent], r[0], v, a, r[3], r[4] if sent < len(times) - 1 else 0.0)
                        sent += 1
                bad = self.problem()
                if bad is not None:
                    raise bad
                if time.monotonic() > wall_end:
                    raise CompanionStopped("refused", f"the vehicle did not fly the streamed reference within "
                                           f"{p.flight_timeout:.0f} s")
                time.sleep(0.005)
            with self._send_lock:
                for _ in range(2):  # the end, again: a lost final sample would leave the stream open
                    self._send_sample(stamps[-1], end_ref[0], np.zeros(3), np.zeros(3), end_ref[3], 0.0)
        finally:
            self.hold = ("sample", stamps[-1], np.array(end_ref[0]), float(end_ref[3]))
            self.streaming = False
        self.t_stream = stamps[-1]
        self.wait_steady(np.asarray(end_ref[0], float), t_start, total, reference_s=total)
        if log_legs is not None or t_begin != t_start:
            return self.log_since(legs if log_legs is None else log_legs, t_begin)
        return self._log(legs, ref, t_begin, total)

    def _log(self, legs, ref, t_begin: float, total: float) -> FlightLog:
        with self._cond:
            pos, att = list(self.tel.positions), list(self.tel.attitudes)
        return telemetry_log(pos, att, legs, ref, total, self.p.sample_dt, t_begin)
