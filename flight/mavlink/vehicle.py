"""A simulated MAVLink 2 autopilot for any ground station, flying the pybullet quadrotor and its controller.

It announces itself as ArduCopter or PX4 (:mod:`.modes`) and speaks what
MAVSDK, MAVProxy and QGroundControl use: the mission protocol with replies
addressed to the requester (:mod:`.mission_server`); COMMAND_LONG /
COMMAND_INT for arming, DO_SET_MODE in its flavour's encoding,
MISSION_START, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_REPOSITION,
DO_PAUSE_CONTINUE, DO_SET_HOME, REQUEST_MESSAGE (AUTOPILOT_VERSION,
HOME_POSITION, ...) and SET_MESSAGE_INTERVAL, each answered with a
COMMAND_ACK to its sender; offboard SET_POSITION_TARGET_LOCAL_NED /
GLOBAL_INT in GUIDED (OFFBOARD); and a stream of HEARTBEAT, SYS_STATUS,
GPS_RAW_INT, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE,
HOME_POSITION, EXTENDED_SYS_STATE and MISSION_CURRENT (:mod:`.telemetry`),
plus MISSION_ITEM_REACHED and CAMERA_IMAGE_CAPTURED.  What it cannot do it
refuses with the protocol's error code and a STATUSTEXT; it never stops
serving because of what a ground station sent.

Time: ``params.speed`` None runs lockstep (physics as fast as it goes, the
vehicle clock is simulated time); a number paces the physics to the wall
clock at that many times real time.  While no leg is flown the body rests
(landed, or hovering exactly where it stopped: physics is not stepped) and
the clock follows the wall clock.  How the vehicle flies is in
:mod:`.vehicle_flight`.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
from pymavlink import mavutil

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import FlyParams
from leafnbv.flight.mavlink import telemetry as tm
from leafnbv.flight.mavlink.frames import Home
from leafnbv.flight.mavlink.items import Geofence, Place, check_item, has_position, target_enu
from leafnbv.flight.mavlink.mission import MissionItem
from leafnbv.flight.mavlink.mission_server import (SEVERITY_ERROR, SEVERITY_INFO, SEVERITY_WARNING, MissionServer,
                                                   TransferTimeouts)
from leafnbv.flight.mavlink.modes import FLAVOURS, Behaviour, Mode
from leafnbv.flight.mavlink.offboard import Offboard
from leafnbv.flight.mavlink.vehicle_flight import Pilot
from leafnbv.flight.trajectory import Limits

mav = mavutil.mavlink
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = (mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_TEMPORARILY_REJECTED,
                                                       mav.MAV_RESULT_DENIED, mav.MAV_RESULT_UNSUPPORTED,
                                                       mav.MAV_RESULT_FAILED)
FORCE_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2 that forces (common.xml)
STATE_NO_MISSION, STATE_NOT_STARTED, STATE_ACTIVE, STATE_PAUSED, STATE_COMPLETE = 1, 2, 3, 4, 5


@dataclass(frozen=True)
class VehicleParams:
    system: int = 1
    component: int = 1
    flavour: str = "ardupilot"
    """"ardupilot" (ArduCopter conventions: item 0 is home, custom modes by number) or "px4"."""
    heartbeat_hz: float = 1.0
    status_hz: float = 2.0
    """SYS_STATUS, GPS_RAW_INT, EXTENDED_SYS_STATE, MISSION_CURRENT per second."""
    position_hz: float = 10.0
    """GLOBAL_POSITION_INT, LOCAL_POSITION_NED per second."""
    attitude_hz: float = 10.0
    speed: float | None = None
    """None: lockstep; else times real time."""
    landed_height: float = 0.05
    """Metres above the ground where the body rests when landed (the mission loop's landing height)."""
    takeoff_alt: float = 0.3
    """Metres above home for a take-off that names no altitude."""
    rtl_alt: float | None = None
    """Metres above home RTL climbs to before flying home (None: stays at its altitude)."""
    max_items: int = 1000
    """A limit of our own; a real autopilot's depends on its storage."""
    poll_every: int = 4
    """Physics steps between reads of the link while flying."""
    transfer: TransferTimeouts = TransferTimeouts()
    """The mission protocol's timeouts and retries on the vehicle's side (default: the protocol document's)."""


class SimVehicle:
    """Serve MAVLink on ``conn`` (a pymavlink connection) for ``body`` flying in ``world`` (None: protocol only).

    ``home``: the geodetic point of world (0, 0, 0); ``home_enu`` (3,) metres world the vehicle's home
    (default: below the body at the landed height); ``fence`` the geofence targets must lie in;
    ``camera(world, body) -> frame`` renders a capture.
    """

    def __init__(self, conn, world, body, home: Home, limits: Limits, camera=None, params: VehicleParams = VehicleParams(),
                 fence: Geofence | None = None, home_enu=None, fly_params: FlyParams = FlyParams()):
        self.conn, self.world, self.body, self.origin, self.limits = conn, world, body, home, limits
        self.max_limits = limits
        """The vehicle's own limits; DO_CHANGE_SPEED sets :attr:`limits` below them."""
        self.camera, self.p, self.fence, self.fly_params = camera, params, fence, fly_params
        conn.mav.srcSystem, conn.mav.srcComponent = params.system, params.component
        self.flavour = FLAVOURS[params.flavour]
        self.ctl = GeometricController(body.p) if body is not None else None
        start = body.state().position if body is not None else np.zeros(3)
        if home_enu is None:
            home_enu = start - [0.0, 0.0, params.landed_height] if body is not None else start
        self.home_enu = np.asarray(home_enu, float)
        self.landed = bool(body is None or start[2] <= self.home_enu[2] + params.landed_height + 0.01)
        self.armed = self.crashed = False
        self.mode: Mode = self.flavour.mode(self.flavour.boot_mode)
        self.server = MissionServer(conn.mav, self._check_item, self.statustext, self._on_mission,
                                    fence_items=lambda: [fence.as_fence_item(home)] if fence else [],
                                    timeouts=params.transfer, max_items=params.max_items, can_clear=self._can_clear)
        self.streams = tm.Streams(params.heartbeat_hz, params.status_hz, params.position_hz, params.attitude_hz)
        self.t = 0.0
        self._anchor = (time.monotonic(), 0.0)
        self.current, self.mission_state = 0, STATE_NO_MISSION
        self.pilot = Pilot(self)
        self.offboard = Offboard(self)
        self.components: list = []
        """Other components of this system on the same link (a camera): each has ``handle(m) -> bool`` (True:
        the message was for it) and ``tick()`` (its own heartbeat), called by :meth:`handle` and :meth:`stream`."""
        self.interrupt = False
        self.captures: list = []
        self.guided_target = None
        self.setpoints_received = 0
        self.reached: list[int] = []
        self.statustexts: list[tuple[int, str]] = []
        self.flown = 0.0
        self.flight_seconds = 0.0
        self.path: list = []
        self.status = "IDLE"
        self.battery = None
        """A :class:`~.battery_report.BatteryLink` (the modelled battery and its failsafe), or None: the fixed guess."""
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._text_id = 0

    # ------------------------------------------------------------------ state
    @property
    def mission(self) -> list[MissionItem]:
        return self.server.mission

    @property
    def behaviour(self) -> Behaviour:
        return self.mode.behaviour

    def place(self) -> Place:
        return Place(self.origin, tuple(self.home_enu))

    def _home_slot(self, seq: int) -> bool:
        return self.flavour.name == "ardupilot" and seq == 0

    def is_home_position(self, it: MissionItem) -> bool:
        """A home line: a global NAV_WAYPOINT within 0.1 m of our home.  Mission Planner writes one as
        line 0; MAVSDK's Mission Planner importer adds its own home item before it, so it can come as 1."""
        return (it.command == 16 and it.frame in (0, 5) and has_position(it)
                and bool(np.linalg.norm(target_enu(it, self.place()) - self.home_enu) < 0.1))

    def _check_item(self, so_far, it: MissionItem):
        home = self._home_slot(it.seq) or self.is_home_position(it)  # skipped when flown: it is where we start
        return check_item(it, self.place(), self.fence, self.p.landed_height, home_slot=home)

    def _can_clear(self):
        if self.flavour.name == "ardupilot" and self.armed and self.behaviour == Behaviour.MISSION and not self.landed:
            return "mission cannot be cleared while flying it in AUTO"
        return None

    def _on_mission(self, items):
        self.current = 1 if self.flavour.name == "ardupilot" and len(items) > 1 else 0
        self.mission_state = STATE_NOT_STARTED if items else STATE_NO_MISSION
        self.pilot.reset_mission()
        self.interrupt = self.behaviour == Behaviour.MISSION
        self.status = "IDLE" if self.status in ("COMPLETED", "IDLE") else self.status

    def snapshot(self, state=None) -> tm.Snapshot:
        if state is None and self.body is not None:
            state = self.body.state()
        if state is None:
            pos, vel, q, om = self.home_enu, np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3)
        else:
            pos, vel, q, om = state.position, state.velocity, state.quat_xyzw, state.omega
        b = self.behaviour
        flags = (mav.MAV_MODE_FLAG_GUIDED_ENABLED if b not in (Behaviour.MANUAL,) else 0) | (
            mav.MAV_MODE_FLAG_AUTO_ENABLED if b in (Behaviour.MISSION, Behaviour.RTL, Behaviour.LAND, Behaviour.TAKEOFF) else 0)
        status = (mav.MAV_STATE_EMERGENCY if self.crashed else mav.MAV_STATE_ACTIVE if self.armed
                  else mav.MAV_STATE_STANDBY)
        return tm.Snapshot(self.t, pos, vel, q, om, self.armed, self.mode.custom_mode, flags, status,
                           self.pilot.landed_state(), self.home_enu, self.current, len(self.mission), self.mission_state,
                           b == Behaviour.MISSION)

    # ---------------------------------------------------------------- sending
    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-character chunks (MAVLink 2 id / chunk_seq) when longer."""
        self.statustexts.append((severity, text))
        raw = text.encode("ascii", "replace")
        chunks = [raw[k:k + 50] for k in range(0, len(raw), 50)] or [b""]
        self._text_id = (self._text_id % 65535) + 1 if len(chunks) > 1 else self._text_id
        for k, c in enumerate(chunks):
            self.conn.mav.statustext_send(severity, c, self._text_id if len(chunks) > 1 else 0, k)

    def send_message(self, name: str, snap: tm.Snapshot | None = None) -> bool:
        snap = snap or self.snapshot()
        m = self.conn.mav
        send = {"HEARTBEAT": lambda: tm.send_heartbeat(m, snap, self.flavour.autopilot),
                "SYS_STATUS": lambda: tm.send_sys_status(m, snap, self.fence is not None, self.battery),
                "BATTERY_STATUS": (lambda: self.battery.send_status(m)) if self.battery is not None else None, "GPS_RAW_INT": lambda: tm.send_gps_raw(m, snap, self.origin),
                "GLOBAL_POSITION_INT": lambda: tm.send_position(m, snap, self.origin),
                "LOCAL_POSITION_NED": lambda: None,  # sent with GLOBAL_POSITION_INT
                "ATTITUDE": lambda: tm.send_attitude(m, snap), "HOME_POSITION": lambda: tm.send_home(m, snap, self.origin),
                "EXTENDED_SYS_STATE": lambda: tm.send_extended_state(m, snap),
                "MISSION_CURRENT": lambda: tm.send_mission_current(m, snap),
                "AUTOPILOT_VERSION": lambda: tm.send_autopilot_version(m, self.flavour.name, self.p.system)}.get(name)
        if send is None:
            return False
        send()
        return True

    def stream(self, state=None) -> None:
        for c in self.components:
            c.tick()
        due = self.streams.due_now(self.t, time.monotonic())
        if due:
            snap = self.snapshot(state)
            for name in due:
                self.send_message(name, snap)

    # ----------------------------------------------------------------- clock
    def reanchor(self) -> None:
        self._anchor = (time.monotonic(), self.t)

    def pace(self, t: float) -> None:
        """Sleep until the wall clock catches up with vehicle time ``t`` (paced runs only)."""
        if self.p.speed is None:
            return
        wall0, t0 = self._anchor
        ahead = wall0 + (t - t0) / self.p.speed - time.monotonic()
        if ahead > 0.002:
            time.sleep(ahead)
        elif ahead < -0.25:  # the machine cannot keep up: carry on from here rather than sprint to catch up
            self.reanchor()

    def _idle_clock(self) -> None:
        wall0, t0 = self._anchor
        self.t = t0 + (time.monotonic() - wall0) * (self.p.speed or 1.0)

    # -------------------------------------------------------------- receiving
    def poll(self, timeout: float = 0.0) -> None:
        """Handle everything waiting on the link (waiting up to ``timeout`` s for the first message)."""
        while True:
            # pymavlink's recv_match gives up before reading when timeout=0: a non-blocking read needs None
            m = self.conn.recv_match(blocking=timeout > 0, timeout=timeout if timeout > 0 else None)
            if m is None:
                break
            self.handle(m)
            timeout = 0.0
        self.server.tick()

    def handle(self, m) -> None:
        t = m.get_type()
        if t == "BAD_DATA" or (m.get_srcSystem(), m.get_srcComponent()) == (self.p.system, self.p.component):
            return
        if getattr(m, "target_system", 0) not in (0, self.p.system):
            return
        if any(c.handle(m) for c in self.components):
            return
        if getattr(m, "target_component", 0) not in (0, self.p.component):
            return
        try:
            self._dispatch(m, t)
        except (ValueError, OverflowError) as exc:  # a value from the link we cannot use: say so, keep serving
            self.statustext(SEVERITY_WARNING, f"{t} ignored: {exc}"[:100])

    def _dispatch(self, m, t: str) -> None:
        from leafnbv.flight.mavlink import vehicle_commands as vc

        if self.server.handle(m):
            return
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            vc.command(self, m)
        elif t == "SET_MODE":
            mode = self.flavour.by_custom(int(m.custom_mode))
            if mode is not None:
                self.request_mode(mode)
        elif t == "MISSION_SET_CURRENT":
            self.set_current(int(m.seq))
        elif t in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
            vc.setpoint(self, m)
        elif t == "REQUEST_DATA_STREAM":
            self.streams.request_stream(int(m.req_stream_id), int(m.req_message_rate), bool(m.start_stop))
        elif t in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            vc.params(self, m)
        elif t == "TIMESYNC" and m.tc1 == 0:
            self.conn.mav.timesync_send(int(time.monotonic() * 1e9), m.ts1)

    # ------------------------------------------------------------ state changes
    def request_mode(self, mode: Mode) -> int:
        """A ground station's or companion's mode request: :meth:`set_mode` unless the flavour's setpoint-stream
        rule refuses it (PX4 enters OFFBOARD only while setpoints arrive)."""
        why = self.offboard.refuse_entry(mode) if mode != self.mode else None
        if why is not None:
            self.statustext(SEVERITY_WARNING, why)
            return TEMP_REJECTED
        return self.set_mode(mode)

    def set_mode(self, mode: Mode) -> int:
        """Switch mode if the vehicle can be in it now; a MAV_RESULT."""
        b = mode.behaviour
        if b == Behaviour.MANUAL and not self.landed:
            self.statustext(SEVERITY_WARNING, f"{mode.name} needs a pilot: refused in flight")
            return TEMP_REJECTED
        if b == Behaviour.MISSION and not self.flyable_items():
            self.statustext(SEVERITY_WARNING, f"{mode.name}: no mission")
            return DENIED
        if b == Behaviour.TAKEOFF and not self.armed:
            self.statustext(SEVERITY_WARNING, "take-off: arm first")
            return TEMP_REJECTED
        if mode != self.mode:
            self.mode = mode
            self.interrupt = True
            if b == Behaviour.TAKEOFF:
                self.pilot.request_takeoff(None)
            if b == Behaviour.MISSION and self.mission_state == STATE_COMPLETE:
                self.set_current(1 if self.flavour.name == "ardupilot" else 0)
            if b == Behaviour.MISSION and self.mission_state == STATE_PAUSED:
                self.mission_state = STATE_ACTIVE
            elif self.mission_state == STATE_ACTIVE and b != Behaviour.MISSION:
                self.mission_state = STATE_PAUSED
            self.statustext(SEVERITY_INFO, f"mode {mode.name}")
        return ACCEPTED

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.mission):
            self.statustext(SEVERITY_ERROR, f"no mission item {seq}")
            return False
        self.current = seq
        self.pilot.reset_mission()
        if self.mission_state == STATE_COMPLETE:
            self.mission_state = STATE_NOT_STARTED
        self.interrupt = self.behaviour == Behaviour.MISSION
        self.send_message("MISSION_CURRENT")
        return True

    def flyable_items(self) -> list[MissionItem]:
        return [it for it in self.mission if not self._home_slot(it.seq)]

    def arm(self, arm: bool, force: bool = False) -> int:
        if arm:
            if self.crashed:
                self.statustext(SEVERITY_ERROR, "arming refused: the vehicle crashed")
                return FAILED
            if self.behaviour in (Behaviour.RTL, Behaviour.LAND) and self.landed:
                self.statustext(SEVERITY_WARNING, f"arming refused in {self.mode.name}")
                return TEMP_REJECTED
            if not self.armed and self.landed and self.body is not None:
                self.home_enu = self.body.state().position - [0.0, 0.0, self.p.landed_height]
            self.interrupt = self.interrupt or not self.armed
            self.armed = True
            return ACCEPTED
        if self.armed and not self.landed:
            self.statustext(SEVERITY_WARNING, "disarm refused in flight: land first")
            return TEMP_REJECTED if not force else DENIED
        self.interrupt = self.interrupt or self.armed
        self.armed = False
        return ACCEPTED

    def target_of(self, frame: int, x: int, y: int, z: float) -> np.ndarray:
        """(3,) ENU of a position given as a MISSION_ITEM_INT would carry it."""
        return target_enu(MissionItem(0, frame, 16, x=x, y=y, z=z), self.place())

    # ---------------------------------------------------------------- serving
    def serve(self, wall_timeout: float = 120.0) -> None:
        """Answer the link and fly until ``stop()`` (or ``wall_timeout`` s of wall time)."""
        end = time.monotonic() + wall_timeout
        self.reanchor()
        while not self._stop.is_set() and time.monotonic() < end:
            self._idle_clock()
            if self.battery is not None:
                self.battery.on_idle(self)
            self.stream()
            self.poll(timeout=0.01)
            if self.pilot.act():
                self.reanchor()
        self.finished.set()

    def stop(self) -> None:
        """Stop serving (from any thread or a signal handler): a leg in flight stops at its next step."""
        self._stop.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    # -------------------------------------------------- compatibility helpers
    def fly_guided(self) -> bool:
        """Fly to the latest GUIDED setpoint now; False if there is none or the flight failed."""
        return self.pilot.fly_guided()

