"""Streamed trajectory setpoints: how the simulated vehicle follows a companion computer's reference.

A companion streams SET_POSITION_TARGET_LOCAL_NED with position, velocity
and acceleration (the feed-forward PX4 OFFBOARD and ArduCopter GUIDED both
take), each stamped with ``time_boot_ms`` on the companion's time base.
The vehicle collects them into a :class:`StreamedLeg` and flies it with
:func:`flight.fly.fly`: the reference at any instant is the samples
interpolated (:func:`interpolate`: cubic Hermite in position, linear in
acceleration, that acceleration integrated for the velocity; cubic Hermite
in yaw from the yaw rates), held at the last sample until more arrive, and
the stream ends on a sample at rest (zero velocity, acceleration and yaw
rate), where :func:`~flight.fly.fly` settles as it does at a stop.  A jerk-limited
reference is piecewise cubic, which these reproduce exactly (up to the
float32 rounding of the message's fields): a lost sample changes the
reference flown only where a jerk switch lies in the gap it leaves (with
velocity and yaw interpolated linearly, every lost sample did, by up to
0.7 mm/s and 0.6 mrad on a demo leg, and the vehicle settled elsewhere).

A position-only setpoint at the place the vehicle already holds is the
stream keeping the mode alive (PX4 wants one above 2 Hz to enter and stay
in OFFBOARD); it moves nothing.

The flavours' rules (:class:`OffboardRules`):

* PX4 OFFBOARD is entered only while setpoints arrive (two in the last
  second) and left for POSCTL (hold) when none came for ``COM_OF_LOSS_T``
  (PX4 docs, flight_modes/offboard: "stream > 2 Hz before engaging and
  while in the mode"; loss after COM_OF_LOSS_T, action COM_OBL_RC_ACT,
  whose default is position mode).
* ArduCopter GUIDED needs no stream; a target that uses velocity or
  acceleration is dropped after ``GUID_TIMEOUT`` (3 s, ArduCopter's
  parameter default) without a new one, and the vehicle holds where it is.

In lockstep (no pacing) the vehicle waits for the samples that cover the
next physics step, so a streamed flight is the same however fast either
side runs; a stream that stops for the loss timeout (wall seconds in
lockstep, vehicle seconds when paced) ends the flight.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from leafnbv.flight.fly import FlightStatus, fly
from leafnbv.flight.mavlink.modes import Behaviour
from leafnbv.flight.trajectory import wrap_angle

AT_REST = 1e-9
"""m/s, m/s^2 and rad/s below which a sample's velocity, acceleration and yaw rate count as zero (the end of a
stream: a leg's heading may still turn after its position has arrived)."""
HOLD_TOLERANCE = 1e-3
"""Metres: a position-only setpoint this close to the held position is a keep-alive, not a move."""


@dataclass(frozen=True)
class OffboardRules:
    """How long a stream may pause before the vehicle gives up on it, and what entering needs."""

    loss_timeout: float
    """Seconds without a setpoint before the stream counts as lost."""
    stream_to_enter: bool
    """True (PX4): the guided mode is refused unless setpoints are arriving."""
    leave_on_loss: bool
    """True (PX4): a lost stream switches to the hold mode; False (ArduCopter): GUIDED holds in place."""


RULES = {
    "px4": OffboardRules(loss_timeout=1.0, stream_to_enter=True, leave_on_loss=True),  # COM_OF_LOSS_T, estimate
    "ardupilot": OffboardRules(loss_timeout=3.0, stream_to_enter=False, leave_on_loss=False),  # GUID_TIMEOUT
}


@dataclass(frozen=True)
class Sample:
    """One streamed setpoint: ``t`` s on the sender's clock, ``p``, ``v``, ``a`` (3,) world ENU SI, ``yaw``
    rad ENU (counter-clockwise from east), ``yaw_rate`` rad/s."""

    t: float
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    yaw: float
    yaw_rate: float

    @property
    def at_rest(self) -> bool:
        return bool(np.abs(self.v).max() < AT_REST and np.abs(self.a).max() < AT_REST and abs(self.yaw_rate) < AT_REST)


