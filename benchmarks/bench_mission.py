"""Wall time of the demo mission split into planning, flying, rendering, metrics and logging.

Run: ``.venv/bin/python benchmarks/bench_mission.py``.  Prints figures, asserts nothing.
Runs the demo twice: with a cold mesh cache (first run on a machine) and warm.
Targets (issue 6): the demo under 60 s, planning + rendering under 10 s.
"""

from __future__ import annotations

import os
import tempfile
import time

from leafnbv.scenarios.mission.run import run_scenario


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


if __name__ == "__main__":
    main()
