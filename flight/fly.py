"""Flying legs in the physics simulation: controller in the loop, contacts checked every step.

:func:`fly` steps pybullet at the world's rate, feeds the controller the
reference sampled from each Ruckig leg, holds the final reference until the
vehicle has settled (position and speed within tolerance for a dwell time),
and stops with a status: ``OK``, ``COLLISION`` (and what was hit),
``TRACKING_ERROR`` (farther from the reference than the scenario allows),
``DIVERGED`` (lost: far from the reference or tipped over) or ``TIMEOUT``
(never settled).  A leg that is not settled after (a routing point flown
through) hands its left-over fraction of a step to the next leg, so a chain
of legs is flown as one continuous reference.  The flown length is the
integral of the body's speed.

A collision is a contact point at zero distance or less (touching or
penetrating): pybullet also lists *speculative* points, pairs whose shapes
are still a few millimetres apart (its contact-breaking threshold), which
carry no force; a body resting 5 mm above the pad is not a collision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from leafnbv.flight.control import Controller, Reference
from leafnbv.flight.trajectory import Leg

class FlightStatus(str, Enum):
    """How flying a list of legs ended."""

    OK = "OK"
    COLLISION = "COLLISION"
    DIVERGED = "DIVERGED"
    TIMEOUT = "TIMEOUT"
    TRACKING_ERROR = "TRACKING_ERROR"
    STOPPED = "STOPPED"
    """``on_step`` asked to stop (e.g. a ground station switched mode mid-leg)."""

    def __str__(self) -> str:
        return self.value


OK, COLLISION, DIVERGED, TIMEOUT = FlightStatus.OK, FlightStatus.COLLISION, FlightStatus.DIVERGED, FlightStatus.TIMEOUT
TRACKING_ERROR = FlightStatus.TRACKING_ERROR

CONTACT_DISTANCE = 0.0
"""Metres: a contact point at this distance or closer (negative: penetration) is a collision."""


def touching(contacts) -> list:
    """The points of ``pybullet.getContactPoints`` that touch (``contactDistance``, index 8, at most
    :data:`CONTACT_DISTANCE`); the rest are speculative points of shapes still apart."""
    return [cp for cp in contacts if cp[8] <= CONTACT_DISTANCE]


@dataclass(frozen=True)
class FlyParams:
    settle_position: float = 0.01
    """Metres from the final reference."""
    settle_speed: float = 0.03
    """m/s."""
    dwell: float = 0.25
    """Seconds both must hold before the camera may capture."""
    settle_timeout: float = 6.0
    """Seconds after a leg's end before TIMEOUT."""
    diverge_distance: float = 0.3
    """Metres of tracking error that count as DIVERGED."""
    max_tilt_deg: float = 70.0
    max_tracking_error: float | None = None
    """Metres of tracking error that end the flight as TRACKING_ERROR (None: only DIVERGED)."""


@dataclass(frozen=True, eq=False)
class LegReport:
    """Per leg: reference length vs flown length (m), its duration and settling time (s)."""

    planned_length: float
    flown_length: float
    duration: float
    settle_time: float
    max_tracking_error: float


@dataclass(frozen=True, eq=False)
class FlightLog:
    """Everything recorded while flying.

    Arrays, one row per physics step (world ENU, SI): ``t`` (K,), ``position``
    (K, 3), ``velocity`` (K, 3), ``quat_xyzw`` (K, 4), ``rotor_speeds`` (K, 4)
    rad/s, ``reference`` (K, 3), ``tracking_error`` (K,) m, ``leg`` (K,) int.
    """

    status: FlightStatus
    hit: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quat_xyzw: np.ndarray
    rotor_speeds: np.ndarray
    reference: np.ndarray
    tracking_error: np.ndarray
    leg: np.ndarray
    legs: tuple[LegReport, ...] = field(default=())

    @property
    def planned_length(self) -> float:
        return float(sum(r.planned_length for r in self.legs))

    @property
    def flown_length(self) -> float:
        return float(sum(r.flown_length for r in self.legs))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def _describe_hit(world, uid: int) -> str:
    if uid == getattr(world, "ground_uid", None):
        return "ground"
    plant = getattr(world, "plant", None)
    if plant is not None and uid in plant.body_organ:
        from leafnbv.sim.plant.cloud import CLASS_NAMES

        cls, inst = plant.body_organ[uid]
        leaf = plant.body_leaf.get(uid, -1)
        what = f"leaf {leaf}" if leaf >= 0 else CLASS_NAMES.get(cls, "organ")
        return f"{what} (class {cls}, instance {inst})"
    return f"body {uid}"


