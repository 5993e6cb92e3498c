"""``leafnbv run`` and ``leafnbv compare``: one mission, a closed-loop grid, or the offline grid."""

from __future__ import annotations

import json
import time
from pathlib import Path

from leafnbv import PACKAGE_DIR
from leafnbv.scenarios.config.mission import ClosedLoopGrid, MissionScenario, load_scenario, with_plant
from leafnbv.atomicio import write_json_atomic

REPO = PACKAGE_DIR  # relative plant files are also looked for here (the repository root in a checkout)


def load_cloud(s: MissionScenario):
    if s.plant.file:
        from leafnbv.sim.plant.io import read_plant

        p = Path(s.plant.file)
        return read_plant(p if p.is_absolute() or p.exists() else REPO / p)
    from leafnbv.sim.plant.generator import generate_plant

    return generate_plant(s.plant.cultivar, s.plant.stage, s.plant.seed).cloud


def run_one(s: MissionScenario, out: Path, rrd: bool | None = None, spawn: bool = False, progress: bool = True) -> dict:
    """One mission into ``out``; partial outputs after every step."""
    from leafnbv.scenarios.mission.loop import run_mission
    from leafnbv.scenarios.mission.outputs import write_final, write_partial

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cloud = load_cloud(s)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc=f"mission {cloud.name}", unit="view")

    def on_step(rec):
        write_partial(rec, out)
        if bar is not None:
            bar.set_postfix(budget=f"{100 * rec.flown_total / rec.budget:.0f}%", status=rec.status)
            bar.update(1)

    try:
        rec = run_mission(s, cloud, on_step=on_step, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    result = write_final(rec, out)
    if (s.output.rrd if rrd is None else rrd) or spawn:
        from leafnbv.scenarios.viz.mission_rrd import log_mission

        t = time.perf_counter()
        log_mission(rec, None if spawn else out / "mission.rrd", spawn=spawn)
        rec.timings.logging += time.perf_counter() - t
        result["timings_s"]["logging"] = rec.timings.logging
        write_json_atomic(out / "summary.json", result)
    return result


def run_grid(g: ClosedLoopGrid, out: Path, progress: bool = True) -> list[dict]:
    """Missions over cultivars x stages x budgets x methods; finished runs (final summary.json) are skipped."""
    from dataclasses import replace

    from leafnbv.sim.plant.stages import stage_name

    rows = []
    todo = [(c, k, b, m) for c in g.grid.cultivars for k in g.grid.stages for b in g.grid.budgets for m in g.grid.methods]
    it = todo
    if progress:
        from tqdm import tqdm

        it = tqdm(todo, desc="closed-loop grid", unit="mission")
    for c, k, b, m in it:
        d = Path(out) / f"{stage_name(c, k)}__{b}__{m}"
        f = d / "summary.json"
        if f.exists() and not json.loads(f.read_text()).get("partial", True):
            rows.append(json.loads(f.read_text()))
            continue
        s = with_plant(g.mission, file="", cultivar=c, stage=k)
        s = replace(s, planner=replace(s.planner, budget=b, method=m))
        rows.append(run_one(s, d, progress=False))
    return rows


def run_scenario(path, overrides=(), out: Path | None = None, rrd: bool | None = None, spawn: bool = False,
                 progress: bool = True) -> dict:
    kind, cfg = load_scenario(path, overrides)
    out = Path(out or f"runs/{Path(path).stem}")
    if kind == "mission":
        return run_one(cfg, out, rrd, spawn, progress)
    if kind == "closed_loop_grid":
        rows = run_grid(cfg, out, progress)
        return {"missions": len(rows), "out": str(out)}
    from leafnbv.scenarios.offline.runner import run_offline
    from leafnbv.scenarios.report.tables import write_reports

    rows = run_offline(cfg, out, progress=progress)
    return {"runs": len(rows), **write_reports(rows, out)}


COMPARE_KEYS = ("status", "plant", "n_views", "budget_m", "chord_total_m", "planned_total_m", "flown_tour_m",
                "budget_used_pct", "f1", "precision", "recall", "reconstruction_points")


def compare(dirs) -> str:
    """A side-by-side table of run folders' summary.json."""
    sums = []
    for d in dirs:
        f = Path(d) / "summary.json"
        if not f.exists():
            raise FileNotFoundError(f"{d}: no summary.json (is it a run folder?)")
        sums.append(json.loads(f.read_text()))
    sums_m = [s.get("scenario", {}).get("planner", {}) for s in sums]
    rows = [("run", [Path(d).name for d in dirs]), ("method", [p.get("method") for p in sums_m]),
            ("predict", [p.get("predict") for p in sums_m])]
    rows += [(k, [s.get(k) for s in sums]) for k in COMPARE_KEYS]
    width = max(14, *(len(str(v)) for _, vs in rows for v in vs))
    lines = []
    for name, vals in rows:
        cells = [f"{v:.4f}" if isinstance(v, float) else str(v) for v in vals]
        lines.append(f"{name:>22}  " + "  ".join(f"{c:>{width}}" for c in cells))
    return "\n".join(lines)
