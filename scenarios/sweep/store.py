"""The results store of a sweep: one SQLite row per run, beside each run's folder.

Only the process driving the sweep writes the database, one transaction per
finished run (WAL journal, full sync), so killing it at any moment leaves
every recorded run intact; ``sweep status`` may read while a sweep runs.
A run's worker also writes ``runs/<id>/result.json`` (atomically) before it
reports back, so a result that finished while the driver was being killed is
picked up by :meth:`ResultStore.adopt_finished` on the next start instead of
being computed again.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import time
from contextlib import closing, contextmanager
from dataclasses import dataclass
from pathlib import Path

from leafnbv.errors import LeafnbvError

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    axes TEXT NOT NULL,
    config TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    result TEXT,
    error TEXT,
    attempts INTEGER NOT NULL,
    seconds REAL,
    host TEXT,
    finished_at REAL NOT NULL
);
"""


class StoreError(LeafnbvError, RuntimeError):
    """The results store cannot be opened or is not a leafnbv sweep store."""


@dataclass(frozen=True)
class Outcome:
    """What one attempt at a run produced (plain values, so it crosses process and machine boundaries)."""
    id: str
    ok: bool
    result: dict | None = None
    """The run's result row (offline) or mission summary, when ok."""
    error: str | None = None
    """The error and the last lines of its traceback, when not ok."""
    seconds: float = 0.0
    host: str = ""


def run_dir(out: Path, run_id: str) -> Path:
    return Path(out) / "runs" / run_id


def result_file(out: Path, run_id: str) -> Path:
    return run_dir(out, run_id) / "result.json"


def started_file(out: Path, run_id: str) -> Path:
    """Written when a worker starts the run (so a lost worker's runs in flight can be told apart)."""
    return run_dir(out, run_id) / "started"


def finished_outcome(spec_id: str, out: str) -> Outcome | None:
    """The outcome of a run that already finished into its folder, or None."""
    f = result_file(Path(out), spec_id)
    if not f.exists():
        return None
    try:
        r = json.loads(f.read_text())
    except (OSError, ValueError):
        return None  # damaged: the run is simply done again
    if r.get("id") != spec_id:
        return None
    return Outcome(spec_id, True, r["result"], None, r.get("seconds", 0.0), r.get("host", ""))


