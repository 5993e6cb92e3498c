"""The vehicle side of the MAVLink mission protocol: upload, download, clear; one transfer at a time.

As the mission protocol document (mavlink.io, services/mission) has it:

* every reply goes to the system and component that sent the request;
* a vehicle receiving an upload requests each item in order (an item out of
  order is dropped and the expected one asked for again), re-requests after
  250 ms without an answer, and after 5 retries cancels the upload with
  MISSION_ACK ``MAV_MISSION_OPERATION_CANCELLED``;
* the new mission replaces the old only when its last item is accepted; an
  error (MISSION_ACK with a MAV_MISSION_RESULT) cancels the upload and leaves
  the old mission in place;
* MISSION_REQUEST (not _INT) is answered with MISSION_ITEM_INT;
* a download returns the items as they were uploaded (the current item is
  reported by MISSION_CURRENT), so that it compares equal to the upload;
* a transfer that is in progress with one partner makes every other partner's
  MISSION_COUNT / MISSION_REQUEST_LIST / MISSION_CLEAR_ALL get
  ``MAV_MISSION_DENIED`` until it ends or times out (1.5 s x 5 retries idle).

Geofence downloads (``mission_type`` FENCE) return the vehicle's fence;
fence and rally uploads are refused as unsupported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from leafnbv.flight.mavlink.items import (GLOBAL_FRAMES, FRAME_LOCAL_NED, MISSION_ACCEPTED, MISSION_DENIED,
                                          MISSION_INVALID_SEQUENCE, MISSION_NO_SPACE, MISSION_OPERATION_CANCELLED,
                                          MISSION_UNSUPPORTED)
from leafnbv.flight.mavlink.mission import MissionItem

TYPE_MISSION, TYPE_FENCE, TYPE_RALLY, TYPE_ALL = 0, 1, 2, 255
SEVERITY_ERROR, SEVERITY_WARNING, SEVERITY_NOTICE, SEVERITY_INFO = 3, 4, 5, 6


@dataclass(frozen=True)
class TransferTimeouts:
    """The protocol document's recommended values."""

    default: float = 1.5
    """Seconds before resending a request (1500 ms)."""
    item: float = 0.25
    """Seconds before re-requesting a mission item (250 ms)."""
    retries: int = 5


def item_from_message(m) -> MissionItem:
    """A MISSION_ITEM_INT, or a (deprecated, float) MISSION_ITEM scaled into MISSION_ITEM_INT units."""
    x, y = m.x, m.y
    if m.get_type() == "MISSION_ITEM":  # floats: NaN means "unused" / "here", read as 0
        s = 1e7 if m.frame in GLOBAL_FRAMES else 1e4 if m.frame == FRAME_LOCAL_NED else 1.0
        x, y = (round(float(c) * s) if math.isfinite(c) and abs(c * s) < 2**31 else 0 for c in (x, y))
    return MissionItem(int(m.seq), int(m.frame), int(m.command), float(m.param1), float(m.param2), float(m.param3),
                       float(m.param4), int(x), int(y), float(m.z), int(m.current), int(m.autocontinue))


