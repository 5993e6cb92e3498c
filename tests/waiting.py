"""Waiting in tests for an event, never for a fixed time.

:func:`wait_until` polls a condition and returns as soon as it holds; its ``timeout`` only ends a hang
(it fails the test naming what never happened), so a loaded machine makes a test slower, not red.
Importable from every test: pytest puts the folder of ``tests/conftest.py`` on ``sys.path``
(its default "prepend" import mode, the tests folders being no packages).
"""

from __future__ import annotations

import time
from typing import Callable


def wait_until(cond: Callable[[], object], timeout: float = 30.0, what: str = "condition", poll: float = 0.02,
               detail: Callable[[], str] = lambda: ""):
    """The first truthy ``cond()`` (a bool, or an object such as a message; not an array), polled every ``poll`` s (``cond`` may itself block, e.g. on a socket);
    AssertionError("``what`` not within ``timeout`` s``detail()``") if none comes in ``timeout`` s."""
    end = time.monotonic() + timeout
    while True:
        got = cond()
        if got:
            return got
        if time.monotonic() > end:
            raise AssertionError(f"{what} not within {timeout:g} s{detail()}")
        time.sleep(poll)
