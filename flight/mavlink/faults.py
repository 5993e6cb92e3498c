"""Fault injection on a pymavlink connection's outgoing packets: loss, duplication, reordering, garbage.

Used by tests and ``--loss`` to show the link protocol survives a bad radio.

Seeded, and the same whatever else is sent: each packet's fate is drawn from
a generator of its own, keyed by the seed, by what the packet says (its
system, component, message id and payload; not MAVLink's sequence byte or the
checksum that covers it) and by how many identical packets were sent before
it.  A sender's other traffic (HEARTBEATs and keep-alive setpoints on the wall
clock, a command re-sent after a timeout) therefore never moves the loss onto
other packets: a streamed setpoint is lost or delivered alike on a loaded and
an idle machine.  Re-sending the same packet draws a fresh fate.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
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


def packet_identity(buf: bytes) -> bytes:
    """What a MAVLink 1 or 2 packet says: system, component, message id and payload, without the sequence byte,
    the checksum and the signature (they change with the traffic sent before it).  Other bytes: all of them."""
    b = bytes(buf)
    if len(b) >= 12 and b[0] == 0xFD:  # v2: magic, len, incompat, compat, seq, sys, comp, msgid (3), payload
        return b[5:10] + b[10:10 + b[1]]
    if len(b) >= 8 and b[0] == 0xFE:  # v1: magic, len, seq, sys, comp, msgid, payload
        return b[3:6] + b[6:6 + b[1]]
    return b


REMEMBERED = 65536
"""Distinct packets whose copies are counted (the least recently sent forgotten first): bounds the memory of a
long run; only a packet repeated after this many others would draw its first copy's fate again."""


def add_faults(conn, faults: Faults, rng: np.random.Generator) -> dict:
    """Wrap ``conn.write``; returns counters of what was done (dropped, duplicated, reordered, garbage).
    ``rng`` (derived from the scenario's seed) gives the key every packet's own fate is drawn with."""
    write = conn.write
    key = rng.bytes(32)
    sent_before: OrderedDict[bytes, int] = OrderedDict()
    held: list[bytes] = []
    count = {"sent": 0, "dropped": 0, "duplicated": 0, "reordered": 0, "garbage": 0}

    def fate(buf) -> np.random.Generator:
        ident = hashlib.blake2b(packet_identity(buf), digest_size=16).digest()
        n = sent_before.pop(ident, 0)
        sent_before[ident] = n + 1
        if len(sent_before) > REMEMBERED:
            sent_before.popitem(last=False)
        digest = hashlib.blake2b(ident + n.to_bytes(8, "little"), key=key, digest_size=16).digest()
        return np.random.default_rng(np.frombuffer(digest, dtype=np.uint32))

    def faulty(buf):
        count["sent"] += 1
        r = fate(buf)
        if r.random() < faults.garbage:
            count["garbage"] += 1
            write(bytes(r.integers(0, 256, int(r.integers(3, 40)), dtype=np.uint8)))
        if r.random() < faults.loss:
            count["dropped"] += 1
            return
        if r.random() < faults.reorder and not held:
            count["reordered"] += 1
            held.append(bytes(buf))
            return
        write(buf)
        if r.random() < faults.duplicate:
            count["duplicated"] += 1
            write(buf)
        while held:
            write(held.pop())

    conn.write = faulty
    return count
