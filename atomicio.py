"""Atomic file writes: a reader never sees a half-written file.

Write to a temporary file in the target's folder, then ``os.replace`` it onto
the target (atomic on POSIX within one file system).  If the writer raises, the
temporary file is removed and the previous target, if any, is untouched.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from leafnbv.errors import LeafnbvError


def _umask() -> int:
    old = os.umask(0)
    os.umask(old)
    return old


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    An OS error while writing (a full disk, a read-only folder) comes out naming ``path`` where it named
    no file or the temporary one (the user never asked for ``.NAME.<random>.part``), so the command line
    says which of the user's files could not be written.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=PART + target.suffix, dir=target.parent)
    except OSError as exc:
        raise _naming(exc, target) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp_path, target)
    except OSError as exc:
        raise _naming(exc, target, tmp_path) from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


PART = ".part"
"""Marks temporary files: ``.NAME.<random>.part.EXT`` beside the file being written."""


def _naming(exc: OSError, target: Path, tmp: Path | None = None) -> OSError:
    """``exc`` naming ``target`` in place of no file or of the temporary file ``tmp`` (a rename's two names
    become the target alone)."""
    names = {str(tmp)} if tmp is not None else set()
    if exc.filename is not None and str(exc.filename) not in names:
        return exc
    return OSError(exc.errno, exc.strerror or str(exc), str(target))


def remove_stray_parts(folder: str | os.PathLike) -> int:
    """Remove temporary files a killed writer left in ``folder`` (not below it); how many."""
    n = 0
    for p in Path(folder).glob(f".*{PART}*"):
        if p.is_file():
            p.unlink(missing_ok=True)
            n += 1
    return n


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json_atomic(path: str | os.PathLike, obj) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_csv_atomic(path: str | os.PathLike, rows: list[dict], fieldnames=None) -> None:
    """Write ``rows`` as CSV with a header to ``path`` atomically.  Columns are ``fieldnames`` (keys
    not in it are left out) or the first row's keys; no rows and no ``fieldnames`` give an empty file."""
    buf = io.StringIO()
    names = list(fieldnames) if fieldnames is not None else (list(rows[0]) if rows else None)
    if names is not None:
        w = csv.DictWriter(buf, fieldnames=names, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    write_text_atomic(path, buf.getvalue())


class NotWritableError(LeafnbvError, OSError):
    """An output path that cannot be written: said before any work is done."""


def check_writable(path: str | os.PathLike, what: str = "output", folder: bool = False) -> None:
    """Raise :class:`NotWritableError` unless a file can be created at ``path`` (``folder``: inside it).

    Nothing is left behind: missing folders are not made; a file is created and removed in the nearest
    folder that exists.  Permission bits are not asked (root ignores them, a read-only mount does not):
    the test is a real write.  ``what`` names the option in the message (``--rrd``, ``--out``).
    """
    p = Path(path)
    if folder and p.exists() and not p.is_dir():
        raise NotWritableError(f"{what} {p}: is a file, not a folder")
    if not folder and p.is_dir():
        raise NotWritableError(f"{what} {p}: is a folder; give a file name")
    base = p if folder else p.parent
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise NotWritableError(f"{what} {p}: {base} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".leafnbv-write-check.", suffix=PART, dir=base)
    except OSError as exc:
        raise NotWritableError(f"{what} {p}: cannot write into {base} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
