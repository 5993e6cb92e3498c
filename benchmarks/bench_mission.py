"""Wall time of the demo mission split by part, a full-resolution scan's, and the recording's size.

Run: ``.venv/bin/python benchmarks/bench_mission.py [--skip-full]``.  Prints figures, asserts nothing.
Runs the demo twice: with a cold mesh cache (first run on a machine) and warm.
Targets (issue 11): the demo cold (empty cache) <= 10 s; warm <= 1.3 x its plan + fly + render time.
Then a scan at the dataset's density (about 1.1 M points: `plant generate --scan`): load, mission
geometry, meshing cold and warm, visibility, per-view plan / fly / render / metrics and the total;
target: its set-up (load to the first take-off) <= 20 s cold.
Then (issue 14) the recording: bytes and write seconds per view of ``mission.rrd``, and the same for
recordings of the first quarter, half, three quarters and all of one mission's captures, with the
marginal bytes per view between them: a recording linear in the mission keeps the marginal figure
flat (re-logging the whole path at each step made it grow with the step).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path

from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.mission.session import run_mission
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.scenarios.cli.dispatch import run_scenario
from leafnbv.scenarios.viz.mission_rrd import flight_steps, log_mission


def _prefix(rec, k: int):
    """The record as if the mission had stopped after capture ``k - 1`` (no return flight)."""
    by = flight_steps(rec)
    seen = dataclasses.replace(rec.seen, steps=rec.seen.steps[:k], frames=rec.seen.frames[:k])
    flight = dataclasses.replace(rec.flight, flight_logs=[log for log, s in zip(rec.flight.flight_logs, by) if s < k])
    return dataclasses.replace(rec, seen=seen, flight=flight)


def recording_scaling(out: Path) -> None:
    _, s = load_scenario("demo")
    rec = run_mission(s, load_cloud(s.plant), progress=False)
    n = len(rec.steps)
    last = (0, 0)
    for k in sorted({max(1, n // 4), max(1, n // 2), max(1, 3 * n // 4), n}):
        path = out / f"prefix_{k}.rrd"
        t = time.perf_counter()
        log_mission(_prefix(rec, k), path)
        dt = time.perf_counter() - t
        size = path.stat().st_size
        marginal = (size - last[1]) / (k - last[0])
        print(f"  first {k:2d} of {n} captures: {size / 1e6:6.2f} MB, {size / k / 1e3:6.1f} kB per view, "
              f"{dt:5.2f} s ({1e3 * dt / k:5.1f} ms per view); marginal {marginal / 1e3:6.1f} kB per view")
        last = (k, size)


def _parts(tm: dict) -> str:
    return ", ".join(f"{k} {v:.1f} s" for k, v in tm.items())


def _pipeline(s: dict) -> str:
    """The flown pipeline's cost per frame (issue 23) and the headline F1."""
    p = s.get("pipeline") or {}
    n = max(1, p.get("frames", 0))
    sec = p.get("seconds", {})
    head = s.get("f1_headline")
    return (f"pipeline ({p.get('state_estimate')}, {p.get('method')}, {p.get('labels')} labels) per frame: "
            + ", ".join(f"{k} {1e3 * v / n:.0f} ms" for k, v in sec.items())
            + (f"; headline F1 {100 * head:.1f} %" if head is not None else ""))


def full_resolution(folder: Path) -> None:
    """The demo's mission on a scan at the dataset's density, cold and warm."""
    from leafnbv.scenarios.cli.plant_jobs import generate
    from leafnbv.sim.plant.io import read_plant
    from leafnbv.sim.plant.scan import SCAN_LIKE

    scan = folder / "scan.xyz"
    g = generate("A", 7, 0, scan, setting="pot", scan_density=True, artifacts=SCAN_LIKE)
    t = time.perf_counter()
    cloud = read_plant(scan)
    t_load = time.perf_counter() - t
    print(f"full-resolution scan: {g['points']:,} points ({scan.stat().st_size / 1e6:.0f} MB), read in {t_load:.2f} s")
    for label in ("cold cache", "warm cache"):
        t = time.perf_counter()
        s = run_scenario("demo", ["output.rrd=false", f'plant.file="{scan}"'], out=folder / "m", progress=False)
        wall = time.perf_counter() - t
        tm, n = s["timings_s"], max(1, s["n_views"])
        per_view = ", ".join(f"{k} {1e3 * tm[k] / n:.0f} ms" for k in ("planning", "flying", "rendering", "metrics"))
        print(f"  {label}: {wall:.1f} s wall; set-up {t_load + tm['setup']:.1f} s (load {t_load:.1f}, geometry "
              f"{tm['geometry']:.1f}, meshing and world {tm['world']:.1f}, visibility {tm['visibility']:.1f}); "
              f"per view {per_view}; {s['n_views']} views, F1 {100 * (s['f1'] or 0):.1f} %, {s['status']}")
    del cloud


def main() -> None:
    import sys

    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        os.environ["LEAFNBV_CACHE"] = cache
        for label in ("cold cache", "warm cache"):
            t = time.perf_counter()
            s = run_scenario("demo", out=out, progress=False)
            wall = time.perf_counter() - t
            tm = s["timings_s"]
            core = tm["planning"] + tm["flying"] + tm["rendering"]
            print(f"demo mission, {label}: {wall:.1f} s wall ({_parts(tm)}); plan + fly + render {core:.1f} s, "
                  f"wall / that {wall / core:.2f}; {s['n_views']} views, status {s['status']}")
            print(f"  {_pipeline(s)}")
        # the flown default is the D405's 848 x 480 (issue 23); the same mission at 424 x 240, warm
        t = time.perf_counter()
        s = run_scenario("demo", ["camera.width=424", "camera.height=240"], out=Path(out) / "424", progress=False)
        print(f"demo mission at 424 x 240, warm cache: {time.perf_counter() - t:.1f} s wall ({_parts(s['timings_s'])}); "
              f"{s['n_views']} views; {_pipeline(s)}")
        # the same mission on the generated plant of the demo's cultivar and stage: its world is built on the
        # surfaces the generator sampled (no Poisson), so its cold start shows what meshing a scan costs
        os.environ["LEAFNBV_CACHE"] = tempfile.mkdtemp(dir=cache)
        t = time.perf_counter()
        g = run_scenario("demo", ['plant.file=""'], out=Path(out) / "generated", progress=False)
        print(f"demo mission on its generated plant, cold cache: {time.perf_counter() - t:.1f} s wall "
              f"({_parts(g['timings_s'])}); {g['n_views']} views, status {g['status']}")
        os.environ["LEAFNBV_CACHE"] = cache
        size = (Path(out) / "mission.rrd").stat().st_size
        print(f"mission.rrd: {size / 1e6:.2f} MB for {s['n_views']} views = {size / s['n_views'] / 1e3:.1f} kB "
              f"({size / s['n_views']:.0f} bytes) per view; written in {tm['logging']:.2f} s "
              f"({1e3 * tm['logging'] / s['n_views']:.0f} ms per view)")
        print("recording of part of one mission (static plant, scene and meshes included in each):")
        recording_scaling(Path(out))
        if "--skip-full" not in sys.argv:
            full_resolution(Path(out))


if __name__ == "__main__":
    main()
