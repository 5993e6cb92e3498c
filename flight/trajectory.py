"""Jerk-limited legs between waypoints with Ruckig, rest to rest.

Position is one 3-DOF Ruckig problem with ``Synchronization.Phase`` so the
leg is a straight line.  Ruckig's limits are per axis; to keep the *norm* of
velocity, acceleration and jerk within the vehicle's limits each axis gets
the limit times its share of the unit direction (FACTS.md).  Yaw and gimbal
pitch are a second 2-DOF problem given the position leg's duration as its
minimum, so they arrive together.  Ruckig's intermediate waypoints need its
cloud service offline, so routes are chains of legs; a route flown through
its waypoints without stopping is :mod:`~leafnbv.flight.smooth`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from leafnbv.errors import LeafnbvError

_EPS_SHARE = 1e-6  # an axis that does not move still gets a tiny positive limit (Ruckig rejects 0)


class TrajectoryError(LeafnbvError, RuntimeError):
    """Ruckig could not plan a leg; says which."""


@dataclass(frozen=True)
class Limits:
    """Motion limits: norms for translation, per DOF for yaw and gimbal pitch (SI)."""

    velocity: float = 0.5
    acceleration: float = 1.0
    jerk: float = 4.0
    yaw_rate: float = 1.5
    yaw_accel: float = 3.0
    yaw_jerk: float = 12.0
    pitch_rate: float = 3.0


@dataclass(frozen=True)
class Waypoint:
    """Vehicle body position (3,) metres world, heading (rad, from +x) and gimbal pitch (rad, + looks down)."""

    position: np.ndarray
    yaw: float = 0.0
    pitch: float = 0.0


@dataclass(frozen=True)
class LegSamples:
    """A leg sampled at a fixed rate.

    Attributes: t (K,) s from the leg start; position, velocity, acceleration
    (K, 3) world SI; yaw, yaw_rate, pitch (K,).
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray
    pitch: np.ndarray


def wrap_angle(a: float) -> float:
    """Angle in (-pi, pi]."""
    return float((a + np.pi) % (2 * np.pi) - np.pi) if a != np.pi else float(np.pi)


@dataclass(frozen=True, eq=False)
class Leg:
    """One leg; ``planned_length`` is the reference path's length, metres; velocities (3,) m/s world at its ends."""

    start: Waypoint
    end: Waypoint
    duration: float
    planned_length: float
    _pos: object
    _ang: object
    _yaw0: float
    start_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    end_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def passes_through(self) -> bool:
        """True if the leg ends moving (the vehicle must not settle there)."""
        return bool(np.any(self.end_velocity != 0))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
        """Reference at time ``t`` s (clamped to the leg): position, velocity, acceleration, yaw, yaw rate, pitch."""
        t = min(max(t, 0.0), self.duration)
        p, v, a = self._pos.at_time(min(t, self._pos.duration))
        p, v, a = np.array(p), np.array(v), np.array(a)
        ap, av, _ = self._ang.at_time(min(t, self._ang.duration))
        return p, v, a, self._yaw0 + ap[0], av[0], ap[1]

    def sample(self, dt: float) -> LegSamples:
        """Sampled every ``dt`` s, both ends included."""
        ts = np.append(np.arange(0.0, self.duration, dt), self.duration)
        rows = [self.at(t) for t in ts]
        return LegSamples(ts, np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                          np.array([r[2] for r in rows]), np.array([r[3] for r in rows]),
                          np.array([r[4] for r in rows]), np.array([r[5] for r in rows]))


def plan_leg(a: Waypoint, b: Waypoint, limits: Limits = Limits()) -> Leg:
    """A straight, jerk-limited, rest-to-rest leg from ``a`` to ``b`` (yaw the short way round)."""
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

    pa, pb_ = np.asarray(a.position, float), np.asarray(b.position, float)
    d = pb_ - pa
    dist = float(np.linalg.norm(d))
    share = np.maximum(np.abs(d) / dist, _EPS_SHARE) if dist > 0 else np.ones(3)
    inp = InputParameter(3)
    inp.current_position, inp.target_position = pa.tolist(), pb_.tolist()
    inp.max_velocity = (limits.velocity * share).tolist()
    inp.max_acceleration = (limits.acceleration * share).tolist()
    inp.max_jerk = (limits.jerk * share).tolist()
    inp.synchronization = Synchronization.Phase
    pos = Trajectory(3)
    try:
        res = Ruckig(3).calculate(inp, pos)
    except Exception as exc:  # RuckigError on invalid input
        raise TrajectoryError(f"Ruckig rejected the leg {pa.round(3)} -> {pb_.round(3)}: {exc}") from exc
    if res not in (Result.Working, Result.Finished):
        raise TrajectoryError(f"Ruckig could not plan {pa.round(3)} -> {pb_.round(3)}: {res}")
    dyaw = wrap_angle(b.yaw - a.yaw)
    ang_in = InputParameter(2)
    ang_in.current_position, ang_in.target_position = [0.0, a.pitch], [dyaw, b.pitch]
    ang_in.max_velocity = [limits.yaw_rate, limits.pitch_rate]
    ang_in.max_acceleration = [limits.yaw_accel, 4 * limits.pitch_rate]
    ang_in.max_jerk = [limits.yaw_jerk, 16 * limits.pitch_rate]
    ang_in.minimum_duration = pos.duration
    ang = Trajectory(2)
    res = Ruckig(2).calculate(ang_in, ang)
    if res not in (Result.Working, Result.Finished):
        raise TrajectoryError(f"Ruckig could not plan yaw/pitch {a.yaw:.2f}->{b.yaw:.2f}: {res}")
    return Leg(a, b, max(pos.duration, ang.duration), dist, pos, ang, float(a.yaw))


def plan_chain(waypoints: list[Waypoint], limits: Limits = Limits()) -> list[Leg]:
    """Legs between consecutive waypoints (rest at each)."""
    return [plan_leg(a, b, limits) for a, b in zip(waypoints[:-1], waypoints[1:])]


def camera_waypoint(cam_position: np.ndarray, cam_forward: np.ndarray, camera_offset) -> Waypoint:
    """The body waypoint that puts a gimbal camera at ``cam_position`` looking along ``cam_forward``.

    The body yaws to the forward direction's heading, the gimbal pitches to
    its elevation (positive looks down), and the body sits behind the camera
    by the gimbal's mount offset (body frame FLU, metres).
    """
    f = np.asarray(cam_forward, float) / np.linalg.norm(cam_forward)
    yaw = float(np.arctan2(f[1], f[0]))
    pitch = float(-np.arcsin(np.clip(f[2], -1, 1)))
    off = np.asarray(camera_offset, float)
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    return Waypoint(np.asarray(cam_position, float) - rz @ off, yaw, pitch)
