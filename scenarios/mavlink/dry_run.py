"""``leafnbv mavlink dry-run``: a planned scan as a MAVLink mission, uploaded, checked and flown.

The dry-run plans the scenario's scan offline (its planner, HPR, routed
costs), turns the routed tour into a mission (home at item 0, take-off at
1), and, unless ``--connect`` names an external vehicle (a SITL, or
``leafnbv mavlink serve``), starts the simulated vehicle on UDP loopback in
lockstep.  Then, as a ground station would: clear, upload, download and
compare item for item, arm and start the mission in the modes of the
vehicle's flavour (read from its HEARTBEAT: ArduCopter GUIDED, arm, AUTO;
PX4 arm, AUTO.MISSION), and follow the flight until the last item is
reached, recording a tlog of both directions.
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np

from leafnbv.flight.mavlink.faults import Faults, add_faults  # first: sets MAVLink 2 for pymavlink
from leafnbv.flight.mavlink.frames import ned_to_enu
from leafnbv.flight.mavlink.link import GroundLink, LinkParams, Tlog, attach_tlog, check_address, open_connection
from leafnbv.flight.mavlink.mission import CMD_NAV_WAYPOINT, write_wpl
from leafnbv.flight.mavlink.modes import Behaviour
from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.mavlink.scan import scan_mission
from leafnbv.scenarios.mavlink.serve import build_vehicle, vehicle_params
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.atomicio import write_json_atomic
from pymavlink import mavutil  # noqa: E402 (after leafnbv.flight.mavlink)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_vehicle(s, cloud, scan, home_enu, port: int, faults: Faults, seed: int, flavour: str | None):
    """The simulated vehicle (lockstep) in a thread, talking to ``udpin`` ``port``."""
    from leafnbv.sim.world import SimWorld

    ready = threading.Event()
    box = {}

    def run():
        conn = open_connection(f"udpout:127.0.0.1:{port}", s.mavlink.system_id, 1)
        box["faults"] = add_faults(conn, faults, np.random.default_rng([seed, 2])) if faults.any else {}
        with SimWorld() as world:
            v = build_vehicle(s, cloud, scan, home_enu, conn, world, vehicle_params(s, None, flavour), seed)
            box["vehicle"] = v
            ready.set()
            v.serve(wall_timeout=600.0)
        conn.close()

    th = threading.Thread(target=run, name="sim-vehicle", daemon=True)
    th.start()
    if not ready.wait(120):
        raise RuntimeError("the simulated vehicle did not start within 120 s")
    return th, box


def start_mission(g: GroundLink) -> None:
    """Arm and start the uploaded mission as a ground station does for the vehicle's flavour: ArduCopter
    GUIDED, arm, AUTO; PX4 arm (in its hold mode), AUTO.MISSION."""
    if g.flavour.name == "ardupilot":
        g.set_mode(Behaviour.GUIDED)
    g.arm(True)
    g.set_mode(Behaviour.MISSION)


def dry_run(scenario_path, out: Path, connect: str | None = None, faults: Faults = Faults(), overrides=(),
            link: LinkParams = LinkParams(), flight_timeout: float = 300.0, flavour: str | None = None,
            heartbeat_timeout: float = 30.0) -> dict:
    """Upload, verify, arm and fly the scenario's scan over MAVLink; report what happened."""
    if connect is not None:
        check_address(connect)  # a typo is one line now, not a traceback after the scan is planned
    t0 = time.perf_counter()
    _, s = load_scenario(scenario_path, overrides)
    cloud = load_cloud(s.plant)
    scan, home_enu, items = scan_mission(s, cloud)
    points, seq = list(scan.points), list(scan.sequence)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_wpl(items, out / "mission.waypoints")
    th = box = None
    if connect is None:
        port = free_udp_port()
        gcs = open_connection(f"udpin:127.0.0.1:{port}", 255, 190)
        th, box = _start_vehicle(s, cloud, scan, home_enu, port, faults, s.seed, flavour)
    else:
        gcs = open_connection(connect, 255, 190)
    tlog = Tlog(out / "dry_run.tlog")
    attach_tlog(gcs, tlog)
    gcs_faults = add_faults(gcs, faults, np.random.default_rng([s.seed, 3])) if faults.any else {}
    g = GroundLink(gcs, s.mavlink.system_id, 1, link)
    try:
        hb = g.wait_heartbeat(heartbeat_timeout)
        g.clear()
        t_up = time.perf_counter()
        g.upload(items)
        t_up = time.perf_counter() - t_up
        back = g.download()
        same = len(back) == len(items) and all(a.same_as(b) for a, b in zip(items, back))
        if not same:
            raise RuntimeError("the mission downloaded differs from the mission uploaded")
        start_mission(g)
        reached, captures, pos = set(), set(), []
        end = time.monotonic() + flight_timeout
        last, was_armed = len(items) - 1, False
        while time.monotonic() < end and last not in reached:
            m = gcs.recv_match(type=["MISSION_ITEM_REACHED", "CAMERA_IMAGE_CAPTURED", "LOCAL_POSITION_NED", "HEARTBEAT"],
                               blocking=True, timeout=0.5)
            if m is None or m.get_srcSystem() != g.ts:
                continue
            kind = m.get_type()
            if kind == "MISSION_ITEM_REACHED":
                reached.add(int(m.seq))
            elif kind == "CAMERA_IMAGE_CAPTURED":
                captures.add(int(m.image_index))  # duplicated packets count once
            elif kind == "LOCAL_POSITION_NED":
                pos.append((m.time_boot_ms, ned_to_enu([m.x, m.y, m.z])))
            elif m.get_srcComponent() == g.tc:
                armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if was_armed and not armed:  # landed and disarmed: the last REACHED may have been lost
                    break
                was_armed = was_armed or armed
    finally:
        tlog.close()
        if box is not None and "vehicle" in box:
            box["vehicle"].stop()
        if th is not None:
            th.join(30)
        gcs.close()
    # telemetry in time order, duplicates dropped
    pos = np.array([p for _, p in sorted(dict(pos).items())]).reshape(-1, 3)
    planned = float(np.linalg.norm(np.diff(np.array([p.position for p in points]), axis=0), axis=1).sum())
    v = box["vehicle"] if box else None
    summary = {
        "connect": connect or "simulated vehicle on UDP loopback (lockstep)", "autopilot": int(hb.autopilot),
        "flavour": g.flavour.name, "views": seq, "mission_items": len(items),
        "items_to_fly": len(items) - (1 if g.flavour.name == "ardupilot" else 0),
        "uploaded_equals_downloaded": same,
        "items_reached_reported": len(reached), "items_reached": len(v.reached) if v else len(reached),
        "last_item_reached": last in reached or (v is not None and last in v.reached),
        "captures_reported": len(captures),
        "captures_made": len(v.captures) if v else None, "vehicle_status": v.status if v else None,
        "home_enu_m": [round(float(x), 4) for x in home_enu],
        "planned_path_m": planned, "flown_path_vehicle_m": v.flown if v else None,
        "flown_path_telemetry_m": float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()) if len(pos) > 1 else 0.0,
        "telemetry_samples": int(len(pos)), "upload_seconds": t_up,
        "sim_seconds": v.flight_seconds if v else None, "wall_seconds": time.perf_counter() - t0,
        "faults": {"loss": faults.loss, "duplicate": faults.duplicate, "reorder": faults.reorder, "garbage": faults.garbage,
                   "ground": gcs_faults, "vehicle": box.get("faults", {}) if box else {}},
        "tlog": str(out / "dry_run.tlog"), "mission_file": str(out / "mission.waypoints"),
        "waypoint_items": sum(1 for it in items if it.command == CMD_NAV_WAYPOINT),
    }
    write_json_atomic(out / "dry_run.json", summary)
    return summary
