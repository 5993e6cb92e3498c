"""Sweeps: the results store, executors agreeing, killed workers and stopped sweeps losing nothing, reports."""

import json
import multiprocessing
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.sweep.executors import ExecutorError, ProcessPool, make_executor
from leafnbv.scenarios.sweep.driver import run_sweep, sweep_report, sweep_status
from leafnbv.scenarios.sweep.spec import load_sweep
from leafnbv.scenarios.sweep.store import Outcome, ResultStore, StoreError
from waiting import wait_until


def strip_timings(result: dict) -> dict:
    return {k: v for k, v in result.items() if not k.startswith("seconds")}


def results(out) -> dict:
    return {r["id"]: strip_timings(r["result"]) for r in ResultStore(out).rows(status="done")}


# -------------------------------------------------------------------- store
def test_store_keeps_a_success_over_a_later_failure_and_counts_attempts(tmp_path, sweep_file):
    sw = load_sweep(sweep_file())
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
def test_executors_agree_and_a_rerun_does_nothing(tmp_path, sweep_file):
    spec = sweep_file()
    one = run_sweep(spec, tmp_path / "one", "inprocess", progress=False)
    two = run_sweep(spec, tmp_path / "two", "process", workers=2, progress=False)
    assert one["done"] == two["done"] == one["runs"] == 8 and one["ran"] == two["ran"] == 8
    assert results(tmp_path / "one") == results(tmp_path / "two")
    again = run_sweep(spec, tmp_path / "one", "inprocess", progress=False)
    assert again["ran"] == 0 and again["done"] == 8
    with pytest.raises(ExecutorError, match="--scheduler"):
        make_executor("process", tmp_path, 2, "tcp://nowhere:1")


def test_the_pool_runs_everything_on_its_n_workers(tmp_path, sweep_file):
    """Regression: one pool per batch was started (a dict comprehension called the pool factory per item),
    so a closed-loop sweep ran 28 missions at once on 2 cores."""
    spec = sweep_file(stages="[1, 2, 3, 4]")
    assert run_sweep(spec, tmp_path / "out", "process", workers=2, progress=False)["done"] == 16
    pids = {f.read_text().split()[1] for f in (tmp_path / "out" / "runs").glob("*/started")}
    assert len(pids) <= 2, pids


def test_a_killed_pool_worker_loses_and_duplicates_nothing(tmp_path, sweep_file):
    spec = sweep_file(stages="[1, 2, 3]")
    pool = ProcessPool(str(tmp_path / "out"), workers=2)
    killed = []

    written = {}

    def kill_one(outcome, ex):
        if not killed:
            pid = next(iter(ex._pool._processes))  # one of this pool's worker processes
            written.update({f: f.stat().st_mtime_ns for f in (tmp_path / "out" / "runs").glob("*/result.json")})
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    r = run_sweep(spec, tmp_path / "out", progress=False, on_outcome=kill_one, executor_obj=pool)
    assert killed and pool.restarts >= 1
    assert r["done"] == r["runs"] == 12 and r["pending"] == 0
    rows = ResultStore(tmp_path / "out").rows()
    assert len(rows) == 12 and {x["attempts"] for x in rows} == {1}
    assert len(list((tmp_path / "out" / "runs").glob("*/result.json"))) == 12
    assert written and all(f.stat().st_mtime_ns == t for f, t in written.items())  # read back, not run again


def test_a_run_that_kills_its_worker_every_time_is_failed_and_the_rest_finish(tmp_path, monkeypatch, sweep_file):
    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the poisoned run is planted by patching the parent, which only forked workers inherit")
    import leafnbv.scenarios.sweep.worker as worker

    spec = sweep_file()
    poison = load_sweep(spec).runs[5]
    real = worker.execute_run

    def crash_on_poison(config, folder):
        if Path(folder).name == poison.id:
            os.kill(os.getpid(), signal.SIGKILL)  # what a segfault in native code looks like from outside
        return real(config, folder)

    monkeypatch.setattr(worker, "execute_run", crash_on_poison)
    r = run_sweep(spec, tmp_path / "out", "process", workers=2, progress=False)
    assert r["done"] == 7 and r["failed"] == 1 and r["pending"] == 0
    (bad,) = ResultStore(tmp_path / "out").rows(status="failed")
    assert bad["id"] == poison.id and "worker process died" in bad["error"]


