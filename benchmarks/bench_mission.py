"""Wall time of the demo mission split into planning, flying, rendering, metrics and logging; its recording's size.

Run: ``.venv/bin/python benchmarks/bench_mission.py``.  Prints figures, asserts nothing.
Runs the demo twice: with a cold mesh cache (first run on a machine) and warm.
Targets (issue 6): the demo under 60 s, planning + rendering under 10 s.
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
from leafnbv.scenarios.mission.loop import run_mission
from leafnbv.scenarios.mission.run import load_cloud, run_scenario
from leafnbv.scenarios.viz.mission_rrd import flight_steps, log_mission


def _prefix(rec, k: int):
    """The record as if the mission had stopped after capture ``k - 1`` (no return flight)."""
    by = flight_steps(rec)
    return dataclasses.replace(rec, steps=rec.steps[:k], frames=rec.frames[:k],
                               flight_logs=[log for log, s in zip(rec.flight_logs, by) if s < k])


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


def main() -> None:
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        os.environ["LEAFNBV_CACHE"] = cache
        for label in ("cold cache", "warm cache"):
            t = time.perf_counter()
            s = run_scenario("demo", out=out, progress=False)
            wall = time.perf_counter() - t
            tm = s["timings_s"]
            parts = ", ".join(f"{k} {v:.1f} s" for k, v in tm.items())
            print(f"demo mission, {label}: {wall:.1f} s wall ({parts}); planning + rendering "
                  f"{tm['planning'] + tm['rendering']:.1f} s; {s['n_views']} views, status {s['status']}")
        size = (Path(out) / "mission.rrd").stat().st_size
        print(f"mission.rrd: {size / 1e6:.2f} MB for {s['n_views']} views = {size / s['n_views'] / 1e3:.1f} kB "
              f"({size / s['n_views']:.0f} bytes) per view; written in {tm['logging']:.2f} s "
              f"({1e3 * tm['logging'] / s['n_views']:.0f} ms per view)")
        print("recording of part of one mission (static plant, scene and meshes included in each):")
        recording_scaling(Path(out))


if __name__ == "__main__":
    main()
