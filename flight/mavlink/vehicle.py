"""A simulated MAVLink 2 vehicle on UDP loopback, backed by the pybullet quadrotor and its controller.

It speaks what a dry-run needs of an ArduCopter-like autopilot: HEARTBEAT
and SYS_STATUS, arming and GUIDED/AUTO/LAND modes (COMMAND_ACK), mission
upload/download/clear (applied only when an upload completes), mission
execution (MISSION_CURRENT, MISSION_ITEM_REACHED), offboard
SET_POSITION_TARGET_LOCAL_NED setpoints in GUIDED, telemetry
(LOCAL_POSITION_NED, ATTITUDE, GLOBAL_POSITION_INT at ``telemetry_hz`` of
simulated time) and CAMERA_IMAGE_CAPTURED with a rendered depth capture at
each IMAGE_START_CAPTURE.  It runs in lockstep: physics advances only while
it executes, and every timestamp is simulation time.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
from pymavlink import mavutil
from scipy.spatial.transform import Rotation

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import OK, FlyParams, fly
from leafnbv.flight.mavlink.frames import Home, enu_to_geodetic, enu_to_ned, heading_deg_to_yaw_enu, geodetic_to_enu, ned_to_enu
from leafnbv.flight.mavlink.link import COPTER_MODES
from leafnbv.flight.mavlink.mission import (CMD_DO_MOUNT_CONTROL, CMD_IMAGE_START_CAPTURE, CMD_NAV_LAND, CMD_NAV_TAKEOFF,
                                    CMD_NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT_INT, MissionItem)
from leafnbv.flight.trajectory import Limits, Waypoint, plan_leg

mav = mavutil.mavlink
MODE_NAMES = {v: k for k, v in COPTER_MODES.items()}


@dataclass(frozen=True)
class VehicleParams:
    system: int = 1
    component: int = 1
    telemetry_hz: float = 10.0
    """LOCAL_POSITION_NED, ATTITUDE, GLOBAL_POSITION_INT per second of simulated time."""
    heartbeat_hz: float = 1.0


class SimVehicle:
    """Serve MAVLink on ``conn`` (a pymavlink connection) for a body flying in ``world``.

    ``camera(world, body) -> frame`` renders a capture (injected; flight does not know the camera's scene).
    """

    def __init__(self, conn, world, body, home: Home, limits: Limits, camera=None, params: VehicleParams = VehicleParams()):
        self.conn, self.world, self.body, self.home, self.limits = conn, world, body, home, limits
        self.camera, self.p = camera, params
        conn.mav.srcSystem, conn.mav.srcComponent = params.system, params.component
        self.ctl = GeometricController(body.p) if body is not None else None  # None: protocol only
        self.mission: list[MissionItem] = []
        self._upload: dict | None = None
        self._upload_done = False
        self.armed, self.mode = False, "GUIDED"
        self.current = 0
        self.sim_t = 0.0
        self._next_tel = self._next_hb = 0.0
        self.captures: list = []
        self.guided_target = None
        self.setpoints_received = 0
        self.reached: list[int] = []
        self.flown = 0.0
        self.status = "IDLE"
        self.finished = threading.Event()
        self._stop = threading.Event()

    # ---------------------------------------------------------------- sending
    def _boot_ms(self) -> int:
        return int(self.sim_t * 1000)

    def _heartbeat(self):
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        state = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
        self.conn.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                     COPTER_MODES[self.mode], state)
        self.conn.mav.sys_status_send(0, 0, 0, 0, 12600, -1, -1, 0, 0, 0, 0, 0, 0)

    def _telemetry(self, pos, vel, quat):
        n, e, d = enu_to_ned(pos)
        vn, ve, vd = enu_to_ned(vel)
        self.conn.mav.local_position_ned_send(self._boot_ms(), n, e, d, vn, ve, vd)
        rot = Rotation.from_quat(quat).as_matrix()
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
        roll = np.arctan2(rot[2, 1], rot[2, 2])
        pitch = -np.arcsin(np.clip(rot[2, 0], -1, 1))
        # FLU/ENU -> FRD/NED: roll same, pitch and yaw rates flip, heading from north
        self.conn.mav.attitude_send(self._boot_ms(), roll, -pitch, np.radians(90) - yaw, 0, 0, 0)
        lat, lon, alt = enu_to_geodetic(pos, self.home)
        self.conn.mav.global_position_int_send(self._boot_ms(), int(lat * 1e7), int(lon * 1e7),
                                               int((self.home.alt + alt) * 1000), int(alt * 1000),
                                               int(ve * 100), int(vn * 100), int(-vd * 100),
                                               int(((90 - np.degrees(yaw)) % 360) * 100))

    def _periodic(self, force: bool = False):
        if force or self.sim_t >= self._next_hb:
            self._heartbeat()
            self._next_hb = self.sim_t + 1.0 / self.p.heartbeat_hz
        if self.body is None:
            return
        s = self.body.state()
        if force or self.sim_t >= self._next_tel:
            self._telemetry(s.position, s.velocity, s.quat_xyzw)
            self._next_tel = self.sim_t + 1.0 / self.p.telemetry_hz

    def _replay_telemetry(self, log):
        """Telemetry at the stated rate over a flown stretch (sim time), then a heartbeat."""
        step = 1.0 / self.p.telemetry_hz
        for k in range(len(log.t)):
            if log.t[k] >= self._next_tel:
                self.sim_t = float(log.t[k])
                self._telemetry(log.position[k], log.velocity[k], log.quat_xyzw[k])
                self._next_tel = self.sim_t + step
            if log.t[k] >= self._next_hb:
                self.sim_t = float(log.t[k])
                self._heartbeat()
                self._next_hb = self.sim_t + 1.0 / self.p.heartbeat_hz

    # -------------------------------------------------------------- receiving
    def _ack(self, command, result):
        self.conn.mav.command_ack_send(command, result)

    def _mission_ack(self, result=mav.MAV_MISSION_ACCEPTED):
        self.conn.mav.mission_ack_send(255, 0, result, mav.MAV_MISSION_TYPE_MISSION)

    def handle(self, m) -> None:
        t = m.get_type()
        if t == "BAD_DATA":
            return
        if hasattr(m, "target_system") and m.target_system not in (0, self.p.system):
            return
        if t == "MISSION_COUNT":
            self._upload = {"n": int(m.count), "items": []}
            self._upload_done = False
            if m.count == 0:
                self.mission, self._upload, self._upload_done = [], None, True
                self._mission_ack()
            else:
                self.conn.mav.mission_request_int_send(255, 0, 0, mav.MAV_MISSION_TYPE_MISSION)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.status != "EXECUTING":
            if self._upload is None:
                if self._upload_done:
                    self._mission_ack()  # our ACK was lost: say it again
                return
            up = self._upload
            seq = int(m.seq)
            if seq == len(up["items"]):
                up["items"].append(MissionItem(seq, int(m.frame), int(m.command), float(m.param1), float(m.param2),
                                               float(m.param3), float(m.param4), int(m.x), int(m.y), float(m.z),
                                               int(m.current), int(m.autocontinue)))
            if len(up["items"]) == up["n"]:
                self.mission, self._upload, self._upload_done = up["items"], None, True  # applied only now
                self.current = 0
                self._mission_ack()
            else:
                self.conn.mav.mission_request_int_send(255, 0, len(up["items"]), mav.MAV_MISSION_TYPE_MISSION)
        elif t == "MISSION_REQUEST_LIST":
            self.conn.mav.mission_count_send(255, 0, len(self.mission), mav.MAV_MISSION_TYPE_MISSION)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 <= m.seq < len(self.mission):
                it = self.mission[m.seq]
                self.conn.mav.mission_item_int_send(255, 0, it.seq, it.frame, it.command, it.current, it.autocontinue,
                                                    it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
                                                    mav.MAV_MISSION_TYPE_MISSION)
        elif t == "MISSION_CLEAR_ALL":
            self.mission, self.current = [], 0
            self._mission_ack()
        elif t == "COMMAND_LONG":
            self._command(m)
        elif t == "SET_POSITION_TARGET_LOCAL_NED" and self.mode == "GUIDED" and self.armed:
            # the latest offboard setpoint (ENU position, ENU yaw); flown by fly_guided()
            self.guided_target = (ned_to_enu([m.x, m.y, m.z]), heading_deg_to_yaw_enu(np.degrees(m.yaw)))
            self.setpoints_received += 1

    def _command(self, m):
        c = int(m.command)
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = m.param1 > 0.5
            self._ack(c, mav.MAV_RESULT_ACCEPTED)
        elif c == mav.MAV_CMD_DO_SET_MODE:
            mode = MODE_NAMES.get(int(m.param2))
            if mode is None:
                self._ack(c, mav.MAV_RESULT_UNSUPPORTED)
                return
            if mode == "AUTO" and not self.mission:
                self._ack(c, mav.MAV_RESULT_DENIED)
                return
            self.mode = mode
            self._ack(c, mav.MAV_RESULT_ACCEPTED)
        else:
            self._ack(c, mav.MAV_RESULT_UNSUPPORTED)

    def poll(self, timeout: float = 0.0) -> None:
        while True:
            m = self.conn.recv_match(blocking=timeout > 0, timeout=timeout)
            if m is None:
                return
            self.handle(m)
            timeout = 0.0

    # -------------------------------------------------------------- executing
    def _target_enu(self, it: MissionItem) -> np.ndarray:
        if it.frame == FRAME_GLOBAL_RELATIVE_ALT_INT:
            return geodetic_to_enu(np.array([it.x / 1e7, it.y / 1e7, it.z]), self.home)
        return ned_to_enu(np.array([it.x / 1e4, it.y / 1e4, it.z]))

    def _fly_to(self, target: np.ndarray, yaw: float, pitch: float) -> bool:
        s = self.body.state()
        rot = s.rotation
        a = Waypoint(s.position, float(np.arctan2(rot[1, 0], rot[0, 0])), self.body.gimbal_target)
        log = fly(self.world, self.body, [plan_leg(a, Waypoint(target, yaw, pitch), self.limits)], self.ctl, FlyParams(),
                  t0=self.sim_t)
        self.flown += log.flown_length
        self._replay_telemetry(log)
        self.sim_t = float(log.t[-1]) if len(log.t) else self.sim_t
        self.path.append(log.position)
        if log.status != OK:
            self.status = f"{log.status}: {log.hit}"
        return log.status == OK

    def execute(self) -> None:
        """Run the stored mission to its end (called once armed in AUTO)."""
        self.status, self.path = "EXECUTING", []
        pitch = self.body.gimbal_target
        ground = getattr(getattr(self.world, "plant", None), "ground_z", 0.0) or 0.0
        for k, it in enumerate(self.mission):
            self.current = k
            self.conn.mav.mission_current_send(k)
            self.poll()
            ok = True
            if it.command == CMD_DO_MOUNT_CONTROL:
                pitch = -np.radians(it.param1)
                self.body.set_gimbal(pitch)
            elif it.command in (CMD_NAV_WAYPOINT, CMD_NAV_TAKEOFF):
                s = self.body.state()
                target = self._target_enu(it)
                if it.command == CMD_NAV_TAKEOFF:
                    target = np.array([s.position[0], s.position[1], self._target_enu(it)[2]])
                rot = s.rotation
                yaw = heading_deg_to_yaw_enu(it.param4) if it.command == CMD_NAV_WAYPOINT else float(np.arctan2(rot[1, 0], rot[0, 0]))
                ok = self._fly_to(target, yaw, pitch)
            elif it.command == CMD_NAV_LAND:
                s = self.body.state()
                rot = s.rotation
                ok = self._fly_to(np.array([s.position[0], s.position[1], ground + 0.05]),
                                  float(np.arctan2(rot[1, 0], rot[0, 0])), pitch)
                self.armed = False
            elif it.command == CMD_IMAGE_START_CAPTURE:
                self._capture(int(it.param4))
            if not ok:
                break
            self.reached.append(k)
            self.conn.mav.mission_item_reached_send(k)
        if self.status == "EXECUTING":
            self.status = "COMPLETED"
        self.mode = "LAND" if self.status == "COMPLETED" else self.mode
        self._periodic(force=True)
        self.finished.set()

    def _capture(self, index: int) -> None:
        frame = self.camera(self.world, self.body) if self.camera is not None else None
        self.captures.append(frame)
        s = self.body.state()
        lat, lon, alt = enu_to_geodetic(s.position, self.home)
        q = s.quat_xyzw
        self.conn.mav.camera_image_captured_send(self._boot_ms(), int(time.time() * 1e6), 0, int(lat * 1e7), int(lon * 1e7),
                                                 int((self.home.alt + alt) * 1000), int(alt * 1000),
                                                 [float(q[3]), float(q[0]), float(q[1]), float(q[2])], index, 1,
                                                 f"depth://capture_{index:03d}".encode())

    def fly_guided(self) -> bool:
        """Fly to the latest GUIDED setpoint (lockstep); False if there is none or the flight failed."""
        if self.guided_target is None or self.body is None:
            return False
        pos, yaw = self.guided_target
        self.guided_target = None
        return self._fly_to(np.asarray(pos, float), yaw, self.body.gimbal_target)

    def serve(self, wall_timeout: float = 120.0) -> None:
        """Answer the link until the mission has been executed (or ``wall_timeout`` s pass or stop())."""
        end = time.monotonic() + wall_timeout
        next_idle_hb = 0.0
        while not self._stop.is_set() and time.monotonic() < end:
            if time.monotonic() >= next_idle_hb:  # simulated time stands still while idle: beat on wall time
                self._periodic(force=True)
                next_idle_hb = time.monotonic() + 1.0 / self.p.heartbeat_hz
            self.poll(timeout=0.02)
            if self.armed and self.mode == "AUTO" and self.mission and self.status == "IDLE" and self.body is not None:
                self.execute()
                # keep answering (download after the flight, final heartbeats) until told to stop
            elif self.armed and self.mode == "GUIDED" and self.guided_target is not None and self.body is not None:
                self.path = getattr(self, "path", [])
                self.fly_guided()
        self.finished.set()

    def stop(self) -> None:
        self._stop.set()
