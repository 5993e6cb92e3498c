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

import math

import numpy as np

from leafnbv.sim.quadrotor import QuadParams, allocation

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


@dataclass(frozen=True)
class GeometricController:
    """Implements :class:`Controller` for a :class:`~sim.quadrotor.QuadParams` vehicle."""

    params: QuadParams
    gains: Gains = Gains()

    def command(self, state, reference: Reference) -> np.ndarray:
        """(4,) rotor speed commands, rad/s, for ``state`` (a BodyState) to follow ``reference``.

        Written with Python floats: on 3-vectors numpy's per-call overhead was
        three quarters of the physics loop's time.
        """
        p, g = self.params, self.gains
        x, y, z, w = (float(c) for c in state.quat_xyzw)
        # body-to-world rotation, row-major
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
        r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
        r20, r21, r22 = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
        pos, vel, om = state.position, state.velocity, state.omega
        rp, rv, ra = reference.position, reference.velocity, reference.acceleration
        ax = -g.kp * (pos[0] - rp[0]) - g.kv * (vel[0] - rv[0]) + ra[0]
        ay = -g.kp * (pos[1] - rp[1]) - g.kv * (vel[1] - rv[1]) + ra[1]
        az = -g.kp * (pos[2] - rp[2]) - g.kv * (vel[2] - rv[2]) + ra[2] + G
        # limit the tilt the controller may ask for
        horiz = math.hypot(ax, ay)
        max_h = max(az, 0.2 * G) * math.tan(math.radians(g.max_tilt_deg))
        if horiz > max_h:
            ax, ay = ax * max_h / horiz, ay * max_h / horiz
        az = max(az, 0.2 * G)
        fx, fy, fz = p.mass * ax, p.mass * ay, p.mass * az
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        b3x, b3y, b3z = fx / fn, fy / fn, fz / fn
        cx, cy = math.cos(reference.yaw), math.sin(reference.yaw)
        # b2 = b3 x b1c (b1c = (cx, cy, 0)), normalised; b1 = b2 x b3
        b2x, b2y, b2z = -b3z * cy, b3z * cx, b3x * cy - b3y * cx
        n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
        b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
        thrust = fx * r02 + fy * r12 + fz * r22
        # D = R_des^T R (rows of R_des^T are b1, b2, b3); e_R = vee(D - D^T) / 2
        d01 = b1x * r01 + b1y * r11 + b1z * r21
        d02 = b1x * r02 + b1y * r12 + b1z * r22
        d10 = b2x * r00 + b2y * r10 + b2z * r20
        d12 = b2x * r02 + b2y * r12 + b2z * r22
        d20 = b3x * r00 + b3y * r10 + b3z * r20
        d21 = b3x * r01 + b3y * r11 + b3z * r21
        erx, ery, erz = 0.5 * (d21 - d12), 0.5 * (d02 - d20), 0.5 * (d10 - d01)
        # body rates, and the desired yaw rate about the world z axis seen in the body frame
        wx = r00 * om[0] + r10 * om[1] + r20 * om[2]
        wy = r01 * om[0] + r11 * om[1] + r21 * om[2]
        wz = r02 * om[0] + r12 * om[1] + r22 * om[2]
        yr = reference.yaw_rate
        # R^T R_des (0, 0, yr): R_des e3 = b3, so this is R^T b3 * yr
        ewx = wx - (r00 * b3x + r10 * b3y + r20 * b3z) * yr
        ewy = wy - (r01 * b3x + r11 * b3y + r21 * b3z) * yr
        ewz = wz - (r02 * b3x + r12 * b3y + r22 * b3z) * yr
        jx, jy, jz = p.inertia
        tx = jx * (-g.kr * erx - g.kw * ewx) + (wy * jz * wz - wz * jy * wy)
        ty = jy * (-g.kr * ery - g.kw * ewy) + (wz * jx * wx - wx * jz * wz)
        tz = jz * (-g.kr * erz - g.kw * ewz) + (wx * jy * wy - wy * jx * wx)
        rotor_thrust = allocation(p)[1] @ np.array([thrust, tx, ty, tz])
        return np.sqrt(np.clip(rotor_thrust, 0.0, None) / p.k_f)
