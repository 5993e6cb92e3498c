"""Geometric (SE(3)) tracking controller: reference position/velocity/acceleration/yaw -> rotor speeds.

After Lee, Leok and McClamroch (2010): a desired force from PD on position
and velocity plus feed-forward acceleration and gravity gives the desired
thrust axis; yaw fixes the desired attitude; an attitude PD on SO(3) gives
body torques; the X-configuration allocation inverts thrust and torques into
rotor thrusts and so speeds.  Pure functions of their inputs: the controller
holds no state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.quadrotor import QuadParams, allocation

G = 9.81


@dataclass(frozen=True)
class Reference:
    """Where the vehicle should be now (world ENU, SI)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float
    yaw_rate: float = 0.0


@dataclass(frozen=True)
class Gains:
    """Controller gains, normalised by mass (position) and inertia (attitude), so presets share them."""

    kp: float = 30.0
    """Position, 1/s^2."""
    kv: float = 10.0
    """Velocity, 1/s."""
    kr: float = 1100.0
    """Attitude, 1/s^2."""
    kw: float = 60.0
    """Body rate, 1/s."""
    max_tilt_deg: float = 35.0


class Controller(Protocol):
    def command(self, state, reference: Reference) -> np.ndarray: ...


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~30 us on these; this ~2 us)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _vee(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def quat_to_rot(q) -> np.ndarray:
    """(3, 3) body-to-world rotation of a quaternion [x, y, z, w]."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@dataclass(frozen=True)
class GeometricController:
    """Implements :class:`Controller` for a :class:`~sim.quadrotor.QuadParams` vehicle."""

    params: QuadParams
    gains: Gains = Gains()

    def command(self, state, reference: Reference) -> np.ndarray:
        """(4,) rotor speed commands, rad/s, for ``state`` (a BodyState) to follow ``reference``."""
        p, g = self.params, self.gains
        rot = quat_to_rot(state.quat_xyzw)
        e_p = state.position - reference.position
        e_v = state.velocity - reference.velocity
        acc = -g.kp * e_p - g.kv * e_v + reference.acceleration + np.array([0, 0, G])
        # limit the tilt the controller may ask for
        horiz = np.linalg.norm(acc[:2])
        max_h = max(acc[2], 0.2 * G) * np.tan(np.radians(g.max_tilt_deg))
        if horiz > max_h:
            acc[:2] *= max_h / horiz
        acc[2] = max(acc[2], 0.2 * G)
        f_des = p.mass * acc
        b3 = f_des / np.linalg.norm(f_des)
        b1c = np.array([np.cos(reference.yaw), np.sin(reference.yaw), 0.0])
        b2 = _cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        r_des = np.column_stack([_cross(b2, b3), b2, b3])
        thrust = float(f_des @ rot[:, 2])
        e_r = 0.5 * _vee(r_des.T @ rot - rot.T @ r_des)
        omega_b = rot.T @ state.omega
        omega_des = np.array([0.0, 0.0, reference.yaw_rate])
        e_w = omega_b - rot.T @ r_des @ omega_des
        inertia = np.asarray(p.inertia)
        torque = inertia * (-g.kr * e_r - g.kw * e_w) + _cross(omega_b, inertia * omega_b)
        rotor_thrust = allocation(p)[1] @ np.array([thrust, torque[0], torque[1], torque[2]])
        return np.sqrt(np.clip(rotor_thrust, 0.0, None) / p.k_f)
