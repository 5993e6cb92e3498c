"""What a companion computer keeps of its telemetry and makes of it: the reports by kind (:class:`Telemetry`,
:func:`record`), the reference of a chain of legs on the stream's clock, when a vehicle counts as settled,
and the flight's log.  Times are seconds on the vehicle's clock (``time_boot_ms``), positions and
velocities (3,) metres and m/s in the world ENU frame."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from pymavlink import mavutil
from scipy.spatial.transform import Rotation

from leafnbv.flight.fly import FlightLog, FlightStatus, FlyParams, LegReport
from leafnbv.flight.mavlink.companion_camera import CAMERA_COMPONENT, CapturedImage
from leafnbv.flight.mavlink.frames import ned_to_enu

mav = mavutil.mavlink


@dataclass
class Telemetry:
    """What the reader keeps.  Times in seconds on the vehicle's clock (``time_boot_ms``)."""

    positions: deque = field(default_factory=lambda: deque(maxlen=200000))
    """(t, (3,) ENU position, (3,) ENU velocity)."""
    attitudes: deque = field(default_factory=lambda: deque(maxlen=200000))
    """(t, (4,) quaternion xyzw body FLU -> world ENU)."""
    heartbeat_wall: float = -np.inf
    custom_mode: int | None = None
    armed: bool = False
    autopilot: int | None = None
    battery_remaining: int = -1
    voltage_mv: int = 0
    statustexts: list = field(default_factory=list)
    acks: deque = field(default_factory=lambda: deque(maxlen=200))
    captured: dict = field(default_factory=dict)
    capture_status: object = None
    camera_info: object = None
    landed_state: int = 0


def _quat_from_attitude(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """ATTITUDE (FRD in NED) -> quaternion xyzw of body FLU -> world ENU."""
    r_ned_frd = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    enu_to_ned_m = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)
    flip = np.diag([1.0, -1.0, -1.0])
    return Rotation.from_matrix(enu_to_ned_m.T @ r_ned_frd @ flip).as_quat()


