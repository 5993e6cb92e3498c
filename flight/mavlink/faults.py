"""Fault injection on a pymavlink connection's outgoing packets: loss, duplication, reordering, garbage.

Used by tests and ``--loss`` to show the link protocol survives a bad radio.
Seeded: the same faults for the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Faults:
    loss: float = 0.0
    """Probability a packet is dropped."""
    duplicate: float = 0.0
    """Probability a packet is sent twice."""
    reorder: float = 0.0
    """Probability a packet is held back and sent after the next one."""
    garbage: float = 0.0
    """Probability random bytes are sent before a packet."""

    @property
    def any(self) -> bool:
        return any(x > 0 for x in (self.loss, self.duplicate, self.reorder, self.garbage))


def add_faults(conn, faults: Faults, rng: np.random.Generator) -> dict:
    """Wrap ``conn.write``; returns counters of what was done (dropped, duplicated, reordered, garbage)."""
    write = conn.write
    held: list[bytes] = []
    count = {"sent": 0, "dropped": 0, "duplicated": 0, "reordered": 0, "garbage": 0}

    def faulty(buf):
        count["sent"] += 1
        if rng.random() < faults.garbage:
            count["garbage"] += 1
            write(bytes(rng.integers(0, 256, int(rng.integers(3, 40)), dtype=np.uint8)))
        if rng.random() < faults.loss:
            count["dropped"] += 1
            return
        if rng.random() < faults.reorder and not held:
            count["reordered"] += 1
            held.append(bytes(buf))
            return
        write(buf)
        if rng.random() < faults.duplicate:
            count["duplicated"] += 1
            write(buf)
        while held:
            write(held.pop())

    conn.write = faulty
    return count
