"""``leafnbv mavlink companion``: online RH-CIG (any ``planner.method``) as a companion computer over MAVLink.

The companion is the mission loop of ``leafnbv run``
(:func:`~leafnbv.scenarios.mission.session.run_mission`, the one tour loop)
whose :class:`~leafnbv.scenarios.mission.loop.Mission` moves a vehicle over
a MAVLink link instead of a pybullet body, and takes its frames from the
vehicle's camera component instead of rendering them:

* ``fly``: the routed legs streamed as position + velocity + acceleration
  setpoints (:class:`~leafnbv.flight.mavlink.companion_link.CompanionLink`),
  the flight judged and charged from the vehicle's own position reports.
  Take-off: ArduCopter GUIDED, arm, MAV_CMD_NAV_TAKEOFF to s1's height above
  the pad, then the stream; PX4: setpoints streamed first, arm, OFFBOARD,
  then the whole take-off streamed.  Landing: the route back above the pad,
  then the flavour's LAND mode until the autopilot disarms.
* ``take_frame``: MAV_CMD_IMAGE_START_CAPTURE to the camera component,
  CAMERA_IMAGE_CAPTURED's geotag as the camera pose (the frame file's
  full-precision copy of the same estimate when it agrees within the
  geotag's rounding: degE7 is ~1.1 cm of latitude) and its ``file_url`` the
  depth frame, which joins the reconstruction and the planner's state
  exactly as a rendered one does.
* Between moves the vehicle hovers on the last setpoint (re-sent at 10 Hz)
  while the planner chooses; each choice's seconds are recorded.

When something takes the vehicle out of the companion's hands (the link
lost, a mode it did not ask for, a low-battery failsafe, a capture that
never arrives) it stops commanding and the mission ends with that status
and what happened; the outputs are those of ``leafnbv run`` plus
``companion.json`` and ``companion.tlog``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from leafnbv.flight.mavlink.faults import Faults, add_faults  # first: sets MAVLink 2 for pymavlink
from leafnbv.flight.mavlink.companion_link import CompanionLink, CompanionParams, CompanionStopped
from leafnbv.flight.mavlink.link import Tlog, attach_tlog, check_address, open_connection
from leafnbv.flight.mavlink.modes import Behaviour
from leafnbv.flight.fly import FlightLog, FlightStatus
from leafnbv.scenarios.mission.loop import Mission
from leafnbv.scenarios.mission.record import MissionStatus

STOP_STATUS = {"link lost": MissionStatus.LINK_LOST, "taken over": MissionStatus.TAKEN_OVER,
               "failsafe": MissionStatus.FAILSAFE, "capture lost": MissionStatus.CAPTURE_LOST,
               "crashed": MissionStatus.CRASHED, "refused": MissionStatus.FAILED}


def _stopped_log(exc: CompanionStopped) -> FlightLog:
    e = np.zeros((0, 3))
    return FlightLog(FlightStatus.STOPPED, exc.detail, np.zeros(0), e, e, np.zeros((0, 4)), np.zeros((0, 4)), e,
                     np.zeros(0), np.zeros(0, int), ())


@dataclass(eq=False)
class CompanionMission(Mission):
    """A :class:`Mission` flown over ``link``: its ``fly`` streams setpoints, its ``take_frame`` captures
    through the camera component.  ``stop`` holds what ended the companion's authority, if anything."""

    link: CompanionLink | None = None
    planning_s: list = field(default_factory=list)
    """Wall seconds of each choice (the vehicle hovers meanwhile)."""
    pose_sources: list = field(default_factory=list)
    stop: CompanionStopped | None = None
    phase: str = "tour"
    captures: int = 0
    hover_s: list = field(default_factory=list)
    """Wall seconds the vehicle hovered between arriving and the next move (capture, observation, choice)."""
    _arrived_at: float | None = None

    def _halt(self, exc: CompanionStopped) -> None:
        self.stop = self.stop or exc
        self.link.stop_commanding()
        self.rec.outcome.end(STOP_STATUS[exc.why], exc.detail)

    # ----------------------------------------------------------- flying
    def fly(self, legs, settle_after=None, phase: str = "tour") -> FlightLog:
        legs = list(legs)
        if self._arrived_at is not None:
            self.hover_s.append(time.perf_counter() - self._arrived_at)
        with self.rec.outcome.timings.part("flying"):
            if self.stop is not None:
                log = _stopped_log(self.stop)
            else:
                try:
                    log = self._fly(legs)
                except CompanionStopped as exc:
                    self._halt(exc)
                    log = _stopped_log(exc)
        self._arrived_at = time.perf_counter()
        return self.flown(log, legs)

    def _fly(self, legs) -> FlightLog:
        link, geo = self.link, self.geo
        if self.phase == "takeoff":
            t_begin = link.now()
            climb, _ = geo.takeoff_parts()
            pad_top = climb.legs[-1].end
            if link.flavour.name == "ardupilot":  # GUIDED, arm, NAV_TAKEOFF to s1's height, then the stream
                link.set_mode(Behaviour.GUIDED)
                link.arm()
                link.take_off(float(pad_top.position[2] - self.geo.ground_z), np.asarray(pad_top.position, float))
                return link.fly(legs[len(climb.legs):], t_begin=t_begin, log_legs=legs)
            # PX4: the setpoint stream first (OFFBOARD is refused without one), arm, OFFBOARD, the whole take-off
            link.hold_here(float(geo.pad.yaw))
            link.wait_stream()
            link.arm()
            link.set_mode(Behaviour.GUIDED)
            return link.fly(legs, t_begin=t_begin)
        if self.phase == "landing":
            t_begin = link.now()
            over, _ = geo.landing_parts()
            link.fly(legs[:len(over.legs)], t_begin=t_begin)
            link.land()
            return link.log_since(legs, t_begin)
        return link.fly(legs)

    def transit(self, phase: str, plan) -> FlightLog:
        self.phase = phase
        try:
            return super().transit(phase, plan)
        finally:
            self.phase = "tour"

    # ---------------------------------------------------------- capturing
    def take_frame(self, view: int):
        from leafnbv.sim.camera import DepthFrame, Intrinsics

        self.captures += 1
        img, arrays = self.link.capture(self.captures)
        cam, source = self.link.camera_pose(img, arrays.get("cam_to_world"))
        self.pose_sources.append(source)
        (fx, fy, cx, cy), (w, h), (near, far) = arrays["intrinsics"], arrays["size"], arrays["range_m"]
        k = Intrinsics(int(w), int(h), float(fx), float(fy), float(cx), float(cy), float(near), float(far))
        depth = arrays["depth_m"].astype(np.float64)
        valid = np.isfinite(depth)
        leaf = arrays["leaf"].astype(np.int32)
        frame = DepthFrame(depth, leaf, np.where(valid, 0, -1).astype(np.int32), valid, k, cam,
                           img.time_boot_ms / 1000.0)
        return cam, frame

    def observe(self, v: int) -> bool:
        if self.stop is not None:
            return False
        try:
            return super().observe(v)
        except CompanionStopped as exc:
            self._halt(exc)
            return False

    def timed(self, choose):
        timed_choose = super().timed(choose)

        def recorded(here, visited, budget_left):
            t0 = time.perf_counter()
            try:
                return timed_choose(here, visited, budget_left)
            finally:
                self.planning_s.append(time.perf_counter() - t0)

        return recorded

    def fly_home(self) -> None:
        super().fly_home()
        if self.stop is not None:
            self.rec.outcome.end(STOP_STATUS[self.stop.why], self.stop.detail)


