"""MAVLink timings: our upload of a 60-item mission at 0 % and 20 % loss, MAVSDK's upload of our scan to the
served vehicle, the lockstep dry-run's real-time factor, and how closely ``serve`` keeps to real time.

Run: ``.venv/bin/python benchmarks/bench_mavlink.py``.  Prints figures, asserts nothing.
"""

from __future__ import annotations

import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "flight" / "mavlink"))
from leafnbv.flight.mavlink.faults import Faults  # noqa: E402
from leafnbv.scenarios.mavlink.dry_run import dry_run, free_udp_port  # noqa: E402
from test_mavlink_link import Link, sixty_items  # noqa: E402

REDUCED = ["views.n_rows=3", 'planner.budget="B1"', "camera.width=160", "camera.height=90"]


def _served(out: Path, speed: float, flavour: str = "ardupilot"):
    from leafnbv.scenarios.mavlink.serve import serve

    port = free_udp_port()
    ready, box = threading.Event(), {}

    def run():
        box["summary"] = serve("demo", f"udpout:127.0.0.1:{port}", out, speed=speed, flavour=flavour,
                               overrides=REDUCED, duration=300, on_ready=lambda v: (box.__setitem__("v", v), ready.set()))

    th = threading.Thread(target=run, daemon=True)
    th.start()
    ready.wait(180)
    return port, box, th


def bench_mavsdk(out: Path) -> None:
    """MAVSDK uploads our .waypoints (mission_raw) 5 times and flies it once, at 1x and at 6x real time."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action.action import Action
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw
    from mavsdk.plugins.telemetry.telemetry import Telemetry

    for speed in (1.0, 6.0):
        port, box, th = _served(out / f"serve_{speed:g}", speed)
        v = box["v"]
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = m.first_autopilot(30.0)
        mr, tel, act = MissionRaw(system), Telemetry(system), Action(system)
        items = mr.import_mission_planner_mission(str(out / f"serve_{speed:g}" / "mission.waypoints")).mission_items
        times = []
        for _ in range(5):
            t = time.perf_counter()
            mr.upload_mission(items)
            times.append(time.perf_counter() - t)
        t = time.perf_counter()
        back = mr.download_mission()
        t_down = time.perf_counter() - t
        if speed == 1.0:
            print(f"MAVSDK mission_raw upload of {len(items)} items to serve: {min(times) * 1e3:.0f} / "
                  f"{sum(times) / len(times) * 1e3:.0f} / {max(times) * 1e3:.0f} ms (min / mean / max of 5); "
                  f"download of {len(back)}: {t_down * 1e3:.0f} ms")
        while not tel.health_all_ok():
            time.sleep(0.1)
        act.arm()
        t0_vehicle, t0_wall = v.t, time.perf_counter()
        mr.start_mission()
        while not (mr.is_mission_finished() and not tel.armed()):
            time.sleep(0.05)
        wall = time.perf_counter() - t0_wall
        print(f"serve at {speed:g}x: the scan ({v.flight_seconds:.1f} s of flight, {v.t - t0_vehicle:.1f} s on the "
              f"vehicle clock) took {wall:.1f} s wall = {(v.t - t0_vehicle) / wall:.2f}x real time "
              f"(asked {speed:g}x)")
        m.destroy()
        v.stop()
        th.join(30)


def main() -> None:
    items = sixty_items()
    for loss in (0.0, 0.2):
        times = []
        for seed in range(3):
            lk = Link(Faults(loss=loss), seed=seed)
            try:
                t = time.perf_counter()
                lk.link.upload(items)
                times.append(time.perf_counter() - t)
            finally:
                lk.close()
        print(f"our upload of {len(items)} items, {100 * loss:.0f} % loss each way (timeout 0.2 s): "
              f"{min(times):.2f} / {sum(times) / len(times):.2f} / {max(times):.2f} s (min / mean / max of 3)")
    with tempfile.TemporaryDirectory() as d:
        s = dry_run("demo", Path(d))
        print(f"lockstep dry-run of demo.toml ({s['mission_items']} items, {len(s['views'])} views): "
              f"{s['sim_seconds']:.1f} s of flight in {s['wall_seconds']:.1f} s wall (incl. planning and world setup) "
              f"= {s['sim_seconds'] / s['wall_seconds']:.1f}x")
        try:
            import mavsdk  # noqa: F401
        except ImportError:
            print("MAVSDK not installed (pip install -e '.[dev]'): skipping the MAVSDK figures")
            return
        bench_mavsdk(Path(d))


if __name__ == "__main__":
    main()
