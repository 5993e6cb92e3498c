"""Executors: where a sweep's runs are computed.  One small interface, three implementations.

``executor.run(batches)`` takes batches of ``(id, config)`` pairs (the runs
of a batch share a prepared plant, so a batch goes to one worker) and
yields an :class:`~scenarios.sweep_store.Outcome` per run as batches finish,
in any order.  A run's own failure arrives as a failed outcome; a lost worker
is the executor's business:

- :class:`InProcess`: one after the other in this process (for debugging:
  breakpoints and tracebacks work).
- :class:`ProcessPool`: a local ``ProcessPoolExecutor``.  If a worker process
  dies (killed, out of memory), the pool is rebuilt; the runs that were in
  flight are retried alone, and one that kills its worker again is failed.
- :class:`DaskExecutor`: ``dask.distributed`` (an optional extra, imported only
  here): a scheduler address for a real cluster, or a ``LocalCluster``.  Dask
  reschedules the tasks of a worker that dies; a task that keeps killing
  workers comes back as a failed outcome (``KilledWorker``).
"""

from __future__ import annotations

import os
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Iterable, Iterator, Protocol

from leafnbv.errors import LeafnbvError
from leafnbv.scenarios.sweep.lifetime import pool_worker_init
from leafnbv.scenarios.sweep.store import Outcome, finished_outcome, started_file
from leafnbv.scenarios.sweep.worker import attempt_batch, preload


class ExecutorError(LeafnbvError, RuntimeError):
    """The executor itself failed (no Dask installed, scheduler unreachable, workers keep dying)."""


class Executor(Protocol):
    name: str

    def run(self, batches: Iterable[list[tuple[str, dict]]]) -> Iterator[Outcome]: ...

    def close(self) -> None: ...


class InProcess:
    name = "in-process"

    def __init__(self, out: str):
        self.out = str(out)

    def run(self, batches):
        for batch in batches:
            for item in batch:  # one at a time, so each outcome is stored as soon as it exists
                yield from attempt_batch([item], self.out)

    def close(self) -> None:
        pass


POLL_S = 1.0
"""While batches run, their runs' result.json files are looked for this often, so each finished run is
stored (and counted on the progress bar) when it finishes, not when its whole batch does."""


def _finished_early(in_flight, out: str, yielded: set):
    for batch in in_flight:
        for rid, _ in batch:
            if rid not in yielded:
                o = finished_outcome(rid, out)
                if o is not None:
                    yielded.add(rid)
                    yield o


def _once(outcomes, yielded: set):
    for o in outcomes:
        if o.id not in yielded:
            yielded.add(o.id)
            yield o


class ProcessPool:
    """A local process pool.  When a worker dies, the pool is rebuilt; the runs that were in flight are
    then tried one at a time in a pool of their own, so a run that kills its worker every time (a crash
    in native code, out of memory) is found, recorded as failed, and does not stop the sweep."""

    name = "process pool"

    def __init__(self, out: str, workers: int = 2):
        self.out, self.workers = str(out), workers
        self.restarts = 0
        self._pool: ProcessPoolExecutor | None = None

    def _start(self, workers: int) -> ProcessPoolExecutor:
        self._pool = ProcessPoolExecutor(max_workers=workers, initializer=pool_worker_init,
                                         initargs=(os.getpid(),))
        return self._pool

    def _stop(self, wait_for_runs: bool) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if not wait_for_runs:  # Ctrl-C or a lost worker: do not wait for the runs still going
            # SIGKILL, not SIGTERM: seen once in the suite, a Ctrl-C'd two-worker sweep printed "interrupted" and
            # did not exit within 60 s (not reproduced: 0 in 25 tries under load).  The driver's exit joins its
            # workers; a likely cause is a worker forked a moment before, still with the driver's Python SIGTERM
            # handler, stuck in native code where that handler never runs.  SIGKILL cannot be held off, and
            # abandoned runs lose nothing: results are written atomically, and a resume redoes them.
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.kill()
        pool.shutdown(wait=wait_for_runs, cancel_futures=True)

    def run(self, batches):
        todo = dict(enumerate(batches))
        yielded: set[str] = set()
        preload({cfg.get("kind") for b in todo.values() for _, cfg in b})  # forked workers inherit the imports
        while todo:
            pool = self._start(self.workers)
            futures = {pool.submit(attempt_batch, b, self.out): k for k, b in todo.items()}
            broken, clean = False, False
            try:
                while futures and not broken:
                    finished, _ = wait(futures, timeout=POLL_S, return_when=FIRST_COMPLETED)
                    if not finished:
                        yield from _finished_early((todo[k] for k in futures.values()), self.out, yielded)
                    for f in finished:
                        k = futures.pop(f)
                        try:
                            outcomes = f.result()
                        except BrokenProcessPool:
                            broken = True
                            continue
                        todo.pop(k)
                        yield from _once(outcomes, yielded)
                clean = not broken
            finally:
                self._stop(wait_for_runs=clean)
            if broken:
                self.restarts += 1
                yield from _once(self._quarantine(todo), yielded)

    def _quarantine(self, todo: dict):
        """Runs that had started but not finished when the pool broke, each alone in a one-worker pool."""
        for k in list(todo):
            rest = []
            for rid, cfg in todo[k]:
                if finished_outcome(rid, self.out) or not started_file(Path(self.out), rid).exists():
                    rest.append((rid, cfg))  # read back / not started yet: back with the others
                    continue
                try:
                    (outcome,) = self._start(1).submit(attempt_batch, [(rid, cfg)], self.out).result()
                except BrokenProcessPool:
                    outcome = Outcome(rid, False, None, "the worker process died while running this run, twice "
                                                        "(killed, out of memory, or a crash in native code)")
                finally:
                    self._stop(wait_for_runs=True)
                yield outcome
            if rest:
                todo[k] = rest
            else:
                todo.pop(k)

    def close(self) -> None:
        self._stop(wait_for_runs=False)