@pytest.mark.slow
def test_dask_local_cluster_survives_a_killed_worker(tmp_path, sweep_file):
    pytest.importorskip("dask.distributed")
    from leafnbv.scenarios.sweep.executors import DaskExecutor

    spec = sweep_file(stages="[1, 2, 3]")
    ex = DaskExecutor(str(tmp_path / "dask"), workers=2)
    killed = []

    def kill_one(outcome, ex_):
        if not killed:
            pids = ex_.client.run(os.getpid)
            busy = [w for w, keys in ex_.client.processing().items() if keys]
            pid = pids[busy[0]] if busy else sorted(pids.values())[0]  # a worker with a batch in hand
            os.kill(pid, signal.SIGKILL)
            killed.append((pid, bool(busy)))

    try:
        r = run_sweep(spec, tmp_path / "dask", progress=False, on_outcome=kill_one, executor_obj=ex)
    finally:
        ex.close()
    assert killed and killed[0][1], "no worker had a batch when one was killed"
    assert r["done"] == r["runs"] == 12 and r["failed"] == 0
    assert len(ResultStore(tmp_path / "dask").rows()) == 12
    ref = run_sweep(spec, tmp_path / "ref", "inprocess", progress=False)
    assert ref["done"] == 12 and results(tmp_path / "dask") == results(tmp_path / "ref")


# ------------------------------------------------------------ interruptions
def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a background job (CI) inherits SIGINT ignored


def _sweep_process(spec, out, cache, workers=1):
    env = {**os.environ, "LEAFNBV_CACHE": str(cache)}
    return subprocess.Popen([sys.executable, "-m", "leafnbv.scenarios.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", str(workers)], cwd=SCENARIOS_DIR.parent, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)


def _running(out) -> list[int]:
    """Pids whose command line names ``out`` (the driver's pool workers share it)."""
    pids = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if str(out).encode() in (d / "cmdline").read_bytes():
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


def _done_in(out) -> int:
    db = Path(out) / "sweep.sqlite"
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return c.execute("SELECT COUNT(*) FROM runs WHERE status = 'done'").fetchone()[0]
    except sqlite3.OperationalError:
        return 0  # not created yet


STOPPED = {"stages": "[1, 2, 3]", "voxel": 0.003}
"""The sweep the stopped-sweep tests stop: 12 runs (stages 1-3; 16 with stage 4 checked nothing more)."""


@pytest.mark.slow
@pytest.mark.parametrize("sig, workers", [(signal.SIGKILL, 1), (signal.SIGKILL, 2), (signal.SIGTERM, 2),
                                         (signal.SIGINT, 1), (signal.SIGINT, 2)],
                         ids=["killed", "killed-pool", "terminated-pool", "ctrl-c", "ctrl-c-pool"])
