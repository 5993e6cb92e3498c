"""Executors: where a sweep's runs are computed.  One small interface, three implementations.

``executor.run(batches)`` takes batches of ``(id, config)`` pairs (the runs
of a batch share a prepared plant, so a batch goes to one worker) and
yields an :class:`~scenarios.sweep_store.Outcome` per run as batches finish,
in any order.  A run's own failure arrives as a failed outcome; a lost worker
is the executor's business:

- :class:`InProcess`: one after the other in this process (for debugging:
  breakpoints and tracebacks work).
- :class:`ProcessPool`: a local ``ProcessPoolExecutor``.  If a worker process
  dies (killed, out of memory), the pool is rebuilt and the runs still in
  flight are submitted again, up to ``max_restarts`` times.
- :class:`DaskExecutor`: ``dask.distributed`` (an optional extra, imported only
  here): a scheduler address for a real cluster, or a ``LocalCluster``.  Dask
  reschedules the tasks of a worker that dies; a task that keeps killing
  workers comes back as a failed outcome (``KilledWorker``).
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Iterable, Iterator, Protocol

from scenarios.sweep_store import Outcome
from scenarios.sweep_worker import attempt_batch


class ExecutorError(RuntimeError):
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


class ProcessPool:
    name = "process pool"

    def __init__(self, out: str, workers: int = 2, max_restarts: int = 3):
        self.out, self.workers, self.max_restarts = str(out), workers, max_restarts
        self.restarts = 0
        self._pool: ProcessPoolExecutor | None = None

    def run(self, batches):
        todo = dict(enumerate(batches))
        while todo:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
            futures = {self._pool.submit(attempt_batch, b, self.out): k for k, b in todo.items()}
            broken, clean = False, False
            try:
                while futures:
                    finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for f in finished:
                        k = futures.pop(f)
                        try:
                            outcomes = f.result()
                        except BrokenProcessPool:
                            broken = True  # resubmitted; its runs that finished are read back from disk
                            continue
                        todo.pop(k, None)
                        yield from outcomes
                    if broken:
                        break
                clean = not broken
            finally:
                # after Ctrl-C or a lost worker, do not wait for the runs still going
                self._pool.shutdown(wait=clean, cancel_futures=True)
                self._pool = None
            if broken:
                self.restarts += 1
                if self.restarts > self.max_restarts:
                    left = sum(map(len, todo.values()))
                    raise ExecutorError(f"a pool worker died {self.restarts} times; {left} runs not done (finished "
                                        "ones are stored: run the sweep again to resume)")

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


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
        from dask.distributed import as_completed

        futures = {}
        for b in batches:
            # the key names the batch by its first run (unique), so Dask never merges two batches
            futures[self.client.submit(attempt_batch, b, self.out, key=f"leafnbv-{b[0][0]}-{len(b)}")] = b
        for f in as_completed(list(futures)):
            try:
                outcomes = f.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, a worker that cannot import us, ...
                outcomes = [Outcome(rid, False, None, f"{type(exc).__name__} (executor): {exc}") for rid, _ in futures[f]]
            yield from outcomes

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(name: str, out, workers: int = 2, scheduler: str | None = None) -> Executor:
    if scheduler and name not in ("dask", "auto"):
        raise ExecutorError(f"--scheduler needs the dask executor, not {name!r}")
    if name == "auto":
        name = "dask" if scheduler else ("process" if workers > 1 else "inprocess")
    if name == "inprocess":
        return InProcess(out)
    if name == "process":
        return ProcessPool(out, workers)
    if name == "dask":
        return DaskExecutor(out, scheduler, workers)
    raise ExecutorError(f"unknown executor {name!r} (use inprocess, process or dask)")