class DaskExecutor:
    name = "dask"

    def __init__(self, out: str, scheduler: str | None = None, workers: int = 2):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ExecutorError("the Dask executor needs dask.distributed: pip install 'leafnbv[dask]'") from None
        self.out = str(out)
        self.cluster = None
        try:
            if scheduler:
                self.client = Client(scheduler, timeout=30)
            else:
                import logging

                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
        except OSError as exc:
            if self.cluster is not None:
                self.cluster.close()
            raise ExecutorError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
        self.name = f"dask ({scheduler or f'LocalCluster, {workers} workers'})"

    def run(self, batches):

        from distributed import KilledWorker

        blind = sorted(w for w, ok in self.client.run(os.access, self.out, os.W_OK).items() if not ok)
        if blind:
            raise ExecutorError(f"Dask workers {', '.join(blind)} cannot write {self.out}: put --out on a filesystem "
                                "every worker shares")
        futures = {}
        for b in batches:
            # a fresh key per submission: two sweeps on one scheduler never share a task
            key = f"leafnbv-{b[0][0]}-{uuid.uuid4().hex[:8]}"
            futures[self.client.submit(attempt_batch, b, self.out, key=key)] = b
        yielded: set[str] = set()
        pending, next_scan = dict(futures), time.monotonic() + POLL_S
        while pending:
            done = [f for f in pending if f.done()]
            if not done:
                if time.monotonic() >= next_scan:
                    yield from _finished_early(pending.values(), self.out, yielded)
                    next_scan = time.monotonic() + POLL_S
                time.sleep(0.05)
                continue
            f = done[0]
            del pending[f]
            try:
                outcomes = f.result()
            except KilledWorker as exc:  # the batch killed every worker it was given: a failure of its runs
                outcomes = [finished_outcome(rid, self.out) or
                            Outcome(rid, False, None, f"KilledWorker: every worker running it died ({exc})")
                            for rid, _ in futures[f]]
            except Exception as exc:  # noqa: BLE001 - the cluster's fault (lost scheduler, cannot import us)
                raise ExecutorError(f"the Dask cluster failed a task: {type(exc).__name__}: {exc} (finished runs "
                                    "are stored; the others stay pending)") from exc
            yield from _once(outcomes, yielded)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(name: str, out, workers: int | None = None, scheduler: str | None = None) -> Executor:
    """An executor by name; ``workers`` None means two, or as many as this machine has if fewer."""
    if scheduler and name not in ("dask", "auto"):
        raise ExecutorError(f"--scheduler needs the dask executor, not {name!r}")
    from leafnbv.processors import available_cpus

    workers = workers if workers is not None else min(2, available_cpus())
    if name == "auto":
        name = "dask" if scheduler else ("process" if workers > 1 else "inprocess")
    if not scheduler and not 1 <= workers <= available_cpus():
        raise ExecutorError(f"--workers {workers}: this machine has {available_cpus()} processors "
                            f"(use 1 to {available_cpus()}; a Dask cluster takes --scheduler)")
    if name == "inprocess":
        return InProcess(out)
    if name == "process":
        return ProcessPool(out, workers)
    if name == "dask":
        return DaskExecutor(out, scheduler, workers)
    raise ExecutorError(f"unknown executor {name!r} (use inprocess, process or dask)")
