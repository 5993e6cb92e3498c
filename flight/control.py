"""Geometric (SE(3)) tracking controller with integral action and motor-lag lead, gains designed from the vehicle.

After Lee, Leok and McClamroch (2010): a desired force from PID on position
(integral clamped against wind-up) plus feed-forward acceleration and
gravity gives the desired thrust axis; yaw fixes the desired attitude; an
attitude PD on SO(3) gives body torques; the X-configuration allocation
inverts thrust and torques into rotor thrusts and so speeds.  The rotor
speed commands pass a lead ``(tau s + 1) / (alpha tau s + 1)`` built on the
vehicle's motor time constant, which takes most of the motor lag out of
the loop (the rotors' own limits clip what it asks for).

The gains are not tuned by hand: :func:`design_gains` takes the fastest
gains of a one-parameter family whose linearised closed loop (position,
attitude, motor lag, lead, one control period of delay) keeps a damping
ratio of at least ``MIN_DAMPING`` for every motor time constant from half to
twice the vehicle's figure, so a vehicle whose motors are slower or faster
than its data sheet still flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np

from leafnbv.sim.quadrotor import QuadParams, allocation

G = 9.81
MIN_DAMPING = 0.3
"""Smallest damping ratio :func:`design_gains` accepts over the motor-lag range."""
LAG_RANGE = (0.5, 0.75, 1.0, 1.5, 2.0)
"""Motor time constants, as multiples of the vehicle's figure, that the design must keep damped."""
MAX_POSITION_BANDWIDTH = 5.5
"""rad/s: position loops faster than this only amplify the jerk of the reference."""
MAX_ATTITUDE_BANDWIDTH = 40.0
"""rad/s."""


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
    """Controller gains, normalised by mass (position) and inertia (attitude), so presets share their form."""

    kp: float = 16.0
    """Position, 1/s^2."""
    kv: float = 7.2
    """Velocity, 1/s."""
    ki: float = 12.8
    """Position integral, 1/s^3."""
    kr: float = 400.0
    """Attitude, 1/s^2."""
    kw: float = 44.0
    """Body rate, 1/s."""
    lead: float = 0.25
    """alpha of the motor-lag lead (1 = no lead)."""
    max_integral: float = 2.0
    """The integral term's acceleration is clamped to this per axis, m/s^2 (anti wind-up)."""


class Controller(Protocol):
    def command(self, state, reference: Reference) -> np.ndarray: ...


def _closed_loop(kp, kv, ki, kr, kw, tau, tau_lead, alpha, delay, lateral=True) -> np.ndarray:
    """State matrix of one linearised axis: position, velocity, [tilt, rate,] actuator, delayed command,
    lead state, position integral.  Lateral: x'' = g tilt, tilt'' = torque / J; vertical: z'' = thrust / m."""
    n = 8 if lateral else 6
    m = np.zeros((n, n))
    m[0, 1] = 1.0
    if lateral:
        m[1, 2], m[2, 3], m[3, 4] = G, 1.0, 1.0
        act, cmd, lead_s, integ = 4, 5, 6, 7
        row = np.zeros(n)
        row[[2, 3, 0, 1, integ]] = -kr, -kw, -kr * kp / G, -kr * kv / G, -kr * ki / G
    else:
        m[1, 2] = 1.0
        act, cmd, lead_s, integ = 2, 3, 4, 5
        row = np.zeros(n)
        row[[0, 1, integ]] = -kp, -kv, -ki
    m[act, act] = -1.0 / tau
    m[act, cmd] = 1.0 / (alpha * tau)
    m[act, lead_s] = (1.0 - 1.0 / alpha) / tau
    m[cmd] = row / delay
    m[cmd, cmd] -= 1.0 / delay
    m[lead_s, cmd], m[lead_s, lead_s] = 1.0 / (alpha * tau_lead), -1.0 / (alpha * tau_lead)
    m[integ, 0] = 1.0
    return m


def min_damping(g: Gains, tau_lead: float, taus, delay: float) -> float:
    """Smallest damping ratio of the linearised closed loop over the motor time constants ``taus`` (s)."""
    worst = math.inf
    for tau in taus:
        for lateral in (True, False):
            ev = np.linalg.eigvals(_closed_loop(g.kp, g.kv, g.ki, g.kr, g.kw, tau, tau_lead, g.lead, delay, lateral))
            ev = ev[np.abs(ev) > 1e-9]
            worst = min(worst, float((-ev.real / np.abs(ev)).min()))
    return worst