def fly(world, vehicle, legs: list[Leg], controller: Controller, params: FlyParams = FlyParams(),
        t0: float = 0.0, settle_after: set[int] | None = None, on_step=None) -> FlightLog:
    """Fly ``legs`` in order; settle after the legs in ``settle_after`` (default: every leg).

    ``on_step(t, state) -> bool``, if given, is called after every physics step with the time (s) and the
    body's state; returning False stops the flight with status ``STOPPED`` (a MAVLink vehicle paces real
    time, sends telemetry and reads its link there).  That state is also the next step's (nothing moves the
    body in between) and its arrays go into the log: ``on_step`` must not move the body or write to them.
    """
    pb, c = world.pb, world.client
    dt = world.params.timestep
    rows = {k: [] for k in ("t", "p", "v", "q", "w", "ref", "err", "leg")}
    reports, status, hit = [], OK, ""
    t = t0
    cos_tilt = np.cos(np.radians(params.max_tilt_deg))
    carry = 0.0
    after_step = None  # the state on_step was handed: nothing moves the body before the next read
    for li, leg in enumerate(legs):
        settle = settle_after is None or li in settle_after
        flown, max_err, t_leg = 0.0, 0.0, carry
        carry = 0.0
        steady, settle_time = 0.0, float("nan")
        while True:
            p_ref, v_ref, a_ref, yaw, yaw_rate, pitch = leg.at(t_leg)
            s, after_step = (vehicle.state() if after_step is None else after_step), None
            rot = s.rotation
            d, vel = s.position - p_ref, s.velocity
            err, speed = math.sqrt(d.dot(d)), math.sqrt(vel.dot(vel))  # np.linalg.norm's own sum, less its cost
            for key, val in zip(rows, (t, s.position, s.velocity, s.quat_xyzw, s.rotor_speeds, p_ref, err, li)):
                rows[key].append(val)
            max_err = max(max_err, err)
            if err > params.diverge_distance or rot[2, 2] < cos_tilt:
                status, hit = DIVERGED, f"tracking error {err:.3f} m, tilt {np.degrees(np.arccos(np.clip(rot[2, 2], -1, 1))):.0f} deg"
                break
            if params.max_tracking_error is not None and err > params.max_tracking_error:
                status, hit = TRACKING_ERROR, (f"tracking error {err:.3f} m above {params.max_tracking_error:.3f} m "
                                               f"on leg {li} at {t_leg:.2f} s")
                break
            if t_leg >= leg.duration:
                if not settle:
                    carry = t_leg - leg.duration
                    for v in rows.values():  # the next leg records this instant from its own start
                        v.pop()
                    break
                steady = steady + dt if (err <= params.settle_position and speed <= params.settle_speed) else 0.0
                if steady >= params.dwell:
                    settle_time = t_leg - leg.duration
                    break
                if t_leg - leg.duration > params.settle_timeout:
                    status, hit = TIMEOUT, f"not settled {params.settle_timeout:.1f} s after leg {li} (error {err:.3f} m)"
                    break
            vehicle.set_gimbal(pitch)
            vehicle.apply(controller.command(s, Reference(p_ref, v_ref, a_ref, yaw, yaw_rate)), rot, s.velocity, dt)
            pb.stepSimulation(physicsClientId=c)
            flown += speed * dt
            t += dt
            t_leg += dt
            contacts = touching(pb.getContactPoints(bodyA=vehicle.uid, physicsClientId=c))
            if contacts:
                status, hit = COLLISION, _describe_hit(world, contacts[0][2])
                break
            if on_step is not None:
                after_step = vehicle.state()
                if not on_step(t, after_step):
                    status, hit = FlightStatus.STOPPED, "stopped by on_step"
                    break
        reports.append(LegReport(leg.planned_length, flown, t_leg, settle_time, max_err))
        if status != OK:
            break
    as_array = {k: np.array(v) for k, v in rows.items()}
    return FlightLog(status, hit, as_array["t"], as_array["p"].reshape(-1, 3), as_array["v"].reshape(-1, 3),
                     as_array["q"].reshape(-1, 4), as_array["w"].reshape(-1, 4), as_array["ref"].reshape(-1, 3),
                     as_array["err"], as_array["leg"].astype(int), tuple(reports))
