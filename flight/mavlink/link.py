"""The ground side of a MAVLink 2 link: mission upload/download/clear, commands, setpoints, tlog.

Every exchange has a timeout and retries; a vehicle that stops answering
raises :class:`MavlinkTimeout` naming the exchange and what was last heard,
and a failed upload leaves the vehicle's previous mission in place (the
protocol only replaces it on the final MISSION_ACK).  pymavlink does not log
UDP traffic, so :class:`Tlog` records both directions itself: each record is
an 8-byte big-endian microsecond timestamp and the raw packet, which
``mavutil.mavlink_connection(path)`` reads back.
"""

from __future__ import annotations

import socket
import struct
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from leafnbv.errors import LeafnbvError
from leafnbv.flight.mavlink.mission import MissionItem
from leafnbv.flight.mavlink.modes import ARDUPILOT, Behaviour, Flavour, flavour_of

mav = mavutil.mavlink
GCS_SYSTEM, GCS_COMPONENT = 255, 190
COPTER_MODES = {m.name: m.custom_mode for m in ARDUPILOT.modes}


def mission_result_name(code: int) -> str:
    e = mav.enums["MAV_MISSION_RESULT"].get(int(code))
    return e.name if e is not None else str(code)


def command_result_name(code: int) -> str:
    e = mav.enums["MAV_RESULT"].get(int(code))
    return e.name if e is not None else str(code)


class MavlinkTimeout(LeafnbvError, RuntimeError):
    """An exchange got no (valid) answer within its retries."""


class MavlinkConnectError(LeafnbvError, RuntimeError):
    """The connection string could not be opened (bad address, port in use, no such device)."""


class MavlinkRejected(LeafnbvError, RuntimeError):
    """The vehicle answered with a refusal (MISSION_ACK / COMMAND_ACK not accepted)."""


class Tlog:
    """Writes a telemetry log of both directions: [8-byte big-endian us timestamp][raw packet] per record."""

    def __init__(self, path, clock=time.time):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "wb")
        self._clock = clock

    def record(self, packet: bytes) -> None:
        self._fh.write(struct.pack(">Q", int(self._clock() * 1e6)) + bytes(packet))

    def close(self) -> None:
        self._fh.close()


def attach_tlog(conn, tlog: Tlog) -> None:
    """Record every packet ``conn`` sends and every valid message it receives into ``tlog``."""
    write, recv = conn.write, conn.recv_msg

    def logged_write(buf):
        tlog.record(buf)
        return write(buf)

    def logged_recv():
        m = recv()
        if m is not None and m.get_type() != "BAD_DATA":
            tlog.record(m.get_msgbuf())
        return m

    conn.write = logged_write
    conn.recv_msg = logged_recv


def frame_per_datagram(conn) -> None:
    """Parse each UDP datagram on its own and drop a partial frame left at its end.

    pymavlink parses UDP as one byte stream, so noise that happens to hold a
    start marker and a large length byte swallows the next real packets (up
    to ~280 bytes: a dozen small requests) before its CRC fails.  A sender
    puts whole frames in each datagram, so a frame that does not finish in
    its datagram is noise; dropping it loses nothing real.
    """
    pending: deque = deque()
    recv = conn.recv

    def recv_msg():
        conn.pre_message()
        if not pending:
            data = recv()
            if data:
                if conn.first_byte:
                    conn.auto_mavlink_version(data)
                p = conn.mav
                pending.extend(p.parse_buffer(data) or [])
                p.buf, p.buf_index, p.have_prefix_error = bytearray(), 0, False
                p.expected_length = mav.HEADER_LEN_V1 + 2
        if not pending:
            return None
        m = pending.popleft()
        conn.post_message(m)
        return m

    conn.recv_msg = recv_msg


NETWORK_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
"""The schemes checked here (``SCHEME:HOST:PORT``, IPv4 or a name, as pymavlink splits them)."""
OTHER_SCHEMES = ("uds", "unix", "mcast", "ws", "wss", "wsserver")
"""pymavlink's other schemes: passed to it unchecked."""
_LISTEN = ("udpin", "udp", "tcpin")
"""Schemes that listen: an empty host means every interface, port 0 a port the system picks."""


