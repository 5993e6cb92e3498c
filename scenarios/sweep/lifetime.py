"""Worker processes that die with the process driving them.

A pool worker whose driver is killed (``kill -9``, an out-of-memory kill)
must not live on: it would go on computing runs nobody records, and hang
once its batch is done.  :func:`die_with` arranges, in the worker, that it
ends as soon as the driver is gone: on Linux the kernel sends it SIGKILL when
its parent dies (``prctl(PR_SET_PDEATHSIG)``); everywhere a daemon thread
also checks once a second that the driver still exists and ends the worker
if not (this covers a driver that died before the worker had set up).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _set_parent_death_signal() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return False


def alive(pid: int) -> bool:
    """True if process ``pid`` exists (on this machine)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process of that pid
        return True
    return True


def die_with(driver_pid: int, poll_s: float = 1.0) -> None:
    """Make this process end when process ``driver_pid`` (its driver) is gone."""
    if os.getppid() == driver_pid:
        _set_parent_death_signal()
    if not alive(driver_pid):
        os._exit(1)

    def watch():
        while alive(driver_pid):
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="leafnbv-driver-watch", daemon=True).start()


def pool_worker_init(driver_pid: int) -> None:
    """Initializer of sweep pool workers: leave Ctrl-C to the driver (which stops them) and die with it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with(driver_pid)
