"""How many processors this process may run on (its CPU affinity where the platform has one)."""

from __future__ import annotations

import os


def available_cpus() -> int:
    """Processors this process may run on: its affinity mask where the platform has one, else the machine's."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
