"""Sweeps: expansion and stable ids, the results store, executors agreeing, killed workers and sweeps losing nothing."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenarios.config import ConfigError
from scenarios.sweep_exec import ExecutorError, ProcessPool, make_executor
from scenarios.sweep_jobs import batches, run_sweep, sweep_report, sweep_status
from scenarios.sweep_spec import load_sweep, prepare_key
from scenarios.sweep_store import Outcome, ResultStore, StoreError

REPO = Path(__file__).resolve().parents[2]
SMALL = """kind = "sweep"
base = "{base}"
[set]
"plants.cultivars" = ["B"]
"plants.stages" = {stages}
"plants.voxel" = {voxel}
"planner.budgets" = ["B1", "B2"]
"planner.methods" = ["attention", "cig"]
{extra}
"""


def sweep_file(tmp_path, stages="[1, 2]", voxel=0.004, extra="", name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(SMALL.format(base=REPO / "scenarios" / "paper_offline.toml", stages=stages, voxel=voxel, extra=extra))
    return p


def strip_timings(result: dict) -> dict:
    return {k: v for k, v in result.items() if not k.startswith("seconds")}


def results(out) -> dict:
    return {r["id"]: strip_timings(r["result"]) for r in ResultStore(out).rows(status="done")}


# ---------------------------------------------------------------- expansion
def test_axes_expand_into_runs_with_stable_ids(tmp_path):
    a = load_sweep(sweep_file(tmp_path, extra='[axes]\n"planner.window" = [2, 3]\n"plants.seed" = [0, 1]'))
    assert len(a.runs) == 2 * 2 * 2 * 2 * 2 and a.axis_names == ("planner.window", "plants.seed")
    assert len({r.id for r in a.runs}) == len(a.runs)
    again = load_sweep(sweep_file(tmp_path, extra='[axes]\n"plants.seed" = [1, 0]\n"planner.window" = [3, 2]',
                                  name="t.toml"))
    assert {r.id for r in again.runs} == {r.id for r in a.runs}  # same runs, described in another order
    r = next(r for r in a.runs if r.axes == {"planner.window": 3, "plants.seed": 1, "plant": "B1_20220520_a",
                                              "budget": "B2", "method": "cig"})
    assert r.config["scenario"]["planner"]["window"] == 3 and r.config["plant"]["seed"] == 1
    # a value that changes nothing the run computes from does not change its id: the duplicates merge
    dup = load_sweep(sweep_file(tmp_path, extra='[axes]\n"run.workers" = [1, 2]', name="u.toml"))
    assert len(dup.runs) == 8 and dup.duplicates == 8
    # the plain scenario is a sweep without axes and gives the same ids as the sweep built on it
    assert {r.id for r in load_sweep(REPO / "scenarios" / "paper_offline.toml").runs} == \
           {r.id for r in load_sweep(REPO / "scenarios" / "sweeps" / "paper.toml").runs}


def test_runs_of_one_plant_form_one_batch(tmp_path):
    sw = load_sweep(sweep_file(tmp_path, extra='[axes]\n"planner.window" = [2, 3]\n"plants.seed" = [0, 1]'))
    b = batches(sw.runs)
    # the window does not change the prepared plant, the generator seed does: 2 plants x 2 seeds
    assert len(b) == 4 and all(len(x) == 8 for x in b)
    assert all(len({json.dumps(prepare_key(dict(cfg))) for _, cfg in x}) == 1 for x in b)
    assert [len(x) for x in batches(sw.runs, max_runs=5)] == [5, 3] * 4
    assert sorted(i for x in b for i, _ in x) == sorted(r.id for r in sw.runs)


def test_mission_and_grid_bases_expand(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(f'kind = "sweep"\nbase = "{REPO / "scenarios" / "demo.toml"}"\n[axes]\nseed = [0, 1, 2]\n'
                 '"camera.sigma_per_m2" = [0.002, 0.004]\n')
    sw = load_sweep(p)
    assert sw.base_kind == "mission" and len(sw.runs) == 6 and {r.kind for r in sw.runs} == {"mission"}
    assert sorted({r.config["scenario"]["seed"] for r in sw.runs}) == [0, 1, 2]
    noise = load_sweep(REPO / "scenarios" / "sweeps" / "closed_loop_noise.toml")
    assert len(noise.runs) == 28 * 3 * 3 * 3 * 3


@pytest.mark.parametrize("extra, match", [
    ('[axes]\n"planner.window" = 3', "non-empty list"),
    ('[axes]\n"planner.windw" = [3]', "windw"),
    ('[axes]\n"planner.window" = [0]', "window"),
    ('[sweep]\nx = 1', "unknown key 'sweep'"),
])
def test_bad_sweeps_name_what_is_wrong(tmp_path, extra, match):
    with pytest.raises(ConfigError, match=match):
        load_sweep(sweep_file(tmp_path, extra=extra))


def test_missing_base(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('kind = "sweep"\nbase = "nope.toml"\n')
    with pytest.raises(ConfigError, match="nope.toml: no such scenario file"):
        load_sweep(p)


# -------------------------------------------------------------------- store
def test_store_keeps_a_success_over_a_later_failure_and_counts_attempts(tmp_path):
    sw = load_sweep(sweep_file(tmp_path))
    st = ResultStore(tmp_path / "out")
    a, b = sw.runs[:2]
    st.record(a, Outcome(a.id, False, None, "boom"))
    st.record(a, Outcome(a.id, True, {"f1": 0.5}))
    st.record(a, Outcome(a.id, False, None, "late duplicate"))
    st.record(b, Outcome(b.id, False, None, "bad"))
    rows = {r["id"]: r for r in st.rows()}
    assert rows[a.id]["status"] == "done" and rows[a.id]["result"] == {"f1": 0.5} and rows[a.id]["attempts"] == 2
    assert rows[b.id]["status"] == "failed" and rows[b.id]["error"] == "bad"
    assert st.done_ids() == {a.id} and st.failed_ids() == {b.id}


def test_a_damaged_store_is_a_clear_error(tmp_path):
    (tmp_path / "sweep.sqlite").write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(StoreError, match="sweep.sqlite"):
        ResultStore(tmp_path)


# ---------------------------------------------------------------- executors
def test_executors_agree_and_a_rerun_does_nothing(tmp_path):
    spec = sweep_file(tmp_path)
    one = run_sweep(spec, tmp_path / "one", "inprocess", progress=False)
    two = run_sweep(spec, tmp_path / "two", "process", workers=2, progress=False)
    assert one["done"] == two["done"] == one["runs"] == 8 and one["ran"] == two["ran"] == 8
    assert results(tmp_path / "one") == results(tmp_path / "two")
    again = run_sweep(spec, tmp_path / "one", "inprocess", progress=False)
    assert again["ran"] == 0 and again["done"] == 8
    with pytest.raises(ExecutorError, match="--scheduler"):
        make_executor("process", tmp_path, 2, "tcp://nowhere:1")


def test_a_killed_pool_worker_loses_and_duplicates_nothing(tmp_path):
    spec = sweep_file(tmp_path, stages="[1, 2, 3]")
    pool = ProcessPool(str(tmp_path / "out"), workers=2)
    killed = []

    def kill_one(outcome, ex):
        if not killed:
            pid = next(iter(ex._pool._processes))  # one of this pool's worker processes
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    r = run_sweep(spec, tmp_path / "out", progress=False, on_outcome=kill_one, executor_obj=pool)
    assert killed and pool.restarts >= 1
    assert r["done"] == r["runs"] == 12 and r["pending"] == 0
    rows = ResultStore(tmp_path / "out").rows()
    assert len(rows) == 12 and {x["attempts"] for x in rows} == {1}
    assert len(list((tmp_path / "out" / "runs").glob("*/result.json"))) == 12


def test_dask_local_cluster_survives_a_killed_worker(tmp_path):
    pytest.importorskip("dask.distributed")
    from scenarios.sweep_exec import DaskExecutor

    spec = sweep_file(tmp_path, stages="[1, 2, 3]")
    ex = DaskExecutor(str(tmp_path / "dask"), workers=2)
    killed = []

    def kill_one(outcome, ex_):
        if not killed:
            pids = ex_.client.run(os.getpid)
            pid = sorted(pids.values())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    try:
        r = run_sweep(spec, tmp_path / "dask", progress=False, on_outcome=kill_one, executor_obj=ex)
    finally:
        ex.close()
    assert killed and r["done"] == r["runs"] == 12 and r["failed"] == 0
    assert len(ResultStore(tmp_path / "dask").rows()) == 12
    ref = run_sweep(spec, tmp_path / "ref", "inprocess", progress=False)
    assert ref["done"] == 12 and results(tmp_path / "dask") == results(tmp_path / "ref")


# ------------------------------------------------------------ interruptions
def _sweep_process(spec, out, cache, *extra):
    env = {**os.environ, "LEAFNBV_CACHE": str(cache)}
    return subprocess.Popen([sys.executable, "-m", "scenarios.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", "1", *extra], cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _done_in(out) -> int:
    db = Path(out) / "sweep.sqlite"
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return c.execute("SELECT COUNT(*) FROM runs WHERE status = 'done'").fetchone()[0]
    except sqlite3.OperationalError:
        return 0  # not created yet


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["killed", "ctrl-c"])
def test_a_stopped_sweep_resumes_without_losing_or_redoing(tmp_path, sig):
    spec = sweep_file(tmp_path, stages="[1, 2, 3, 4]", voxel=0.003)
    out, cache = tmp_path / "out", tmp_path / "cache"  # a cold cache: the runs take long enough to stop mid-way
    proc = _sweep_process(spec, out, cache)
    end = time.monotonic() + 120
    while _done_in(out) < 3 and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.02)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == (-9 if sig == signal.SIGKILL else 130), err
    if sig == signal.SIGINT:
        assert "interrupted" in err and "Traceback" not in err
    before = {r["id"]: r["finished_at"] for r in ResultStore(out).rows()}
    assert 3 <= len(before) < 16, "the sweep was not stopped mid-way"
    assert sweep_status(spec, out)["pending"] == 16 - len(before)
    proc = _sweep_process(spec, out, cache)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    after = {r["id"]: r for r in ResultStore(out).rows()}
    assert len(after) == 16 and all(r["status"] == "done" and r["attempts"] == 1 for r in after.values())
    assert all(after[i]["finished_at"] == t for i, t in before.items())  # finished runs were not run again


def test_a_finished_run_missing_from_the_store_is_adopted_not_rerun(tmp_path):
    spec = sweep_file(tmp_path)
    run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    victim = load_sweep(spec).runs[3].id
    with sqlite3.connect(tmp_path / "out" / "sweep.sqlite") as c:  # as if the driver died before recording it
        c.execute("DELETE FROM runs WHERE id = ?", (victim,))
    assert sweep_status(spec, tmp_path / "out")["finished_not_recorded"] == 1
    r = run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    assert r["adopted"] == 1 and r["ran"] == 0 and r["done"] == 8


# ------------------------------------------------------ failures and report
def test_failed_runs_are_recorded_and_retried_only_on_request(tmp_path):
    plants = tmp_path / "plants"
    plants.mkdir()
    from sim.plantgen import generate_plant
    from sim.plantio import write_plant

    write_plant(generate_plant("B", 1, 0).cloud.voxel_downsample(0.004), plants / "good.xyz")
    (plants / "broken.xyz").write_text("//X Y Z R G B class instance\n1 2 3 4 5 6 1 0\n1 2 oops 4 5 6 1 0\n")
    spec = sweep_file(tmp_path, extra=f'"plants.plants_dir" = "{plants}"')
    r = run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    assert r["done"] == 4 and r["failed"] == 4 and r["pending"] == 0
    st = sweep_status(spec, tmp_path / "out")
    assert len(st["failures"]) == 4 and all("broken.xyz:3" in e and "not a number" in e for e in st["failures"].values())
    assert run_sweep(spec, tmp_path / "out", "inprocess", progress=False)["ran"] == 0
    again = run_sweep(spec, tmp_path / "out", "inprocess", retry_failed=True, progress=False)
    assert again["ran"] == 4 and again["failed"] == 4
    assert {x["attempts"] for x in ResultStore(tmp_path / "out").rows(status="failed")} == {2}


def test_report_rebuilds_tables_per_axis_value(tmp_path):
    spec = sweep_file(tmp_path, extra='[axes]\n"planner.window" = [1, 3]')
    with pytest.raises(FileNotFoundError, match="no finished runs"):
        sweep_report(spec, tmp_path / "out")
    run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    rep = sweep_report(spec, tmp_path / "out")
    assert set(rep["groups"]) == {"planner.window=1", "planner.window=3"} and rep["runs_in_report"] == 16
    for g in rep["groups"]:
        d = tmp_path / "out" / "report" / g
        assert (d / "f1_vs_stage.png").stat().st_size > 1000
        assert "| **mean B1** |" in (d / "table_f1.md").read_text()
    lines = (tmp_path / "out" / "report" / "runs.csv").read_text().splitlines()
    assert lines[0].startswith("id,planner.window,plant,budget,method,f1") and len(lines) == 17
    # the table's numbers are the store's numbers
    f1 = {(r["axes"]["planner.window"], r["axes"]["plant"], r["axes"]["budget"], r["axes"]["method"]): r["result"]["f1"]
          for r in ResultStore(tmp_path / "out").rows()}
    table = (tmp_path / "out" / "report" / "planner.window=3" / "table_f1.md").read_text()
    assert f"{100 * f1[(3, 'B1_20220513_a', 'B2', 'cig')]:.2f}" in table


def test_cli_sweep_status_and_report(tmp_path, capsys):
    from scenarios.cli import main

    spec = sweep_file(tmp_path)
    out = str(tmp_path / "out")
    assert main(["--json", "sweep", "status", str(spec), "--out", out]) == 0
    assert json.loads(capsys.readouterr().out)["pending"] == 8
    assert main(["--json", "sweep", str(spec), "--out", out, "--workers", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["done"] == 8
    assert main(["--json", "report", str(spec), "--out", out]) == 0
    assert Path(json.loads(capsys.readouterr().out)["csv"]).exists()
    assert main(["sweep", "status", "a", "b"]) == 2
    assert main(["sweep", str(spec), "--executor", "process", "--scheduler", "tcp://x:1", "--out", out]) == 2
    assert "--scheduler" in capsys.readouterr().err


def test_a_mission_sweep_runs_and_reports(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(f'kind = "sweep"\nbase = "{REPO / "scenarios" / "demo.toml"}"\n[set]\n"views.n_rows" = 3\n'
                 '"camera.width" = 160\n"camera.height" = 90\n"planner.budget" = "B1"\n"output.meshes" = false\n'
                 '"output.rrd" = false\n"output.figure" = false\n')
    r = run_sweep(p, tmp_path / "out", "inprocess", progress=False)
    assert r["done"] == 1 and r["failed"] == 0
    (rec,) = ResultStore(tmp_path / "out").rows()
    summary = json.loads((tmp_path / "out" / "runs" / rec["id"] / "summary.json").read_text())
    assert summary["status"] == "COMPLETED" and rec["result"]["f1"] == summary["f1"] > 0
    rep = sweep_report(p, tmp_path / "out")
    table = (tmp_path / "out" / "report" / "all" / "table_f1.md").read_text()
    assert rep["runs_in_report"] == 1 and f"{100 * summary['f1']:.2f}" in table


def test_dask_is_imported_only_when_asked_for(tmp_path, monkeypatch):
    code = ("import sys; from scenarios.cli import main; "
            f"assert main(['sweep', {str(sweep_file(tmp_path))!r}, '--out', {str(tmp_path / 'o')!r}, '--workers', '2']) == 0; "
            "assert 'distributed' not in sys.modules and 'dask' not in sys.modules, 'dask was imported'")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if the extra were not installed
    with pytest.raises(ExecutorError, match=r"leafnbv\[dask\]"):
        make_executor("dask", tmp_path, 2)