def test_a_stopped_sweep_resumes_without_losing_or_redoing(tmp_path, sig, workers, sweep_file, capsys):
    # a cold cache: the runs take long enough to stop mid-way
    spec = sweep_file(**STOPPED)
    n = len(load_sweep(spec).runs)
    out, cache = tmp_path / "out", tmp_path / "cache"
    proc = _sweep_process(spec, out, cache, workers)
    wait_until(lambda: _done_in(out) >= 3 or proc.poll() is not None, 120, "three runs done")
    done_at_signal = _done_in(out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)  # the timeout only ends a hang; promptness is counted below
    assert proc.returncode == {signal.SIGKILL: -9, signal.SIGTERM: 143, signal.SIGINT: 130}[sig], err
    if sig != signal.SIGKILL:
        assert ("interrupted" in err or "terminated" in err) and "Traceback" not in err
    before = {r["id"]: r["finished_at"] for r in ResultStore(out).rows()}
    assert n == 12 and 3 <= len(before) < n, "the sweep was not stopped mid-way"
    # stopped promptly: no run was started after the signal, only those in flight could still finish
    assert len(before) <= done_at_signal + workers, (done_at_signal, len(before))
    wait_until(lambda: not _running(out), 10, "the stopped sweep's worker processes gone",
               poll=0.1, detail=lambda: f": still running {_running(out)}")
    assert sweep_status(spec, out)["pending"] == n - len(before)
    # the same command resumes (regression: orphans held the lock: the driver's lock is a record lock, which
    # another process holding it denies to this one as to a subprocess).  In this process: what is under test
    # is the store the stopped sweep left, not a second process start.  On the test run's shared cache, not
    # the stopped sweep's cold one: the first resume computes the visibility its plants lack, the later
    # variants' read it (a cache hit is the visibility computed), and in one worker the prepared plants are
    # kept in memory from one resume to the next
    from leafnbv.scenarios.cli.main import main

    capsys.readouterr()
    code = main(["sweep", str(spec), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "another sweep is running" not in err
    after = {r["id"]: r for r in ResultStore(out).rows()}
    assert len(after) == n and all(r["status"] == "done" and r["attempts"] == 1 for r in after.values())
    assert all(after[i]["finished_at"] == t for i, t in before.items())  # finished runs were not run again


def test_a_finished_run_missing_from_the_store_is_adopted_not_rerun(tmp_path, sweep_file):
    spec = sweep_file()
    run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    victim = load_sweep(spec).runs[3].id
    with sqlite3.connect(tmp_path / "out" / "sweep.sqlite") as c:  # as if the driver died before recording it
        c.execute("DELETE FROM runs WHERE id = ?", (victim,))
    assert sweep_status(spec, tmp_path / "out")["finished_not_recorded"] == 1
    r = run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    assert r["adopted"] == 1 and r["ran"] == 0 and r["done"] == 8


# ------------------------------------------------------ failures and report
@pytest.fixture(scope="module")
def good_and_broken(tmp_path_factory):
    """A plants folder of two files: a good plant (B stage 1) and one with a bad number on line 3.  Shared by
    the tests that only read it."""
    from leafnbv.sim.plant.generator import generate_plant
    from leafnbv.sim.plant.io import write_plant

    plants = tmp_path_factory.mktemp("plants")
    write_plant(generate_plant("B", 1, 0).cloud.voxel_downsample(0.004), plants / "good.xyz")
    (plants / "broken.xyz").write_text("//X Y Z R G B class instance\n1 2 3 4 5 6 1 0\n1 2 oops 4 5 6 1 0\n")
    return plants


def test_failed_runs_are_recorded_and_retried_only_on_request(tmp_path, sweep_file, good_and_broken):
    plants = good_and_broken
    spec = sweep_file(extra=f'"plants.plants_dir" = "{plants}"')
    r = run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
    assert r["done"] == 4 and r["failed"] == 4 and r["pending"] == 0
    st = sweep_status(spec, tmp_path / "out")
    assert len(st["failures"]) == 4 and all("broken.xyz:3" in e and "not a number" in e for e in st["failures"].values())
    assert run_sweep(spec, tmp_path / "out", "inprocess", progress=False)["ran"] == 0
    again = run_sweep(spec, tmp_path / "out", "inprocess", retry_failed=True, progress=False)
    assert again["ran"] == 4 and again["failed"] == 4
    assert {x["attempts"] for x in ResultStore(tmp_path / "out").rows(status="failed")} == {2}


def test_a_sweep_with_failed_runs_exits_2_saying_how_many_as_offline_does(tmp_path, sweep_file, capsys,
                                                                         good_and_broken):
    """Regression (issue 22, 6): ``leafnbv sweep`` exited 0 with half its runs failed (also with
    --retry-failed) where ``leafnbv offline`` exits 2 on the same input."""
    from leafnbv.scenarios.cli.main import main

    plants = good_and_broken
    spec, out = sweep_file(extra=f'"plants.plants_dir" = "{plants}"'), str(tmp_path / "out")
    for retry in ([], ["--retry-failed"]):
        assert main(["sweep", str(spec), "--out", out, "--workers", "1", *retry]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1].startswith("error: 4 of 8 runs failed, first: ") and "broken.xyz:3" in err[-1]
        assert "--retry-failed" in err[-1] and f"leafnbv sweep status {spec} --out {out}" in err[-1]
        assert len(ResultStore(out).rows(status="done")) == 4  # the good plant's runs are kept
    assert main(["sweep", str(spec), "--out", out, "--workers", "1"]) == 2  # nothing ran: still 4 failed
    assert "4 of 8 runs failed" in capsys.readouterr().err


def test_report_rebuilds_tables_per_axis_value(tmp_path, sweep_file):
    spec = sweep_file(extra='[axes]\n"planner.window" = [1, 3]')
    with pytest.raises(StoreError, match="no sweep store here"):
        sweep_report(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # neither report nor status creates a store
    assert sweep_status(spec, tmp_path / "out")["pending"] == 16 and not (tmp_path / "out").exists()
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


def test_cli_sweep_status_and_report(tmp_path, capsys, sweep_file):
    from leafnbv.scenarios.cli.main import main

    spec = sweep_file()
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
    # 2 rows of 3 views: a mission that completes through the sweep engine is the case, not its size
    p = tmp_path / "m.toml"
    p.write_text(f'kind = "sweep"\nbase = "{SCENARIOS_DIR / "demo.toml"}"\n[set]\n"views.n_rows" = 2\n'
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


def test_dask_is_imported_only_when_asked_for(tmp_path, monkeypatch, sweep_file):
    code = ("import sys; from leafnbv.scenarios.cli import main; "
            f"assert main(['sweep', {str(sweep_file())!r}, '--out', {str(tmp_path / 'o')!r}, '--workers', '2']) == 0; "
            "assert 'distributed' not in sys.modules and 'dask' not in sys.modules, 'dask was imported'")
    done = subprocess.run([sys.executable, "-c", code], cwd=SCENARIOS_DIR.parent, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if the extra were not installed
    with pytest.raises(ExecutorError, match=r"leafnbv\[dask\]"):
        make_executor("dask", tmp_path, 2)


def test_a_second_driver_on_the_same_folder_is_refused(tmp_path, sweep_file):
    from leafnbv.scenarios.sweep.store import driver_lock

    spec = sweep_file()
    with driver_lock(tmp_path / "out"):
        with pytest.raises(StoreError, match="another sweep is running"):
            run_sweep(spec, tmp_path / "out", "inprocess", progress=False)
        other = subprocess.run([sys.executable, "-m", "leafnbv.scenarios.cli", "sweep", str(spec), "--out",
                                str(tmp_path / "out"), "--workers", "1"], capture_output=True, text=True, timeout=120)
        assert other.returncode == 2 and f"(pid {os.getpid()})" in other.stderr
    assert run_sweep(spec, tmp_path / "out", "inprocess", progress=False)["done"] == 8


def test_a_lock_left_by_a_dead_driver_is_taken_over_with_a_notice(tmp_path, sweep_file, capsys):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / "sweep.lock").write_text(str(dead.pid))  # what a driver killed with -9 leaves
    assert run_sweep(sweep_file(), out, "inprocess", progress=False)["done"] == 8
    assert f"(pid {dead.pid}) is gone; taking over" in capsys.readouterr().err


def test_report_labels_shared_runs_by_the_sweep_asked_for(tmp_path, sweep_file):
    plain = sweep_file()
    run_sweep(plain, tmp_path / "out", "inprocess", progress=False)
    # the same runs (window 3 is the default) plus window 1, reported by a sweep with a window axis
    axed = sweep_file(extra='[axes]\n"planner.window" = [1, 3]', name="axed.toml")
    r = run_sweep(axed, tmp_path / "out", "inprocess", progress=False)
    assert r["ran"] == 8 and r["done"] == 16
    rep = sweep_report(axed, tmp_path / "out")
    assert set(rep["groups"]) == {"planner.window=1", "planner.window=3"} and rep["runs_in_report"] == 16


def test_runs_of_a_batch_in_flight_are_reported_once_each_as_they_finish(tmp_path):
    from leafnbv.scenarios.sweep.executors import _finished_early, _once
    from leafnbv.atomicio import write_json_atomic

    out = str(tmp_path)
    batch = [("a" * 16, {}), ("b" * 16, {}), ("c" * 16, {})]
    for rid in ("a" * 16, "c" * 16):
        write_json_atomic(tmp_path / "runs" / rid / "result.json", {"id": rid, "result": {"f1": 1.0}, "seconds": 1.0})
    yielded = set()
    assert [o.id for o in _finished_early([batch], out, yielded)] == ["a" * 16, "c" * 16]
    assert list(_finished_early([batch], out, yielded)) == []  # nothing twice
    final = [Outcome(rid, True, {"f1": 1.0}) for rid, _ in batch]  # the batch's own answer, when it ends
    assert [o.id for o in _once(final, yielded)] == ["b" * 16]