def check_address(address: str) -> None:
    """Raise :class:`MavlinkConnectError` unless ``address`` is one pymavlink can open: ``SCHEME:HOST:PORT``
    for :data:`NETWORK_SCHEMES` (a port 1-65535; 0 and an empty host only where the scheme listens), a bare
    ``HOST:PORT`` (pymavlink listens on UDP there), one of :data:`OTHER_SCHEMES` (not checked), or a serial
    device that exists (``/dev/ttyACM0[,BAUD]``, ``COM3`` on Windows).  Checked before anything is planned."""
    import os

    def bad(why: str):
        return MavlinkConnectError(f"MAVLink connection {address!r}: {why}")

    scheme, sep, rest = address.partition(":")
    if sep and scheme in OTHER_SCHEMES:
        return
    if sep and scheme in NETWORK_SCHEMES:
        if rest.startswith("//"):
            raise bad(f"pymavlink takes {scheme}:HOST:PORT, without the '//' (MAVSDK's {scheme}://HOST:PORT form)")
        parts = rest.split(":")
        if len(parts) != 2 or not parts[1].isdigit():
            raise bad(f"expected {scheme}:HOST:PORT with an IPv4 address or a host name, e.g. udpin:127.0.0.1:14550")
        host, port = parts[0], int(parts[1])
        low = 0 if scheme in _LISTEN else 1
        if not low <= port <= 65535 or (not host and scheme not in _LISTEN):
            raise bad(f"expected {scheme}:HOST:PORT with a port from {low} to 65535"
                      + ("" if scheme in _LISTEN else " and a host to send to"))
        return
    device = address.split(",")[0]
    if os.path.exists(device) or (os.name == "nt" and device.upper().startswith("COM")):
        return
    host, sep, port = address.rpartition(":")
    if sep and host and ":" not in host and port.isdigit() and 0 <= int(port) <= 65535:
        return  # pymavlink listens on UDP at a bare HOST:PORT (DroneKit's 127.0.0.1:14550)
    raise bad(f"neither {'|'.join(NETWORK_SCHEMES)}:HOST:PORT nor a serial device that exists "
              "(e.g. udpin:127.0.0.1:14550, tcp:127.0.0.1:5760, /dev/ttyACM0,57600)")


TCP_CONNECT_TIMEOUT_S = 5.0
"""Seconds a ``tcp:`` connect may take: a vehicle or SITL answers within milliseconds; an unroutable address
would otherwise block for the kernel's SYN retries (minutes) and end as a missing HEARTBEAT."""


def _check_tcp_reachable(address: str) -> None:
    """Connect once to a ``tcp:HOST:PORT`` address within :data:`TCP_CONNECT_TIMEOUT_S` (then close), so a
    refused, unroutable or silent address is a :class:`MavlinkConnectError` saying so."""
    host, _, port = address.partition(":")[2].rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=TCP_CONNECT_TIMEOUT_S).close()
    except ConnectionRefusedError:
        why = "connection refused (is the vehicle or SITL listening on that port?)"
    except (socket.timeout, TimeoutError):
        why = f"no answer within {TCP_CONNECT_TIMEOUT_S:.0f} s (an unroutable or firewalled address?)"
    except OSError as exc:
        why = exc.strerror.lower() if exc.strerror else str(exc)
    else:
        return
    raise MavlinkConnectError(f"cannot connect to {address}: {why}")


def open_connection(address: str, system: int, component: int):
    """``mavutil.mavlink_connection`` for ``address`` (udpin:/udpout:/tcp:/serial), framed per datagram when UDP.

    A ``tcp:`` address is connected to first, once and with a timeout (:func:`_check_tcp_reachable`);
    pymavlink then connects once more without its own retries (which sleep and print to standard output).
    """
    check_address(address)
    tcp = address.startswith("tcp:")
    if tcp:
        _check_tcp_reachable(address)
    try:
        conn = mavutil.mavlink_connection(address, source_system=system, source_component=component,
                                          **({"retries": 1} if tcp else {}))
    except (OSError, ValueError, OverflowError) as e:
        raise MavlinkConnectError(f"cannot open MAVLink connection {address!r}: {e}") from e
    if isinstance(conn, mavutil.mavudp):
        frame_per_datagram(conn)
    return conn


@dataclass(frozen=True)
class LinkParams:
    """Timeouts and retries; the defaults are the mission protocol document's recommendation."""

    timeout: float = 1.5
    """Seconds to wait for an answer before resending (mission items: ``item_timeout``)."""
    retries: int = 5
    item_timeout: float = 0.25
    """Seconds to wait for the request that follows a mission item before resending it."""