class MissionServer:
    """Serves the mission protocol on a pymavlink ``mav`` (its srcSystem/srcComponent are ours).

    ``check(items_so_far, item) -> (MAV_MISSION_RESULT, text) | None`` vets each uploaded item;
    ``statustext(severity, text)`` tells the ground station why something failed;
    ``on_mission(items)`` is called when an upload completes or the mission is cleared;
    ``fence_items()`` is what a geofence download returns.
    """

    def __init__(self, mav, check, statustext, on_mission, fence_items=lambda: [], clock=time.monotonic,
                 timeouts: TransferTimeouts = TransferTimeouts(), max_items: int = 1000, can_clear=lambda: None):
        self.mav, self.check, self.statustext, self.on_mission = mav, check, statustext, on_mission
        self.fence_items, self.clock, self.t, self.max_items = fence_items, clock, timeouts, max_items
        self.can_clear = can_clear
        self.mission: list[MissionItem] = []
        self._up: dict | None = None  # partner, n, items, last, tries
        self._down: dict | None = None  # partner, type, items, last
        self._done: tuple | None = None  # (partner, n) of the last upload accepted, to repeat a lost ACK
        self.uploads_accepted = 0

    # ------------------------------------------------------------------ sending
    def _ack(self, partner, result, mission_type=TYPE_MISSION):
        self.mav.mission_ack_send(partner[0], partner[1], result, mission_type)

    def _request(self, partner, seq):
        self.mav.mission_request_int_send(partner[0], partner[1], seq, TYPE_MISSION)

    def _busy_with(self, partner) -> tuple | None:
        """The other partner a transfer is in progress with, if any (expired transfers end here)."""
        self.tick()
        if self._down is not None and self.clock() - self._down["last"] > self.t.default * self.t.retries:
            self._down = None
        for tr in (self._up, self._down):
            if tr is not None and tr["partner"] != partner:
                return tr["partner"]
        return None

    def _cancel_upload(self, why: str):
        up = self._up
        self._up = None
        self._ack(up["partner"], MISSION_OPERATION_CANCELLED)
        self.statustext(SEVERITY_WARNING, f"mission upload {why} at item {len(up['items'])} of {up['n']}")

    # ----------------------------------------------------------------- receiving
    def handle(self, m) -> bool:
        """Handle a mission-protocol message (already known to be addressed to us); False if it is none."""
        t = m.get_type()
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = int(getattr(m, "mission_type", TYPE_MISSION))
        if t == "MISSION_COUNT":
            self._count(partner, int(m.count), mtype)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(partner, m, mtype)
        elif t == "MISSION_REQUEST_LIST":
            self._request_list(partner, mtype)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._send_item(partner, int(m.seq), mtype)
        elif t == "MISSION_ACK":
            if self._down is not None and self._down["partner"] == partner:
                self._down = None  # download finished (or the ground station gave up)
        elif t == "MISSION_CLEAR_ALL":
            self._clear(partner, mtype)
        else:
            return False
        return True

    def _count(self, partner, n: int, mtype: int):
        if mtype != TYPE_MISSION:
            self._ack(partner, MISSION_UNSUPPORTED, mtype)
            self.statustext(SEVERITY_WARNING, f"{'fence' if mtype == TYPE_FENCE else 'rally'} upload unsupported")
            return
        other = self._busy_with(partner)
        if other is not None:
            self._ack(partner, MISSION_DENIED)
            self.statustext(SEVERITY_WARNING, f"mission transfer with {other[0]}/{other[1]} in progress")
            return
        self._down = None
        if n == 0:
            self._up = None
            self._apply(partner, [])
            return
        if n > self.max_items:
            self._up = None
            self._ack(partner, MISSION_NO_SPACE)
            self.statustext(SEVERITY_ERROR, f"mission of {n} items: room for {self.max_items}")
            return
        self._up = {"partner": partner, "n": n, "items": [], "last": self.clock(), "tries": 0}
        self._done = None
        self._request(partner, 0)

    def _item(self, partner, m, mtype: int):
        up = self._up
        if up is None or up["partner"] != partner:
            done = self._done
            if up is None and done is not None and done[0] == partner and int(m.seq) == done[1] - 1:
                self._ack(partner, MISSION_ACCEPTED)  # our ACK was lost: the last item came again
            return
        if mtype != TYPE_MISSION:
            return
        seq = int(m.seq)
        if seq < len(up["items"]):  # a repeat of one we hold (a duplicating link): our request for the next is
            return  # out already, and the re-request timer covers its loss; answering each repeat with another
            # request made the ground send the item again, so every duplicate started an echo that never ended
        if seq != len(up["items"]):  # out of order: ask again for the one we need
            up["last"] = self.clock()
            self._request(partner, len(up["items"]))
            return
        it = item_from_message(m)
        bad = self.check(up["items"], it)
        if bad is not None:
            self._up = None
            self._ack(partner, bad[0])
            self.statustext(SEVERITY_ERROR, bad[1])
            return
        up["items"].append(it)
        up["last"], up["tries"] = self.clock(), 0
        if len(up["items"]) == up["n"]:
            self._up = None
            self._apply(partner, up["items"])
        else:
            self._request(partner, len(up["items"]))

    def _apply(self, partner, items):
        self.mission = list(items)
        self._done = (partner, len(items))
        self.uploads_accepted += 1
        self.on_mission(self.mission)
        self._ack(partner, MISSION_ACCEPTED)

    def _request_list(self, partner, mtype: int):
        other = self._busy_with(partner)
        if other is not None:
            self._ack(partner, MISSION_DENIED, mtype)
            return
        items = self.mission if mtype == TYPE_MISSION else self.fence_items() if mtype == TYPE_FENCE else []
        self._down = {"partner": partner, "type": mtype, "last": self.clock()} if items else None
        self.mav.mission_count_send(partner[0], partner[1], len(items), mtype)

    def _send_item(self, partner, seq: int, mtype: int):
        if self._up is not None:
            self._ack(partner, MISSION_DENIED, mtype)
            return
        items = self.mission if mtype == TYPE_MISSION else self.fence_items() if mtype == TYPE_FENCE else []
        if not 0 <= seq < len(items):
            self._ack(partner, MISSION_INVALID_SEQUENCE, mtype)
            return
        if self._down is not None and self._down["partner"] == partner:
            self._down["last"] = self.clock()
        it = items[seq]  # as uploaded, ``current`` flag included, so that a download equals its upload
        self.mav.mission_item_int_send(partner[0], partner[1], it.seq, it.frame, it.command, it.current, it.autocontinue,
                                       it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mtype)

    def _clear(self, partner, mtype: int):
        if mtype not in (TYPE_MISSION, TYPE_ALL):
            self._ack(partner, MISSION_ACCEPTED, mtype)  # nothing of that type is stored
            return
        other = self._busy_with(partner)
        refusal = self.can_clear()
        if other is not None or refusal is not None:
            self._ack(partner, MISSION_DENIED, mtype)
            self.statustext(SEVERITY_WARNING, refusal or f"mission transfer with {other[0]}/{other[1]} in progress")
            return
        self._up = self._down = None
        self.mission = []
        self._done = None
        self.on_mission(self.mission)
        self._ack(partner, MISSION_ACCEPTED, mtype)

    # ------------------------------------------------------------------ timers
    def tick(self) -> None:
        """Re-request a missing upload item after its timeout; cancel after the retries."""
        up = self._up
        if up is None or self.clock() - up["last"] < self.t.item:
            return
        if up["tries"] >= self.t.retries:
            self._cancel_upload("timed out")
            return
        up["tries"] += 1
        up["last"] = self.clock()
        self._request(up["partner"], len(up["items"]))

    @property
    def busy(self) -> bool:
        return self._up is not None or self._down is not None
