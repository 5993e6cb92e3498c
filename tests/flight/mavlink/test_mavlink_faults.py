"""Fault injection (flight/mavlink/faults.py): which packets a seeded loss hits does not depend on the other
traffic sent between them (the companion's HEARTBEATs and keep-alives run on the wall clock)."""

import os

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from leafnbv.flight.mavlink.faults import Faults, add_faults, packet_identity  # noqa: E402

mav = mavutil.mavlink


class Wire:
    """A connection whose ``write`` keeps what reached the wire, with pymavlink's encoder writing into it."""

    def __init__(self):
        self.out: list[bytes] = []
        self.mav = mav.MAVLink(self, srcSystem=1, srcComponent=191)

    def write(self, buf):
        self.out.append(bytes(buf))


def _sample(w: Wire, t_ms: int) -> None:
    """A streamed setpoint stamped ``t_ms`` (as CompanionLink sends them)."""
    x = 0.001 * t_ms
    w.mav.set_position_target_local_ned_send(t_ms, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0, x, 0.5, -0.2, 0.3, 0, 0, 0, 0, 0,
                                             0.0, 0.0)


def _delivered_stamps(w: Wire) -> list[int]:
    m = mav.MAVLink(None)
    got = []
    for buf in w.out:
        msg = m.parse_char(buf)
        if msg is not None and msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            got.append(int(msg.time_boot_ms))
    return got


def _stream(seed: int, extra_at=frozenset(), burst_at=None, faults=Faults(loss=0.1)) -> tuple[list[int], dict]:
    """400 samples every 20 ms through a lossy wire; a HEARTBEAT before the samples in ``extra_at`` and
    ``burst_at``: (index, n) n keep-alive HEARTBEATs there (a stall on the wall clock)."""
    w = Wire()
    count = add_faults(w, faults, np.random.default_rng([seed, 4]))
    for k in range(400):
        if k in extra_at:
            w.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
        if burst_at is not None and k == burst_at[0]:
            for _ in range(burst_at[1]):
                w.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                     mav.MAV_STATE_ACTIVE)
        _sample(w, 1000 + 20 * k)
    return _delivered_stamps(w), count


def test_the_samples_a_seeded_loss_drops_do_not_depend_on_the_traffic_between_them():
    # regression: one generator drew every packet's fate in turn, so a HEARTBEAT more or less (the keeper's wall
    # clock under load) moved the loss onto other setpoints; the served vehicle then flew another reference and
    # the companion's mission differed (test_companion's ArduCopter equivalence failed under load)
    quiet, n_quiet = _stream(7)
    busy, n_busy = _stream(7, extra_at=frozenset(range(3, 400, 50)), burst_at=(120, 11))
    assert 25 <= 400 - len(quiet) <= 60  # about 10 % of the samples lost
    assert n_busy["sent"] == n_quiet["sent"] + 8 + 11
    assert busy == quiet  # the same samples arrive, although every one's sequence byte differs
    assert _stream(8)[0] != quiet  # another seed loses others


def test_a_re_sent_packet_draws_a_fate_of_its_own():
    w = Wire()
    count = add_faults(w, Faults(loss=0.5), np.random.default_rng([0, 4]))
    for _ in range(60):  # the same COMMAND_LONG re-sent: a retry must be able to get through
        w.mav.command_long_send(1, 100, mav.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 0, 1, 3, 0, 0, 0)
    assert 15 <= count["dropped"] <= 45 and len(w.out) == 60 - count["dropped"]


def test_packet_identity_ignores_the_sequence_byte_and_checksum_only():
    w = Wire()
    for _ in range(2):
        _sample(w, 1000)
    _sample(w, 1020)
    a, b, c = w.out
    assert a != b and a[4] != b[4]  # the sequence byte (and so the checksum) differ
    assert packet_identity(a) == packet_identity(b) != packet_identity(c)
    assert packet_identity(b"\x01\x02garbage") == b"\x01\x02garbage"
