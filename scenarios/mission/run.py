"""One mission run into a folder: partial outputs after every capture, a final summary whatever ends it.

(``leafnbv run`` dispatches a scenario by its kind in :mod:`~leafnbv.scenarios.cli.dispatch`.)
"""

from __future__ import annotations

from pathlib import Path

from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.config.plants import load_cloud


def run_one(s: MissionScenario, out: Path, rrd: bool | None = None, spawn: bool = False, progress: bool = True) -> dict:
    """One mission into ``out``: partial outputs after every capture, then everything; returns the summary.

    One writer per folder (:mod:`~leafnbv.scenarios.mission.writer_lock`): a folder another run is writing
    into is refused before anything is read or cleared.  The folder is cleared of a previous mission's
    outputs first.  Whatever ends the mission, its ``summary.json`` ends in a final status: ``INTERRUPTED``
    (Ctrl-C, SIGTERM) or ``FAILED`` with the error, keeping what was observed; the exception is then raised
    again.
    """
    from leafnbv.scenarios.mission.outputs import clear_outputs
    from leafnbv.scenarios.mission.record import MissionStatus
    from leafnbv.scenarios.mission.writer_lock import mission_folder

    with mission_folder(Path(out)) as out:
        clear_outputs(out)
        if s.scene.row:  # a row of plants on one battery (scenarios/mission/row.py)
            from leafnbv.scenarios.mission.row import run_row, write_row

            return write_row(run_row(s, progress=progress), out)
        started: list = []
        try:
            return _fly_into(s, out, rrd, spawn, progress, started.append)
        except BaseException as exc:
            status = MissionStatus.INTERRUPTED if isinstance(exc, KeyboardInterrupt) else MissionStatus.FAILED
            detail = "stopped by the user" if status == MissionStatus.INTERRUPTED else f"{type(exc).__name__}: {exc}"
            _close_summary(s, out, started[0] if started else None, status, detail)
            raise


def _close_summary(s, out: Path, rec, status, detail: str) -> None:
    """Best effort, in order: every output, or just the summary, or at least no summary saying RUNNING."""
    from leafnbv.atomicio import write_json_atomic
    from leafnbv.scenarios.mission.outputs import failure_summary, write_final, write_summary

    if rec is not None:
        rec.outcome.end(status, detail)
    attempts = ([lambda: write_final(rec, out), lambda: write_summary(rec, out)] if rec is not None else []) + [
        lambda: write_json_atomic(out / "summary.json", failure_summary(s, str(status), detail))]
    for attempt in attempts:
        try:
            attempt()
            return
        except Exception:  # noqa: BLE001 - the disk that failed the mission may fail this too; the first error wins
            continue
    (out / "summary.json").unlink(missing_ok=True)  # a stale "RUNNING" would lie


def _fly_into(s: MissionScenario, out: Path, rrd, spawn, progress, on_start) -> dict:
    from leafnbv.scenarios.mission.session import run_mission
    from leafnbv.scenarios.mission.outputs import write_final, write_partial, write_timings

    cloud = load_cloud(s.plant)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc=f"mission {cloud.name}", unit="view")

    def on_step(rec):
        write_partial(rec, out)
        if bar is not None:
            bar.set_postfix(budget=f"{100 * rec.charged / rec.setup.budget:.0f}%", status=str(rec.outcome.status))
            bar.update(1)

    try:
        rec = run_mission(s, cloud, on_step=on_step, progress=progress, on_start=on_start)
    finally:
        if bar is not None:
            bar.close()
    result = write_final(rec, out)
    if (s.output.rrd if rrd is None else rrd) or spawn:
        from leafnbv.scenarios.viz.mission_rrd import log_mission

        with rec.outcome.timings.part("logging"):
            log_mission(rec, out / "mission.rrd")  # also with spawn: the file is kept, the viewer opens it
        result = write_timings(rec, out, result)
        if spawn:
            from leafnbv.scenarios.viz.rerun import open_in_viewer

            open_in_viewer(out / "mission.rrd")
    return result