class StreamedLeg:
    """A reference built from streamed samples, growing while it is flown (duck-typed as a
    :class:`~flight.trajectory.Leg` for :func:`~flight.fly.fly`).  ``pitch``: gimbal radians, held."""

    def __init__(self, first: Sample, pitch: float):
        self.samples = [first]
        self.pitch = float(pitch)

    @property
    def t0(self) -> float:
        return self.samples[0].t

    @property
    def ended(self) -> bool:
        """The last sample is at rest after the first: the reference has arrived."""
        return len(self.samples) > 1 and self.samples[-1].at_rest

    @property
    def covered(self) -> float:
        """Seconds from the first sample to the last."""
        return self.samples[-1].t - self.t0

    @property
    def duration(self) -> float:
        """Seconds of reference; infinite while the stream goes on (so that :func:`fly` does not settle)."""
        return self.covered if self.ended else float("inf")

    @property
    def planned_length(self) -> float:
        p = np.array([s.p for s in self.samples])
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0

    def add(self, s: Sample) -> bool:
        """Append ``s`` if it is newer than the last sample and the stream has not ended; False otherwise."""
        if self.ended or s.t <= self.samples[-1].t:
            return False
        self.samples.append(s)
        return True

    def at(self, t: float):
        """``(p, v, a, yaw, yaw_rate, pitch)`` at ``t`` s after the first sample (held after the last)."""
        ss = self.samples
        tt = self.t0 + t
        if tt >= ss[-1].t or len(ss) == 1:
            last = ss[-1]
            return last.p.copy(), np.zeros(3), np.zeros(3), last.yaw, 0.0, self.pitch
        k = int(np.searchsorted([s.t for s in ss], tt, side="right")) - 1
        k = max(k, 0)
        a, b = ss[k], ss[k + 1]
        h = b.t - a.t
        tau = tt - a.t
        p, v, acc = interpolate(a.p, a.v, a.a, b.p, b.v, b.a, h, tau)
        dyaw, yaw_rate = hermite3(0.0, a.yaw_rate, wrap_angle(b.yaw - a.yaw), b.yaw_rate, h, tau)
        return p, v, acc, wrap_angle(a.yaw + dyaw), yaw_rate, self.pitch


def interpolate(p0, v0, a0, p1, v1, a1, h: float, tau: float):
    """The reference between two samples ``(p0, v0, a0)`` and ``(p1, v1, a1)`` (each (3,) world SI) ``h`` s
    apart, at ``tau`` s after the first: ``(p, v, a)`` (3,).  Position: cubic Hermite from the positions and
    velocities; acceleration: linear between the samples'; velocity: that acceleration integrated from the
    first sample's.  Each is exact on a constant-jerk piece (what a jerk-limited leg is between its switches),
    from the values sent (no derivative of float32-rounded positions, which would amplify their rounding)."""
    u = tau / h
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    p = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    v = v0 + a0 * tau + (a1 - a0) * (tau * tau / (2 * h))
    return p, v, (1 - u) * a0 + u * a1


def hermite3(y0: float, r0: float, y1: float, r1: float, h: float, tau: float) -> tuple[float, float]:
    """Cubic Hermite between ``(y0, r0)`` and ``(y1, r1)`` (value, rate) ``h`` s apart, at ``tau``: value and
    rate (the polynomial's derivative)."""
    d = y1 - y0 - r0 * h
    dr = r1 - r0
    c2 = (3 * d - dr * h) / h**2
    c3 = (-2 * d + dr * h) / h**3
    x = tau
    return y0 + x * (r0 + x * (c2 + x * c3)), r0 + x * (2 * c2 + x * 3 * c3)


