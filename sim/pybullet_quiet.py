"""pybullet without its "pybullet build time: ..." banner.

pybullet's C module prints that line to standard error on its first ``connect``, where it breaks the
progress bar that tqdm draws on the same stream.  :func:`connect` makes that call with file descriptor 2
pointed at ``/dev/null`` (C's stdio flushed before it is restored), so the line goes nowhere; pybullet's
errors on later calls still reach the terminal.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to flush (not seen on Linux or macOS)
        pass


@contextlib.contextmanager
def _c_stderr_silenced():
    """File descriptor 2 to /dev/null while the block runs (Python's own ``sys.stderr`` flushed first)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no real descriptor 2: nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
        _flush_c_stdio()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def connect(mode_name: str = "DIRECT"):
    """``(pybullet module, client id)`` of a new client in ``mode_name`` ("DIRECT" or "GUI"), quietly."""
    with _c_stderr_silenced():
        import pybullet as pb

        client = pb.connect(getattr(pb, mode_name))
    return pb, client
