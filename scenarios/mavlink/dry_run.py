"""``leafnbv mavlink dry-run``: a planned scan as a MAVLink mission, uploaded, checked and flown.

The dry-run plans the scenario's scan offline (its planner, HPR, routed
costs), turns the routed tour into a mission, and, unless ``--connect``
names an external SITL, starts the simulated vehicle on UDP loopback.  Then,
as a ground station would: clear, upload, download and compare item for
item, arm, AUTO, and follow the flight until the last item is reached,
recording a tlog of both directions.
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np

from leafnbv.flight.mavlink.faults import Faults, add_faults  # first: sets MAVLink 2 for pymavlink
from leafnbv.flight.mavlink.frames import Home, ned_to_enu
from leafnbv.flight.mavlink.link import GroundLink, LinkParams, Tlog, attach_tlog, open_connection
from leafnbv.flight.mavlink.mission import CMD_NAV_WAYPOINT, build_mission, write_wpl
from leafnbv.flight.route_plan import limits_of
from leafnbv.scenarios.config.mission import MissionScenario, load_scenario
from leafnbv.scenarios.mavlink.scan import plan_scan
from leafnbv.scenarios.mission.run import load_cloud
from leafnbv.atomicio import write_json_atomic
from leafnbv.sim.plant.cloud import PLANT_CLASSES, TABLE
from pymavlink import mavutil  # noqa: E402 (after leafnbv.flight.mavlink)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_vehicle(s: MissionScenario, cloud, points, port: int, home: Home, faults: Faults, seed: int):
    from leafnbv.sim.camera import render
    from leafnbv.sim.quadrotor import QuadrotorBody
    from leafnbv.sim.world import SimWorld
    from leafnbv.flight.mavlink.vehicle import SimVehicle
    from leafnbv.scenarios.mission.loop import intrinsics_of

    ready = threading.Event()
    box = {}

    def run():
        vehicle_params = s.vehicle.params()
        conn = open_connection(f"udpout:127.0.0.1:{port}", 1, 1)
        box["faults"] = add_faults(conn, faults, np.random.default_rng([seed, 2])) if faults.any else {}
        k = intrinsics_of(s)
        rng = np.random.default_rng(seed)
        noise = s.camera.noise_model() if s.camera.noise else None
        with SimWorld() as world:
            world.load_plant(cloud)
            start = points[0]
            body = QuadrotorBody(world, vehicle_params, start.position, start.yaw)
            body.set_gimbal(start.pitch)
            v = SimVehicle(conn, world, body, home, limits_of(vehicle_params),
                           camera=lambda w, b: render(w, b.camera_pose(), k, noise, rng))
            box["vehicle"] = v
            ready.set()
            v.serve(wall_timeout=600.0)
        conn.close()

    th = threading.Thread(target=run, name="sim-vehicle", daemon=True)
    th.start()
    if not ready.wait(120):
        raise RuntimeError("the simulated vehicle did not start within 120 s")
    return th, box


def dry_run(scenario_path, out: Path, connect: str | None = None, faults: Faults = Faults(), overrides=(),
            home: Home = Home(), link: LinkParams = LinkParams(), flight_timeout: float = 300.0) -> dict:
    """Upload, verify, arm and fly the scenario's scan over MAVLink; report what happened."""
    t0 = time.perf_counter()
    _, s = load_scenario(scenario_path, overrides)
    cloud = load_cloud(s.plant)
    scan = plan_scan(s, cloud)
    points, seq = list(scan.points), list(scan.sequence)
    items = build_mission(points, home, "global", is_view=list(scan.is_view))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_wpl(items, out / "mission.waypoints")
    th = box = None
    if connect is None:
        port = free_udp_port()
        gcs = open_connection(f"udpin:127.0.0.1:{port}", 255, 190)
        th, box = _start_vehicle(s, cloud, points, port, home, faults, s.seed)
    else:
        gcs = open_connection(connect, 255, 190)
    tlog = Tlog(out / "dry_run.tlog")
    attach_tlog(gcs, tlog)
    gcs_faults = add_faults(gcs, faults, np.random.default_rng([s.seed, 3])) if faults.any else {}
    g = GroundLink(gcs, 1, 1, link)
    try:
        hb = g.wait_heartbeat(30.0)
        g.clear()
        t_up = time.perf_counter()
        g.upload(items)
        t_up = time.perf_counter() - t_up
        back = g.download()
        same = len(back) == len(items) and all(a.same_as(b) for a, b in zip(items, back))
        if not same:
            raise RuntimeError("the mission downloaded differs from the mission uploaded")
        g.set_mode("GUIDED")
        g.arm(True)
        g.set_mode("AUTO")
        reached, captures, pos = set(), set(), []
        end = time.monotonic() + flight_timeout
        last, was_armed = len(items) - 1, False
        while time.monotonic() < end and last not in reached:
            m = gcs.recv_match(type=["MISSION_ITEM_REACHED", "CAMERA_IMAGE_CAPTURED", "LOCAL_POSITION_NED", "HEARTBEAT"],
                               blocking=True, timeout=0.5)
            if m is None or m.get_srcSystem() != 1:
                continue
            kind = m.get_type()
            if kind == "MISSION_ITEM_REACHED":
                reached.add(int(m.seq))
            elif kind == "CAMERA_IMAGE_CAPTURED":
                captures.add(int(m.image_index))  # duplicated packets count once
            elif kind == "LOCAL_POSITION_NED":
                pos.append((m.time_boot_ms, ned_to_enu([m.x, m.y, m.z])))
            else:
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
    # telemetry in sim-time order, duplicates dropped
    pos = np.array([p for _, p in sorted(dict(pos).items())]).reshape(-1, 3)
    planned = float(np.linalg.norm(np.diff(np.array([p.position for p in points]), axis=0), axis=1).sum())
    v = box["vehicle"] if box else None
    summary = {
        "connect": connect or "simulated vehicle on UDP loopback (lockstep)", "autopilot": int(hb.autopilot),
        "views": seq, "mission_items": len(items), "uploaded_equals_downloaded": same,
        "items_reached_reported": len(reached), "items_reached": len(v.reached) if v else len(reached),
        "captures_reported": len(captures),
        "captures_made": len(v.captures) if v else None, "vehicle_status": v.status if v else None,
        "planned_path_m": planned, "flown_path_vehicle_m": v.flown if v else None,
        "flown_path_telemetry_m": float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()) if len(pos) > 1 else 0.0,
        "telemetry_samples": int(len(pos)), "upload_seconds": t_up,
        "sim_seconds": v.sim_t if v else None, "wall_seconds": time.perf_counter() - t0,
        "faults": {"loss": faults.loss, "duplicate": faults.duplicate, "reorder": faults.reorder, "garbage": faults.garbage,
                   "ground": gcs_faults, "vehicle": box.get("faults", {}) if box else {}},
        "tlog": str(out / "dry_run.tlog"), "mission_file": str(out / "mission.waypoints"),
        "waypoint_items": sum(1 for it in items if it.command == CMD_NAV_WAYPOINT),
    }
    write_json_atomic(out / "dry_run.json", summary)
    return summary
