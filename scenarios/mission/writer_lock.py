"""One writer per mission folder: a second ``leafnbv run`` into a folder in use is refused before any work.

The lock is ``fcntl.flock`` on ``mission.lock`` in the folder.  The kernel
drops it with its holder (a run killed with -9 leaves no stale lock); a flock
belongs to the open file, so it also excludes a second mission of the same
process.  The file holds the holder's pid for the message and stays behind
empty (removing it would let a third run lock a file the second still
waits on).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

from leafnbv.errors import LeafnbvError

LOCK_NAME = "mission.lock"


class FolderBusyError(LeafnbvError):
    """Another run is writing into the output folder."""


@contextlib.contextmanager
def mission_folder(out: Path) -> Iterator[Path]:
    """Create ``out`` and hold its writer lock while the block runs; :class:`FolderBusyError` if another
    process (or another mission of this one) holds it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield out
        return
    with open(out / LOCK_NAME, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            raise FolderBusyError(f"{out}: another run is writing into this folder (pid {holder}); wait for it "
                                  "or give this one another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        try:
            yield out
        finally:
            fh.seek(0)
            fh.truncate()  # a finished run leaves no pid behind
            fh.flush()
            fcntl.flock(fh, fcntl.LOCK_UN)