@lru_cache(maxsize=32)
def design_gains(params: QuadParams, dt: float = 1.0 / 240.0) -> Gains:
    """The fastest gains of the family below whose closed loop stays damped over ``LAG_RANGE`` x tau.

    Family: attitude natural frequency w_a (damping z_a), position w_p = r w_a
    with damping 0.9, integral 0.2 w_p^3; the lead uses the vehicle's tau.
    """
    tau = params.motor_tau
    taus = [f * tau for f in LAG_RANGE]
    best, best_wp = None, -1.0
    for wa in np.arange(2.0, MAX_ATTITUDE_BANDWIDTH + 1e-9, 1.0):
        for za in (0.7, 0.9, 1.1):
            for r in (0.15, 0.2, 0.25, 0.3):
                wp = min(r * wa, MAX_POSITION_BANDWIDTH)
                if wp <= best_wp:
                    continue
                g = Gains(kp=float(wp * wp), kv=float(1.8 * wp), ki=float(0.2 * wp**3), kr=float(wa * wa), kw=float(2 * za * wa))
                if min_damping(g, tau, taus, dt) >= MIN_DAMPING:
                    best, best_wp = g, wp
    if best is None:
        raise ValueError(f"no gains keep {params.name} damped for motor time constants {taus} s")
    return best


class GeometricController:
    """Implements :class:`Controller` for a :class:`~sim.quadrotor.QuadParams` vehicle, called every ``dt`` s.

    Holds the position integral and the lead filter's state: use one per body
    and :meth:`reset` it when the body is moved.
    """

    def __init__(self, params: QuadParams, gains: Gains | None = None, dt: float = 1.0 / 240.0):
        self.params, self.dt = params, float(dt)
        self.gains = gains if gains is not None else design_gains(params, self.dt)
        tl = self.gains.lead * params.motor_tau
        self._phi = math.exp(-self.dt / tl) if tl > 0 else 0.0
        self._mix = allocation(params)[1]
        """(4, 4) [thrust, Mx, My, Mz] -> rotor thrusts, N: looked up once, not every step."""
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(3)
        """Position error integral, m s, world."""
        self._lead_state: list[float] | None = None
        """(4,) rad/s: the lead filter's state (None until the first command)."""

    def command(self, state, reference: Reference) -> np.ndarray:
        """(4,) rotor speed commands, rad/s, for ``state`` (a BodyState) to follow ``reference``.

        Written with Python floats: on 3-vectors numpy's per-call overhead was
        three quarters of the physics loop's time.
        """
        p, g = self.params, self.gains
        x, y, z, w = state.quat_xyzw.tolist()
        # body-to-world rotation, row-major
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
        r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
        r20, r21, r22 = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
        # lists of Python floats: the arithmetic is the same IEEE doubles as on numpy scalars, without their cost
        pos, vel, om = state.position.tolist(), state.velocity.tolist(), state.omega.tolist()
        rp = np.asarray(reference.position, float).tolist()
        rv = np.asarray(reference.velocity, float).tolist()
        ra = np.asarray(reference.acceleration, float).tolist()
        ex, ey, ez = pos[0] - rp[0], pos[1] - rp[1], pos[2] - rp[2]
        # integral with anti wind-up: each axis's term is clamped to max_integral
        # read out as Python floats: an element of the array is a numpy scalar, and one of them in a sum made
        # every later line numpy-scalar arithmetic (the same IEEE doubles at several times a float's cost; with
        # the lead filter below in floats too, a call went from 53 to 27 us)
        i0, i1, i2 = self.integral.tolist()
        lim = g.max_integral / g.ki if g.ki > 0 else 0.0
        i0 = min(max(i0 + ex * self.dt, -lim), lim)
        i1 = min(max(i1 + ey * self.dt, -lim), lim)
        i2 = min(max(i2 + ez * self.dt, -lim), lim)
        self.integral[:] = (i0, i1, i2)
        ax = -g.kp * ex - g.kv * (vel[0] - rv[0]) - g.ki * i0 + ra[0]
        ay = -g.kp * ey - g.kv * (vel[1] - rv[1]) - g.ki * i1 + ra[1]
        az = -g.kp * ez - g.kv * (vel[2] - rv[2]) - g.ki * i2 + ra[2] + G
        # limit the tilt the controller may ask for
        horiz = math.hypot(ax, ay)
        max_h = max(az, 0.2 * G) * math.tan(math.radians(p.max_tilt_deg))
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
        rotor_thrust = self._mix @ np.array([thrust, tx, ty, tz])  # numpy's (BLAS) matmul: keep its bits
        want = np.sqrt(np.maximum(rotor_thrust, 0.0) / p.k_f)  # np.clip(x, 0, None), without its wrapper's cost
        if g.lead >= 1.0:
            return want
        # lead (tau s + 1) / (alpha tau s + 1) = 1 / alpha + (1 - 1 / alpha) / (alpha tau s + 1), rotor by rotor
        # in Python floats (element-wise, the same operations numpy does on the 4-vectors)
        w = want.tolist()
        ls = self._lead_state if self._lead_state is not None else w
        a, b, phi = g.lead, 1.0 - 1.0 / g.lead, self._phi
        out = [wi / a + b * li for wi, li in zip(w, ls)]
        self._lead_state = [phi * li + (1.0 - phi) * wi for wi, li in zip(w, ls)]
        return np.array(out)