class Offboard:
    """The vehicle's side of a setpoint stream: the leg being collected or flown, and when setpoints came.

    ``v``: the :class:`~.vehicle.SimVehicle`.
    """

    def __init__(self, v):
        self.v = v
        self.rules = RULES[v.flavour.name]
        self.leg: StreamedLeg | None = None
        self.flying = False
        self.arrivals: list[float] = []
        """Vehicle times (s) of the last setpoints received (any kind)."""
        self.last_wall = -np.inf
        self.held = None
        """(3,) ENU where the last streamed flight ended (the position a keep-alive names)."""
        self.flights = 0
        self.last_t = -np.inf
        """Sender's time (s) of the newest sample taken."""
        if v.body is not None:
            self.held = np.array(v.body.state().position, float)

    # ------------------------------------------------------------ receiving
    def heard(self) -> None:
        """A setpoint arrived (in any mode): the stream is alive."""
        self.arrivals = (self.arrivals + [self.v.t])[-8:]
        self.last_wall = time.monotonic()

    def streaming(self) -> bool:
        """Two setpoints in the last second of vehicle time (PX4's "> 2 Hz" before engaging)."""
        return len(self.arrivals) >= 2 and self.v.t - self.arrivals[-2] <= 1.0

    def keep_alive(self, pos) -> bool:
        """A position-only setpoint at the held position: nothing to fly."""
        return self.held is not None and float(np.linalg.norm(np.asarray(pos) - self.held)) < HOLD_TOLERANCE

    def sample(self, s: Sample) -> None:
        """A trajectory sample: extends the leg being collected or flown, or starts a new one.  Samples no newer
        than the last one taken (repeats, late or reordered packets) are dropped."""
        if s.t <= self.last_t:
            return
        if self.leg is not None and (self.flying or not self.leg.ended):
            if self.leg.add(s):
                self.last_t = s.t
            return
        self.leg = StreamedLeg(s, self.v.pilot.pitch_target)
        self.last_t = s.t

    def ready(self) -> bool:
        """A leg with at least two samples waits to be flown."""
        return self.leg is not None and not self.flying and len(self.leg.samples) > 1

    def lost(self) -> bool:
        """No setpoint for the loss timeout (wall seconds in lockstep, vehicle seconds when paced)."""
        if self.v.p.speed is None:
            return time.monotonic() - self.last_wall > self.rules.loss_timeout
        return not self.arrivals or self.v.t - self.arrivals[-1] > self.rules.loss_timeout

    # --------------------------------------------------------------- flying
    def fly(self) -> str:
        """Fly the collected leg; "ok", "stopped" or "failed" as :meth:`Pilot.fly_to` reports."""
        v, pilot, leg = self.v, self.v.pilot, self.leg
        self.flying, v.landed = True, False
        self.flights += 1
        t_start = v.t

        def on_step(t, state):
            if v.p.speed is None and not leg.ended and t - t_start + 1e-9 >= leg.covered:
                # lockstep: wait for the samples that cover the next step
                while not leg.ended and t - t_start + 1e-9 >= leg.covered and not v.stopping:
                    v.poll(timeout=0.01)
                    if v.interrupt or self.lost():
                        break
            if not leg.ended and self.lost():
                self._on_loss()
                return False
            return pilot._on_step(t, state)

        v.body.set_gimbal(leg.pitch)
        log = fly(v.world, v.body, [leg], v.ctl, v.fly_params, t0=v.t, on_step=on_step)
        self.held = np.array(leg.samples[-1].p, float) if log.status.value == "OK" else None
        self.leg = None
        v.flown += log.flown_length
        v.flight_seconds += log.duration
        v.path.append(log.position)
        # last: a ground station's thread that sees the flight over must also see its length, time and path
        self.flying = False
        if log.status == FlightStatus.OK:
            return "ok"
        if log.status == FlightStatus.STOPPED:
            pilot.need_brake = True
            return "stopped"
        pilot._failed(log)
        return "failed"

    def refuse_entry(self, mode) -> str | None:
        """Why a ground station's request for ``mode`` is refused now (PX4: OFFBOARD without a stream)."""
        if mode.behaviour == Behaviour.GUIDED and self.rules.stream_to_enter and not self.streaming():
            return f"{mode.name} refused: no setpoint stream (send setpoints above 2 Hz first)"
        return None

    def check_idle(self) -> bool:
        """While holding in the guided mode with no leg to fly: PX4 leaves OFFBOARD when the stream stops.
        True if it did."""
        v = self.v
        if (self.rules.leave_on_loss and v.behaviour == Behaviour.GUIDED and v.armed and not v.landed
                and not self.ready() and self.lost()):
            self._on_loss()
            return True
        return False

    def _on_loss(self) -> None:
        v = self.v
        if self.rules.leave_on_loss:
            v.statustext(4, "offboard setpoints lost: failsafe, holding (POSCTL)")
            v.mode = v.flavour.mode("POSCTL")
        else:
            v.statustext(4, "guided setpoints stopped: holding")
        v.pilot.need_brake = True
