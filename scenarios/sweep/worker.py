"""What a sweep worker does with one run spec, in whatever process or machine it lands on.

:func:`attempt` runs one spec, writes ``runs/<id>/result.json`` atomically
and returns an :class:`~scenarios.sweep_store.Outcome`; an exception inside
the run becomes a failed outcome (with the traceback's tail), not a crash of
the sweep.  Executors send :func:`attempt_batch` a group of runs that share a
prepared plant (prepared once per worker process and kept for the next
runs); a run whose result.json is already there (its batch was cut short by a
lost worker) is read back, not computed again.
"""

from __future__ import annotations

import json
import os
import socket
import time
import traceback
from functools import lru_cache
from pathlib import Path

from leafnbv.scenarios.sweep.spec import prepare_key
from leafnbv.scenarios.sweep.store import Outcome, finished_outcome, result_file, run_dir, started_file
from leafnbv.atomicio import write_json_atomic


@lru_cache(maxsize=4)
def _prepared(key: str):
    from leafnbv.scenarios.config.offline import parse_offline
    from leafnbv.scenarios.offline.runner import prepare_plant

    k = json.loads(key)
    if "planner" in k:  # a prepared plant does not depend on the method: any one that every model source allows
        k["planner"] = {**k["planner"], "methods": ["attention"]}
    return prepare_plant(k.pop("plant"), parse_offline(k, "<sweep run>"))


def preload(kinds) -> None:
    """Import what :func:`execute_run` imports for runs of ``kinds`` ("offline", "mission"), and Open3D, which
    their meshing and reconstruction import when they run: a pool's driver calls this before it forks its
    workers, which then inherit the modules instead of each importing them (every worker of a pool, and again
    in every pool rebuilt after a lost worker; with the fork start method, Linux's default before Python 3.14).
    An Open3D that cannot be imported is left for the runs to report, each as its own failure."""
    if "offline" in kinds:
        import leafnbv.scenarios.config.offline  # noqa: F401
        import leafnbv.scenarios.offline.runner  # noqa: F401
    if "mission" in kinds:
        import leafnbv.scenarios.config.mission  # noqa: F401
        import leafnbv.scenarios.mission.run  # noqa: F401
    if kinds:
        try:
            import open3d  # noqa: F401
        except (ImportError, OSError):  # e.g. libusb missing: the runs say so, with the hint
            pass


def execute_run(config: dict, folder: Path) -> dict:
    """Compute one run from its config; returns its result (the offline row or the mission summary)."""
    if config["kind"] == "offline":
        from leafnbv.scenarios.config.offline import parse_offline
        from leafnbv.scenarios.offline.runner import run_method

        s = parse_offline(config["scenario"], "<sweep run>")
        key = json.dumps(prepare_key(config), sort_keys=True)
        return run_method(config["plant"], s, _prepared(key), config["budget"], config["method"])
    if config["kind"] == "mission":
        from leafnbv.scenarios.config.mission import parse_mission
        from leafnbv.scenarios.mission.run import run_one

        sc = dict(config["scenario"])
        s = parse_mission(sc, "<sweep run>")
        return run_one(s, folder, progress=False)
    raise ValueError(f"unknown run kind {config['kind']!r}")


def attempt(spec_id: str, config: dict, out: str) -> Outcome:
    """Run one spec into ``out/runs/<id>/``; never raises for a failure of the run itself."""
    folder = run_dir(Path(out), spec_id)
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    host = socket.gethostname()
    started_file(Path(out), spec_id).write_text(f"{host} {os.getpid()} {time.time():.3f}\n")
    try:
        result = execute_run(config, folder)
    except Exception as exc:  # noqa: BLE001 - a failed run is data: recorded, reported, retried on request
        tail = "".join(traceback.format_exception(exc)[-6:])
        return Outcome(spec_id, False, None, f"{type(exc).__name__}: {exc}\n{tail}", time.perf_counter() - t0, host)
    seconds = time.perf_counter() - t0
    write_json_atomic(result_file(Path(out), spec_id), {"id": spec_id, "result": result, "seconds": seconds,
                                                        "host": host})
    return Outcome(spec_id, True, result, None, seconds, host)


def attempt_batch(items: list[tuple[str, dict]], out: str) -> list[Outcome]:
    """:func:`attempt` for each ``(id, config)`` in turn, reusing results already on disk."""
    return [finished_outcome(rid, out) or attempt(rid, cfg, out) for rid, cfg in items]
