"""pybullet without its "pybullet build time: ..." banner.

pybullet's C module prints that line to standard error when it is imported, where it breaks the progress
bar that tqdm draws on the same stream.  :func:`pybullet` imports it once with file descriptor 2 pointed at
``/dev/null`` (C's stdio flushed before it is restored), so the line goes nowhere; everything pybullet
prints later (its warnings and errors) still reaches the terminal.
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


def pybullet():
    """The ``pybullet`` module, imported quietly the first time."""
    if "pybullet" not in sys.modules:
        with _c_stderr_silenced():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]