class GroundLink:
    """Talks to one vehicle (``target_system``/``target_component``) over a pymavlink connection.

    Replies addressed to another system or component (a second ground station on the same link) are
    not taken as answers.  The vehicle's flavour (ArduPilot or PX4) is read from its HEARTBEAT by
    :meth:`wait_heartbeat` and decides the mode numbers :meth:`set_mode` sends.
    """

    def __init__(self, conn, target_system: int = 1, target_component: int = 1, params: LinkParams = LinkParams()):
        self.conn, self.ts, self.tc, self.p = conn, target_system, target_component, params
        self.last_heard = "nothing yet"
        self.flavour: Flavour = ARDUPILOT

    def _for_us(self, m) -> bool:
        own_s, own_c = self.conn.mav.srcSystem, self.conn.mav.srcComponent
        return getattr(m, "target_system", 0) in (0, own_s) and getattr(m, "target_component", 0) in (0, own_c)

    # ----------------------------------------------------------- primitives
    def _recv(self, types, timeout: float, cond=None):
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.05))
            if m is None:
                continue
            if m.get_type() == "BAD_DATA":
                continue
            if m.get_srcSystem() != self.ts or not self._for_us(m):
                continue
            self.last_heard = m.get_type()
            if cond is None or cond(m):
                return m

    def _exchange(self, what: str, send, types, cond=None, timeout: float | None = None):
        timeout = self.p.timeout if timeout is None else timeout
        for _ in range(self.p.retries + 1):
            send()
            m = self._recv(types, timeout, cond)
            if m is not None:
                return m
        raise MavlinkTimeout(f"{what}: no answer after {self.p.retries + 1} tries of {timeout:.2f} s "
                             f"(last heard: {self.last_heard})")

    def wait_heartbeat(self, timeout: float = 10.0):
        """The vehicle's first HEARTBEAT (from its autopilot component); sets :attr:`flavour` from it.

        Sends our own ground-station HEARTBEAT every half second meanwhile: a vehicle listening on
        ``udpin`` learns where we are only from what we send."""
        end = time.monotonic() + timeout
        m = None
        while m is None and time.monotonic() < end:
            self.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
            m = self._recv("HEARTBEAT", min(0.5, max(0.0, end - time.monotonic())),
                           cond=lambda h: h.get_srcComponent() == self.tc)
        if m is None:
            raise MavlinkTimeout(f"no HEARTBEAT from system {self.ts} component {self.tc} within {timeout:.0f} s")
        self.flavour = flavour_of(int(m.autopilot))
        return m

    # --------------------------------------------------------------- missions
    def upload(self, items: list[MissionItem]) -> None:
        """MISSION_COUNT, answer every MISSION_REQUEST(_INT), until MISSION_ACK."""
        n = len(items)
        send_count = lambda: self.conn.mav.mission_count_send(self.ts, self.tc, n, mav.MAV_MISSION_TYPE_MISSION)
        req_types = ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"]
        m = self._exchange("mission upload (MISSION_COUNT)", send_count, req_types)
        sent_last, last_seq = send_count, -1
        while True:
            if m.get_type() == "MISSION_ACK":
                if m.type != mav.MAV_MISSION_ACCEPTED:
                    where = f" at item {last_seq}" if last_seq >= 0 else ""
                    raise MavlinkRejected(f"mission upload refused{where}: MISSION_ACK {mission_result_name(m.type)}")
                if last_seq == n - 1:
                    return
                # an ACK before the last item went out is stale (a late or repeated answer to an earlier
                # exchange): keep answering requests
                m = self._exchange("mission upload", sent_last, req_types)
                continue
            seq = int(m.seq)
            if not 0 <= seq < n:
                raise MavlinkRejected(f"vehicle requested item {seq} of a {n}-item mission")
            it = items[seq]

            def send_item(it=it):
                self.conn.mav.mission_item_int_send(self.ts, self.tc, it.seq, it.frame, it.command, it.current,
                                                    it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                    it.x, it.y, it.z, mav.MAV_MISSION_TYPE_MISSION)

            sent_last, last_seq = send_item, seq
            # the next request (or a repeat, if this item was lost) or the final ACK
            m = self._exchange(f"mission upload (item {seq} of {n})", send_item, req_types, timeout=self.p.item_timeout)

    def download(self) -> list[MissionItem]:
        """MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT for every item, then MISSION_ACK."""
        c = self._exchange("mission download (MISSION_REQUEST_LIST)",
                           lambda: self.conn.mav.mission_request_list_send(self.ts, self.tc, mav.MAV_MISSION_TYPE_MISSION),
                           "MISSION_COUNT")
        items = []
        for seq in range(int(c.count)):
            m = self._exchange(f"mission download (item {seq} of {c.count})",
                               lambda seq=seq: self.conn.mav.mission_request_int_send(self.ts, self.tc, seq,
                                                                                       mav.MAV_MISSION_TYPE_MISSION),
                               "MISSION_ITEM_INT", cond=lambda r, seq=seq: int(r.seq) == seq, timeout=self.p.item_timeout)
            items.append(MissionItem(int(m.seq), int(m.frame), int(m.command), float(m.param1), float(m.param2),
                                     float(m.param3), float(m.param4), int(m.x), int(m.y), float(m.z), int(m.current),
                                     int(m.autocontinue)))
        self.conn.mav.mission_ack_send(self.ts, self.tc, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)
        return items

    def clear(self) -> None:
        m = self._exchange("mission clear", lambda: self.conn.mav.mission_clear_all_send(
            self.ts, self.tc, mav.MAV_MISSION_TYPE_MISSION), "MISSION_ACK")
        if m.type != mav.MAV_MISSION_ACCEPTED:
            raise MavlinkRejected(f"mission clear refused: MISSION_ACK {mission_result_name(m.type)}")

    # --------------------------------------------------------------- commands
    def command(self, command: int, *params: float) -> None:
        """COMMAND_LONG with retries (confirmation counts up) until a COMMAND_ACK for it."""
        p = list(params) + [0.0] * (7 - len(params))
        tries = {"n": 0}

        def send():
            self.conn.mav.command_long_send(self.ts, self.tc, command, tries["n"], *p)
            tries["n"] = min(tries["n"] + 1, 255)

        m = self._exchange(f"command {command}", send, "COMMAND_ACK", cond=lambda r: int(r.command) == command)
        if m.result != mav.MAV_RESULT_ACCEPTED:
            e = mav.enums["MAV_CMD"].get(command)
            name = e.name.removeprefix("MAV_CMD_") if e is not None else str(command)
            raise MavlinkRejected(f"command {name} ({command}) refused: {command_result_name(m.result)}")

    def arm(self, arm: bool = True) -> None:
        self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def set_mode(self, mode: "str | Behaviour") -> None:
        """MAV_CMD_DO_SET_MODE in the vehicle's encoding: a mode name of its flavour (``GUIDED``, ``AUTO``;
        ``AUTO.MISSION``, ``OFFBOARD``) or a role (``Behaviour.MISSION``) that picks its mode for that."""
        m = self.flavour.for_role(mode) if isinstance(mode, Behaviour) else self.flavour.mode(mode)
        self.command(mav.MAV_CMD_DO_SET_MODE, *self.flavour.set_mode_params(m))

    # -------------------------------------------------------------- setpoints
    def send_setpoint(self, t_boot_ms: int, pos_ned, vel_ned, acc_ned, yaw: float, yaw_rate: float = 0.0) -> None:
        """SET_POSITION_TARGET_LOCAL_NED with position, velocity, acceleration and yaw (all used)."""
        mask = 0  # nothing ignored
        self.conn.mav.set_position_target_local_ned_send(t_boot_ms, self.ts, self.tc, mav.MAV_FRAME_LOCAL_NED, mask,
                                                         *map(float, pos_ned), *map(float, vel_ned), *map(float, acc_ned),
                                                         float(yaw), float(yaw_rate))

    def stream_reference(self, legs, rate_hz: float = 20.0, realtime: bool = False, t0: float = 0.0) -> int:
        """Send the Ruckig reference of ``legs`` as setpoints at ``rate_hz`` (NED, position + velocity +
        acceleration + yaw).  ``realtime`` paces them on the wall clock (a real vehicle); otherwise they go
        out as fast as the link takes them (lockstep).  Returns the number sent."""
        from leafnbv.flight.mavlink.frames import enu_to_ned

        dt, sent, offset = 1.0 / rate_hz, 0, t0
        start = time.monotonic()
        for leg in legs:
            n = int(np.floor(leg.duration * rate_hz + 1e-9))
            times = [k * dt for k in range(n + 1)]
            if times[-1] < leg.duration - 1e-9:
                times.append(leg.duration)  # end exactly where the leg ends
            for t in times:
                p, v, a, yaw, yaw_rate, _ = leg.at(t)
                heading = np.pi / 2 - yaw  # ENU yaw -> NED yaw (clockwise from north)
                self.send_setpoint(int(1000 * (offset + t)), enu_to_ned(p), enu_to_ned(v), enu_to_ned(a), heading, -yaw_rate)
                sent += 1
                if realtime:
                    time.sleep(max(0.0, start + (offset + t - t0) - time.monotonic()))
            offset += leg.duration
        return sent
