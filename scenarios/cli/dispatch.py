"""Any scenario file run by its kind: a mission (:mod:`~leafnbv.scenarios.mission.run`) or a grid, offline or
closed loop (:mod:`~leafnbv.scenarios.sweep`); ``leafnbv run`` calls it.  The dispatch sits here, above both,
so that the sweep's worker can run a mission without the mission package knowing of sweeps."""

from __future__ import annotations

from pathlib import Path

from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.mission.run import run_one
from leafnbv.scenarios.sweep.driver import run_grid


def run_scenario(path, overrides=(), out: Path | None = None, rrd: bool | None = None, spawn: bool = False,
                 progress: bool = True) -> dict:
    """Run any scenario file: a mission into ``out``, or a grid (offline or closed loop) through the sweep engine."""
    kind, cfg = load_scenario(path, overrides)
    out = Path(out or f"runs/{Path(path).stem}")
    if kind == "mission":
        return run_one(cfg, out, rrd, spawn, progress)
    return run_grid(path, out, overrides, progress=progress)