def record(tel: Telemetry, m, wall_now: float) -> None:
    """Keep what ``m`` (a pymavlink message from the vehicle) tells the companion in ``tel``; ``wall_now``:
    the wall clock (s, monotonic) of its arrival, for the HEARTBEAT's link timeout."""
    t, comp = m.get_type(), m.get_srcComponent()
    if t == "HEARTBEAT" and comp == 1:
        tel.heartbeat_wall = wall_now
        tel.custom_mode, tel.autopilot = int(m.custom_mode), int(m.autopilot)
        tel.armed = bool(m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    elif t == "LOCAL_POSITION_NED":
        tel.positions.append((m.time_boot_ms / 1000.0, ned_to_enu([m.x, m.y, m.z]), ned_to_enu([m.vx, m.vy, m.vz])))
    elif t == "ATTITUDE":
        tel.attitudes.append((m.time_boot_ms / 1000.0, _quat_from_attitude(m.roll, m.pitch, m.yaw)))
    elif t == "SYS_STATUS":
        tel.battery_remaining, tel.voltage_mv = int(m.battery_remaining), int(m.voltage_battery)
    elif t == "EXTENDED_SYS_STATE":
        tel.landed_state = int(m.landed_state)
    elif t == "STATUSTEXT":
        text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
        tel.statustexts.append((int(m.severity), text.rstrip("\0")))
    elif t == "COMMAND_ACK":
        tel.acks.append((comp, int(m.command), int(m.result)))
    elif t == "CAMERA_IMAGE_CAPTURED" and comp == CAMERA_COMPONENT:
        url = m.file_url if isinstance(m.file_url, str) else m.file_url.decode(errors="replace")
        tel.captured[int(m.image_index)] = CapturedImage(int(m.image_index), int(m.time_boot_ms), int(m.lat),
                                                         int(m.lon), int(m.alt), tuple(m.q), url.rstrip("\0"))
    elif t == "CAMERA_CAPTURE_STATUS" and comp == CAMERA_COMPONENT:
        tel.capture_status = m
    elif t == "CAMERA_INFORMATION" and comp == CAMERA_COMPONENT:
        tel.camera_info = m


def chain_reference(legs):
    """``(ref, total)``: ``ref(t)`` is the state tuple of :meth:`~leafnbv.flight.trajectory.Leg.at` of the
    chain ``legs`` (flown one after the other) ``t`` s after its start; ``total`` its duration, s."""
    legs = list(legs)
    durations = [leg.duration for leg in legs]
    ends = np.cumsum(durations)

    def ref(t):
        i = min(int(np.searchsorted(ends, t, side="left")), len(legs) - 1)
        return legs[i].at(t - (ends[i] - durations[i]))

    return ref, float(ends[-1]) if len(ends) else 0.0


def sample_times(total: float, sample_dt: float) -> list[float]:
    """Seconds into a chain of ``total`` s at which its samples are streamed: every ``sample_dt`` s, and its
    end."""
    n = int(np.floor(total / sample_dt + 1e-9))
    times = [k * sample_dt for k in range(n + 1)]
    if total - times[-1] > 1e-4:
        times.append(total)
    return times


def is_settled(positions, target: np.ndarray, t_begin: float, min_time: float, need: float, fp: FlyParams,
               reference_s: float | None = None) -> bool:
    """Whether the reports ``positions`` ((t, (3,) position, (3,) velocity), in time order) after ``t_begin``
    have held within ``fp``'s settle tolerances of ``target`` (3,) for ``need`` s, ``min_time`` s after
    ``t_begin`` at the earliest.  ``reference_s``: the streamed reference's duration; steadiness then counts
    only once it has ended on the vehicle's clock (from the first report that moved), as the vehicle's own
    settling does: a vehicle within the tolerances while its reference still moves (a slow final approach,
    a heading still turning) is not there yet, and a capture then would depend on timing."""
    pos = [x for x in positions if x[0] > t_begin]
    if not pos or pos[-1][0] - t_begin < min_time:
        return False
    steady_from = None
    for t, q, v in reversed(pos):
        if np.linalg.norm(q - target) <= fp.settle_position and np.linalg.norm(v) <= fp.settle_speed:
            steady_from = t
        else:
            break
    if steady_from is not None and reference_s is not None:
        moved = next((t for t, q, _ in pos if not np.array_equal(q, pos[0][1])), None)
        if moved is not None:  # None: no report has moved (a heading-only turn may not show in them)
            steady_from = max(steady_from, moved + reference_s)
    return steady_from is not None and pos[-1][0] - steady_from >= need


def telemetry_log(positions, attitudes, legs, ref, total: float, sample_dt: float, t_begin: float) -> FlightLog:
    """The flight of ``legs`` as the reports after ``t_begin`` show it: ``positions`` as in :func:`is_settled`,
    ``attitudes`` (t, (4,) quaternion xyzw body FLU -> world ENU); the reference ``ref`` (of
    :func:`chain_reference`, ``total`` s long) is laid on the vehicle's clock from its first moving report
    (less one ``sample_dt``).  Its flown length is what the reported positions add up to."""
    pos = [x for x in positions if x[0] > t_begin]
    att = [x for x in attitudes if x[0] > t_begin]
    by_t = dict((round(t, 4), (q, v)) for t, q, v in pos)  # in time order, a repeated report once
    ts = np.array(sorted(by_t))
    P = np.array([by_t[t][0] for t in ts]).reshape(-1, 3)
    V = np.array([by_t[t][1] for t in ts]).reshape(-1, 3)
    moving = np.flatnonzero(np.linalg.norm(V, axis=1) > 1e-4)
    t0 = ts[moving[0]] - sample_dt if len(moving) else (ts[0] if len(ts) else t_begin)
    R = np.array([ref(min(max(t - t0, 0.0), total))[0] for t in ts]).reshape(-1, 3)
    if att:
        at_t = np.array([a[0] for a in att])
        idx = np.clip(np.searchsorted(at_t, ts), 0, len(att) - 1)
        Q = np.array([att[i][1] for i in idx]).reshape(-1, 4)
    else:
        Q = np.tile([0, 0, 0, 1.0], (len(ts), 1))
    err = np.linalg.norm(P - R, axis=1) if len(ts) else np.zeros(0)
    flown = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0
    planned = float(sum(leg.planned_length for leg in legs))
    report = LegReport(planned, flown, float(ts[-1] - ts[0]) if len(ts) else 0.0, float("nan"),
                       float(err.max()) if len(err) else 0.0)
    return FlightLog(FlightStatus.OK, "", ts, P, V, Q, np.zeros((len(ts), 4)), R, err, np.zeros(len(ts), int),
                     (report,))