class ResultStore:
    """``<out>/sweep.sqlite``.  Holds only its path: every call opens its own connection."""

    def __init__(self, out: Path, create: bool = True):
        """``create=False`` opens an existing store to read (``sweep status``, ``report``), also in a folder
        this process may not write to."""
        self.out = Path(out)
        self.path = self.out / "sweep.sqlite"
        self.readonly = not create
        if self.readonly:
            if not self.path.exists():
                raise StoreError(f"{self.path}: no sweep store here (is --out right? a sweep creates it when it starts)")
            try:
                with closing(self._connect()) as db:
                    db.execute("SELECT id, status FROM runs LIMIT 1").fetchall()
            except sqlite3.DatabaseError as exc:
                raise StoreError(f"{self.path}: not a leafnbv sweep store ({exc})") from None
            return
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"{self.out}: cannot create the sweep folder ({exc.strerror or exc})") from None
        try:
            with closing(self._connect()) as db, db:
                db.execute("PRAGMA journal_mode=WAL")
                db.executescript(SCHEMA)
        except sqlite3.OperationalError as exc:
            raise StoreError(f"{self.path}: cannot write the sweep store ({exc}); is the folder read-only or the "
                             "disk full?") from None
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: not a usable sweep store ({exc}); move it away to start afresh") from None

    def _connect(self) -> sqlite3.Connection:
        if self.readonly:
            # a WAL database is read with its -shm file; where the folder cannot be written, read it as immutable
            immutable = "" if os.access(self.out, os.W_OK) else "&immutable=1"
            return sqlite3.connect(f"file:{self.path}?mode=ro{immutable}", uri=True, timeout=30.0, isolation_level=None)
        db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)  # transactions are explicit
        db.execute("PRAGMA synchronous=FULL")
        return db

    # ------------------------------------------------------------- writing
    def record(self, spec, outcome: Outcome) -> None:
        """One finished attempt.  A success replaces any earlier failure; a failure never replaces a success."""
        try:
            self._record(spec, outcome)
        except sqlite3.OperationalError as exc:  # "disk I/O error", "database or disk is full", read-only
            raise StoreError(f"{self.path}: cannot record run {spec.id} ({exc}); is the disk full or the folder "
                             "read-only? Finished runs are kept: free space and run the same command again") from None

    def _record(self, spec, outcome: Outcome) -> None:
        with closing(self._connect()) as db, db:
            db.execute("BEGIN IMMEDIATE")  # read and write in one transaction, even with another reader/writer
            prev = db.execute("SELECT status, attempts FROM runs WHERE id = ?", (spec.id,)).fetchone()
            if prev is not None and prev[0] == "done":
                return  # a duplicate (a rescheduled task that finished twice): keep the first
            attempts = (prev[1] if prev else 0) + 1
            db.execute(
                "INSERT OR REPLACE INTO runs (id, kind, axes, config, status, result, error, attempts, seconds, host, "
                "finished_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (spec.id, spec.kind, json.dumps(spec.axes), json.dumps(spec.config), "done" if outcome.ok else "failed",
                 json.dumps(outcome.result) if outcome.ok else None, None if outcome.ok else outcome.error, attempts,
                 outcome.seconds, outcome.host or socket.gethostname(), time.time()))

    def adopt_finished(self, specs) -> int:
        """Record runs whose folder holds a finished result.json but which have no 'done' row; how many."""
        done = self.done_ids()
        n = 0
        for spec in specs:
            if spec.id in done:
                continue
            o = finished_outcome(spec.id, str(self.out))
            if o is not None:
                self.record(spec, o)
                n += 1
        return n

    # ------------------------------------------------------------- reading
    def _ids(self, status: str) -> set[str]:
        with closing(self._connect()) as db:
            return {r[0] for r in db.execute("SELECT id FROM runs WHERE status = ?", (status,))}

    def done_ids(self) -> set[str]:
        return self._ids("done")

    def failed_ids(self) -> set[str]:
        return self._ids("failed")

    def rows(self, ids=None, status: str | None = None) -> list[dict]:
        """Rows as dicts (axes, config and result decoded), in id order; only ``ids`` if given."""
        q = "SELECT id, kind, axes, config, status, result, error, attempts, seconds, host, finished_at FROM runs"
        if status:
            q += " WHERE status = ?"
        q += " ORDER BY id"
        with closing(self._connect()) as db:
            raw = db.execute(q, (status,) if status else ()).fetchall()
        want = None if ids is None else set(ids)
        out = []
        for (rid, kind, axes, config, st, result, error, attempts, seconds, host, finished) in raw:
            if want is not None and rid not in want:
                continue
            out.append({"id": rid, "kind": kind, "axes": json.loads(axes), "config": json.loads(config), "status": st,
                        "result": json.loads(result) if result else None, "error": error, "attempts": attempts,
                        "seconds": seconds, "host": host, "finished_at": finished})
        return out


@contextmanager
def driver_lock(out: Path):
    """Held by the one process driving a sweep into ``out``; a second driver gets a clear error.

    A POSIX record lock (``lockf``), not ``flock``: it belongs to the driver's process alone, so pool
    workers forked from it do not inherit it, and the kernel drops it the moment the driver dies, even
    killed with -9.  A lock file naming a driver that is gone is taken over with a one-line notice.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    import sys

    from leafnbv.scenarios.sweep.lifetime import alive

    path = Path(out) / "sweep.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    key = str(path.resolve())
    if key in _HELD:  # a record lock does not exclude its own process, and closing the file here would drop it
        raise StoreError(f"{out}: another sweep is running into this folder (pid {os.getpid()}, this process)")
    with open(path, "a+") as fh:
        try:
            fcntl.lockf(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            raise StoreError(f"{out}: another sweep is running into this folder (pid {fh.read().strip() or '?'}); "
                             "wait for it or stop it (its finished runs are kept)") from None
        fh.seek(0)
        before = fh.read().strip()
        if before.isdigit() and int(before) != os.getpid() and alive(int(before)) is False:
            print(f"note: the sweep that held {path} (pid {before}) is gone; taking over", file=sys.stderr)
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        _HELD.add(key)
        try:
            yield
        finally:
            _HELD.discard(key)
            fh.seek(0)
            fh.truncate()  # a clean stop leaves no pid behind
            fh.flush()
            fcntl.lockf(fh, fcntl.LOCK_UN)


_HELD: set[str] = set()
"""Lock files this process holds."""
