"""Planner timings: HPR per view at ~100 k and ~1 M points, one RH step, one mission per policy,
the full offline grid without surface metrics, and the oracle's solve time.

Run: ``.venv/bin/python benchmarks/bench_planner.py [--grid]``.  Prints figures; asserts nothing.
``--grid`` also times the whole 28 plants x 3 budgets x 3 methods sweep (target: < 2 min here).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from leafnbv.planner.gains import CentroidGain, CountGain
from leafnbv.planner.oracle import solve_oracle
from leafnbv.planner.policies import Greedy, PlanningProblem, RecedingHorizon, plan
from leafnbv.planner.views import budgets, quarter_cylinder
from leafnbv.planner.visibility import HPRVisibility
from leafnbv.sim.plant.cloud import PLANT_CLASSES
from leafnbv.sim.plant.generator import GenParams, generate_plant


def hpr_ms(points, cands, n=4) -> float:
    vis = HPRVisibility(points, cache_dir=False)
    vis.visible(cands.views[-1])  # warm-up: the first call pays Open3D's import
    t = time.perf_counter()
    for v in cands.views[:n]:
        vis.visible(v)
    return (time.perf_counter() - t) / n * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grid", action="store_true")
    a = ap.parse_args()
    base = generate_plant("B", 9, 0).cloud.crop_classes(PLANT_CLASSES)
    small = base.voxel_downsample(0.0012)
    big = generate_plant("B", 9, 0, GenParams(leaf_spacing=0.00042)).cloud.crop_classes(PLANT_CLASSES)
    cands = quarter_cylinder(*small.bounds())
    print(f"HPR per view: {len(small):,} points {hpr_ms(small.points, cands):.0f} ms; "
          f"{len(big):,} points {hpr_ms(big.points, cands, 2):.0f} ms")

    vis = HPRVisibility(small.points, cache_dir=False)
    visible = tuple(vis.visible(v) for v in cands.views)
    b = budgets(cands.radius)
    problem = PlanningProblem(small.points, small.leaf_index, cands, visible, b["B2"])
    state = problem.initial_state().add(visible[problem.start])
    rh = RecedingHorizon(CentroidGain())
    t = time.perf_counter()
    rh.next_view(problem, state, problem.start, frozenset({problem.start}), b["B2"])
    print(f"one RH step (w=3, 24 views, B2): {(time.perf_counter() - t) * 1e3:.0f} ms")
    for name, pol in (("attention", Greedy(CountGain())), ("cig", Greedy(CentroidGain())), ("rh-cig", rh),
                      ("rh-cig sequential", RecedingHorizon(CentroidGain(), scoring="sequential"))):
        t = time.perf_counter()
        r = plan(problem, pol)
        print(f"mission {name:18s} B2: {time.perf_counter() - t:6.2f} s, {len(r.sequence)} views")
    for bn in ("B1", "B2", "B3"):
        p = PlanningProblem(small.points, small.leaf_index, cands, visible, b[bn])
        _, info = solve_oracle(p, time_limit=60)
        print(f"oracle {bn}: {info.seconds:.1f} s, {info.status}, gap {info.mip_gap:.4f}, {info.n_groups} groups")
    if a.grid:
        from leafnbv import SCENARIOS_DIR
        from leafnbv.scenarios.sweep.driver import finished_records, run_grid
        from leafnbv.scenarios.sweep.spec import load_sweep

        paper = SCENARIOS_DIR / "paper_offline.toml"
        ov = ['planner.methods=["attention", "cig", "rh-cig"]']
        with tempfile.TemporaryDirectory() as d:
            import os

            os.environ["LEAFNBV_CACHE"] = d  # cold visibility cache: the honest figure
            t = time.perf_counter()
            run_grid(paper, Path(d) / "grid", ov, progress=False)
            rows = [r["result"] for r in finished_records(load_sweep(paper, ov), Path(d) / "grid")]
            print(f"grid: {len(rows)} runs (28 plants x 3 budgets x 3 methods) in {time.perf_counter() - t:.0f} s, "
                  f"mean {np.mean([r['model_points'] for r in rows]):,.0f} points a plant")


if __name__ == "__main__":
    main()