def companion(scenario_path, connect: str, out: Path, overrides=(), faults: Faults = Faults(),
              params: CompanionParams = CompanionParams(), heartbeat_timeout: float = 60.0, rrd: bool | None = None,
              progress: bool = False) -> dict:
    """Run the scenario's mission as a companion computer of the vehicle at ``connect``; the summary."""
    from leafnbv.atomicio import write_json_atomic
    from leafnbv.scenarios.config.mission import load_scenario
    from leafnbv.scenarios.config.plants import load_cloud
    from leafnbv.scenarios.mavlink.scan import origin_of
    from leafnbv.scenarios.mission.session import run_mission
    from leafnbv.scenarios.mission.outputs import clear_outputs, write_final, write_partial, write_timings
    from leafnbv.scenarios.mission.writer_lock import mission_folder

    check_address(connect)
    t0 = time.perf_counter()
    _, s = load_scenario(scenario_path, overrides)
    cloud = load_cloud(s.plant)
    out = Path(out)
    box: dict = {}
    with mission_folder(out) as out:
        clear_outputs(out)
        conn = open_connection(connect, s.mavlink.system_id, 191)
        tlog = Tlog(out / "companion.tlog")
        attach_tlog(conn, tlog)
        fault_counts = add_faults(conn, faults, np.random.default_rng([s.seed, 4])) if faults.any else {}
        link = CompanionLink(conn, s.mavlink.system_id, origin_of(s), params, s.flight.fly_params())
        try:
            flavour = link.connect(heartbeat_timeout)

            def make(s_, geo, rec, world, k, planner, cloud_, on_step):
                m = CompanionMission(s_, geo, rec, world, None, None, s_.flight.fly_params(), k, None, None, planner,
                                     cloud_, on_step, link=link)
                box["mission"] = m
                return m

            rec = run_mission(s, cloud, on_step=lambda r: write_partial(r, out), progress=progress,
                              make_mission=make)
            m = box.get("mission")
            if m is not None and m.stop is not None:
                rec.outcome.end(STOP_STATUS[m.stop.why], m.stop.detail)
            result = write_final(rec, out)
            if s.output.rrd if rrd is None else rrd:
                from leafnbv.scenarios.viz.mission_rrd import log_mission

                log_mission(rec, out / "mission.rrd")
                result = write_timings(rec, out, result)
        finally:
            link.close()
            tlog.close()
            conn.close()
    m = box.get("mission")
    summary = {
        "connect": connect, "flavour": flavour.name, "method": s.planner.method, "status": str(rec.outcome.status),
        "detail": rec.outcome.detail, "views": list(rec.seen.sequence), "f1": result.get("f1"),
        "flown_m": float(rec.flight.flown_total), "tour_flown_m": float(sum(st.flown_m for st in rec.seen.steps)),
        "captures": m.captures if m else 0, "pose_sources": m.pose_sources if m else [],
        "planning_seconds_per_step": [round(x, 4) for x in (m.planning_s if m else [])],
        "planning_seconds_mean": float(np.mean(m.planning_s)) if m and m.planning_s else None,
        "hover_seconds_per_step": [round(x, 4) for x in (m.hover_s if m else [])],
        "setpoints_sent": link.setpoints_sent, "statustexts": [t for _, t in link.tel.statustexts][-30:],
        "battery_remaining": link.tel.battery_remaining, "faults": {"loss": faults.loss, "companion": fault_counts},
        "tlog": str(out / "companion.tlog"), "wall_seconds": time.perf_counter() - t0,
    }
    write_json_atomic(out / "companion.json", summary)
    return summary
