"""Sweep throughput: runs per minute of the paper's offline grid on 1 process, 2 processes and a
2-worker Dask LocalCluster, measured in one run (each with a cold visibility cache, so each pays the
same HPR work), and a check that all three stored the same numbers.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--stages 1 2 3] [--oracle]``.  Prints figures;
asserts nothing.  The default grid is the paper's: 28 plants x 3 budgets x 3 methods = 252 runs
(``--oracle`` adds our MILP oracle: 336 runs, dominated by its time limit).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path



def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--stages", nargs="+", type=int, default=list(range(1, 15)))
    ap.add_argument("--oracle", action="store_true")
    a = ap.parse_args()
    methods = '["attention", "cig", "rh-cig", "oracle"]' if a.oracle else '["attention", "cig", "rh-cig"]'
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    spec = tmp / "grid.toml"
    from leafnbv import SCENARIOS_DIR

    spec.write_text(f'kind = "sweep"\nbase = "{SCENARIOS_DIR / "paper_offline.toml"}"\n[set]\n'
                    f'"plants.stages" = {a.stages}\n"planner.methods" = {methods}\n')

    from leafnbv.scenarios.sweep.executors import make_executor
    from leafnbv.scenarios.sweep.driver import run_sweep
    from leafnbv.scenarios.sweep.spec import load_sweep
    from leafnbv.scenarios.sweep.store import ResultStore
    from leafnbv.scenarios.sweep.worker import _prepared

    n = len(load_sweep(spec).runs)
    print(f"paper offline grid: {n} runs ({len(a.stages)} stages x 2 cultivars x 3 budgets x {methods.count(',') + 1} "
          f"methods), cold visibility cache for each executor, {os.cpu_count()} cores")
    figures, stored = [], {}
    for label, name, workers in (("1 process", "inprocess", 1), ("2 processes", "process", 2),
                                 ("Dask LocalCluster, 2 workers", "dask", 2)):
        os.environ["LEAFNBV_CACHE"] = str(tmp / f"cache_{name}")  # before any worker starts
        _prepared.cache_clear()
        out = tmp / name
        t0 = time.perf_counter()
        ex = make_executor(name, out, workers)
        t_start = time.perf_counter() - t0
        try:
            r = run_sweep(spec, out, executor_obj=ex, progress=True)
        finally:
            ex.close()
        wall = time.perf_counter() - t0
        assert r["done"] == n, r
        figures.append((label, wall, t_start))
        stored[label] = {x["id"]: {k: v for k, v in x["result"].items() if not k.startswith("seconds")}
                         for x in ResultStore(out).rows()}
    base = figures[0][1]
    print(f"\n{'executor':<30} {'wall s':>8} {'start s':>8} {'runs/min':>9} {'speed-up':>9}")
    for label, wall, t_start in figures:
        print(f"{label:<30} {wall:8.1f} {t_start:8.2f} {n / wall * 60:9.1f} {base / wall:8.2f}x")
    ref = stored["1 process"]
    same = all(v == ref for v in stored.values())
    print(f"\nstored results identical across executors (timings aside): {same}")
    print(f"outputs in {tmp}")


if __name__ == "__main__":
    main()
