"""The quadrotor body in pybullet and its rotor and drag model.

Rotor model (applied every physics step): each rotor's speed w follows its
command through a first-order lag ``motor_tau`` (discretised exactly) and
is clipped to [w_min, w_max]; it produces thrust ``k_f w^2`` along body z
at the rotor's position and a reaction torque ``k_m w^2`` about body z
(sign by spin direction).  The four thrusts and torques are summed into one
wrench about the centre of mass (identical for a rigid body, and two
pybullet calls instead of eight).  Drag acts on the velocity relative to
the air ``v_a`` (body frame), as RotorPy models it: parasitic
``-|v_a| C_D v_a`` and rotor drag ``-(sum w) diag(k_d, k_d, k_z) v_a``
(summed at the centre of mass).  Wind (:mod:`~leafnbv.sim.wind`) is air
velocity, so it acts only through that drag.  Rotor speeds are rad/s; body
frame FLU (x forward, y left, z up), X configuration with rotors 0
front-left, 1 rear-left, 2 rear-right, 3 front-right.  The presets and the
sources of their figures are in :mod:`~leafnbv.sim.vehicles`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from leafnbv import ASSETS_DIR
from leafnbv.sim.wind import Wind, WindParams

G = 9.81
RPM2_TO_RAD2 = (60.0 / (2.0 * np.pi)) ** 2  # N/RPM^2 -> N/(rad/s)^2


@dataclass(frozen=True)
class QuadParams:
    """Physical figures of a quadrotor (SI); :mod:`~leafnbv.sim.vehicles` gives each preset's sources."""

    name: str
    urdf: str
    """File in assets/."""
    mass: float
    """kg, payload included."""
    inertia: tuple[float, float, float]
    """Principal moments Ixx, Iyy, Izz, kg m^2."""
    arm: float
    """Centre-to-rotor distance, m."""
    k_f: float
    """Thrust coefficient, N/(rad/s)^2."""
    k_m: float
    """Drag-torque coefficient, N m/(rad/s)^2."""
    w_max: float
    """Rotor speed limit, rad/s."""
    w_min: float = 0.0
    motor_tau: float = 0.072
    """Motor time constant, s."""
    rotor_radius: float = 0.023
    """Propeller radius, m."""
    parasitic_drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """C_D per body axis, N/(m/s)^2."""
    rotor_drag: tuple[float, float] = (0.0, 0.0)
    """k_d (in the rotor plane) and k_z (along body z), N/((rad/s) (m/s)): force per rotor speed and airspeed."""
    collision_half_extent: tuple[float, float, float] = (0.0534, 0.0534, 0.0145)
    """Half-sizes of the URDF's collision box, m, body frame (x, y spanning the rotor discs)."""
    camera_offset: tuple[float, float, float] = (0.03, 0.0, -0.004)
    """Gimbal joint position in the body frame, m (matches the URDF)."""
    payload_mass: float = 0.0
    """kg of ``mass`` that is payload (the camera)."""
    max_tilt_deg: float = 35.0
    """Tilt the controller may command, degrees."""
    max_speed: float = 0.5
    """Travel limits for trajectories: speed m/s, acceleration m/s^2, jerk m/s^3."""
    max_accel: float = 1.0
    max_jerk: float = 4.0
    max_yaw_rate: float = 1.5
    """rad/s."""

    @property
    def hover_speed(self) -> float:
        """Rotor speed at hover, rad/s."""
        return float(np.sqrt(self.mass * G / (4 * self.k_f)))

    @property
    def max_thrust(self) -> float:
        """N, all rotors at ``w_max``."""
        return float(4 * self.k_f * self.w_max**2)

    @property
    def thrust_to_weight(self) -> float:
        return self.max_thrust / (self.mass * G)

    @property
    def body_radius(self) -> float:
        """Horizontal half-diagonal of the collision box, m: no part of the body is farther from its axis."""
        return float(np.hypot(self.collision_half_extent[0], self.collision_half_extent[1]))

    def rotor_positions(self) -> np.ndarray:
        """(4, 3) m, body frame: front-left, rear-left, rear-right, front-right."""
        a = self.arm / np.sqrt(2)
        return np.array([[a, a, 0], [-a, a, 0], [-a, -a, 0], [a, -a, 0]])

    def spin(self) -> np.ndarray:
        """(4,) +1 for counter-clockwise rotors (their reaction torque is -z), -1 clockwise."""
        return np.array([1.0, -1.0, 1.0, -1.0])

    def allocation(self) -> np.ndarray:
        """(4, 4) maps rotor thrusts (N) to [total thrust N, Mx, My, Mz N m] in the body frame."""
        p = self.rotor_positions()
        return np.array([np.ones(4), p[:, 1], -p[:, 0], -self.spin() * self.k_m / self.k_f])


_ALLOC: dict = {}


def allocation(p: QuadParams) -> tuple[np.ndarray, np.ndarray]:
    """``(A, A^-1)`` of ``p.allocation()``, computed once per parameter set (called every physics step)."""
    hit = _ALLOC.get(p)
    if hit is None:
        a = p.allocation()
        hit = _ALLOC[p] = (a, np.linalg.inv(a))
    return hit


@lru_cache(maxsize=64)
def _lag_gain(dt: float, tau: float) -> float:
    """``1 - exp(-dt / tau)`` (1 for an instant motor), once per step length and time constant."""
    return 1.0 - float(np.exp(-dt / tau)) if tau > 0 else 1.0


def rotor_lag(w: np.ndarray, w_cmd: np.ndarray, dt: float, p: QuadParams) -> np.ndarray:
    """(4,) rotor speeds after one step of first-order lag towards ``w_cmd``, clipped to the limits.

    Exact for a command held over the step: ``w + (1 - exp(-dt / tau)) (w_cmd - w)``.  Element by element in
    Python floats (the same operations as numpy's, so the same bits: called every physics step).
    """
    return np.array(_lag_floats(np.asarray(w, float).tolist(), np.asarray(w_cmd, float).tolist(), dt, p))


def _lag_floats(w: list, w_cmd: list, dt: float, p: QuadParams) -> list:
    """:func:`rotor_lag` on lists of 4 floats (rad/s), returning one."""
    a, lo, hi = _lag_gain(dt, p.motor_tau), p.w_min, p.w_max
    return [min(max(wi + a * (min(max(ci, lo), hi) - wi), lo), hi) for wi, ci in zip(w, w_cmd)]


def rotor_wrench(w: np.ndarray, p: QuadParams, mix: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Total thrust (N, along body z) and torque (3,) N m in the body frame of rotor speeds ``w`` (rad/s);
    ``mix`` is ``allocation(p)[0]`` if the caller holds it."""
    t = p.k_f * w**2
    # [thrust, Mx, My, Mz]: sum of r_i x (0, 0, t_i) plus the reaction torques
    wrench = (allocation(p)[0] if mix is None else mix) @ t
    return float(wrench[0]), wrench[1:]


def drag_body(w: np.ndarray, v_air_body: np.ndarray, p: QuadParams) -> np.ndarray:
    """(3,) N, body frame: parasitic plus rotor drag at rotor speeds ``w`` (4,) rad/s and airspeed (3,) m/s, body."""
    return np.array(_drag_floats(np.asarray(w, float).tolist(), np.asarray(v_air_body, float).tolist(), p))


def _drag_floats(w: list, v_air_body: list, p: QuadParams) -> list:
    """:func:`drag_body` on lists of floats (4 rad/s, 3 m/s body), returning 3 N."""
    kd, kz = p.rotor_drag
    cx, cy, cz = p.parasitic_drag
    vx, vy, vz = v_air_body
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    w0, w1, w2, w3 = w
    ws = w0 + w1 + w2 + w3  # numpy sums four left to right: the same bits as np.sum
    return [-(speed * cx + ws * kd) * vx, -(speed * cy + ws * kd) * vy, -(speed * cz + ws * kz) * vz]


@dataclass(frozen=True)
class BodyState:
    """Rigid-body state read from pybullet (world frame, SI; quaternion [x, y, z, w])."""

    position: np.ndarray
    quat_xyzw: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    """Angular velocity, rad/s, world frame."""
    rotor_speeds: np.ndarray = field(default_factory=lambda: np.zeros(4))
    rotation: np.ndarray | None = None
    """(3, 3) body-to-world rotation of ``quat_xyzw`` (pybullet computes it with the state)."""


class QuadrotorBody:
    """A quadrotor in a :class:`~sim.world.SimWorld`: pybullet body plus motor and wind state.

    ``wind`` is the air's velocity (:class:`~leafnbv.sim.wind.WindParams`); ``rng`` seeds its gusts.
    """

    def __init__(self, world, params: QuadParams, position, yaw: float = 0.0, wind: WindParams = WindParams(),
                 rng: np.random.Generator | None = None):
        pb, c = world.pb, world.client
        self.world, self.p, self.wind = world, params, wind
        quat = pb.getQuaternionFromEuler([0, 0, yaw])
        self.uid = pb.loadURDF(str(ASSETS_DIR / params.urdf), basePosition=list(position), baseOrientation=quat,
                               flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        # mass/inertia from the scenario, not only the file; the gimbal link's mass is part of the total
        gimbal_mass = pb.getDynamicsInfo(self.uid, 0, physicsClientId=c)[0]
        pb.changeDynamics(self.uid, -1, mass=params.mass - gimbal_mass, localInertiaDiagonal=list(params.inertia),
                          linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        pb.setJointMotorControl2(self.uid, 0, pb.POSITION_CONTROL, targetPosition=0.0, force=0.05, physicsClientId=c)
        world.vehicle_uid = self.uid
        self.w = np.full(4, params.hover_speed)
        self._mix = allocation(params)[0]  # looked up once, not every physics step
        self.air = Wind(wind, rng)
        self.air_velocity = np.zeros(3)
        """(3,) m/s world: the air velocity of the last step."""
        self.gimbal_target = 0.0

    def state(self) -> BodyState:
        pb, c = self.world.pb, self.world.client
        pos, quat = pb.getBasePositionAndOrientation(self.uid, physicsClientId=c)
        v, om = pb.getBaseVelocity(self.uid, physicsClientId=c)
        rot = np.array(pb.getMatrixFromQuaternion(quat, physicsClientId=c)).reshape(3, 3)
        return BodyState(np.array(pos), np.array(quat), np.array(v), np.array(om), self.w.copy(), rot)

    def set_gimbal(self, pitch: float) -> None:
        """Command the gimbal pitch, radians (positive looks down)."""
        if pitch != self.gimbal_target:
            self.gimbal_target = float(pitch)
            self.world.pb.setJointMotorControl2(self.uid, 0, self.world.pb.POSITION_CONTROL, targetPosition=pitch,
                                                force=0.05, maxVelocity=3.0, physicsClientId=self.world.client)

    def gimbal_angle(self) -> float:
        return float(self.world.pb.getJointState(self.uid, 0, physicsClientId=self.world.client)[0])

    def apply(self, w_cmd: np.ndarray, rot_body_to_world: np.ndarray, velocity: np.ndarray, dt: float) -> None:
        """Advance the motors and the wind one step and apply rotor and drag forces for the next physics step.

        In Python floats where numpy does the same IEEE operations in the same order (called every physics
        step); the two products whose BLAS kernel fuses multiply-adds on this machine's OpenBLAS (the mixer, and
        the body-to-world rotation of the torque) stay numpy's.  The values are numpy's, but for the sign of a
        zero (the drag of a body at rest may be -0.0 where it was +0.0), and checked against one OpenBLAS
        kernel only (Haswell's transposed dgemv): a host whose OpenBLAS picks another may differ in last bits.
        """
        pb, c = self.world.pb, self.world.client
        w = _lag_floats(self.w.tolist(), np.asarray(w_cmd, float).tolist(), dt, self.p)
        self.w = np.array(w)
        thrust, torque_b = rotor_wrench(self.w, self.p, self._mix)
        self.air_velocity = self.air.step(dt) if not self.wind.calm else self.air_velocity
        # body-frame force: thrust along z plus drag on the velocity relative to the air; R^T x written out is
        # numpy's own order for the transposed product (a sum of three products, left to right)
        ax, ay, az = self.air_velocity.tolist()
        vx, vy, vz = np.asarray(velocity, float).tolist()
        vx, vy, vz = vx - ax, vy - ay, vz - az
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot_body_to_world.tolist()
        v_body = [r00 * vx + r10 * vy + r20 * vz, r01 * vx + r11 * vy + r21 * vz, r02 * vx + r12 * vy + r22 * vz]
        force_b = _drag_floats(w, v_body, self.p)
        force_b[2] += thrust
        # LINK_FRAME with a zero offset applies the force at the centre of mass
        pb.applyExternalForce(self.uid, -1, force_b, [0.0, 0.0, 0.0], pb.LINK_FRAME, physicsClientId=c)
        pb.applyExternalTorque(self.uid, -1, (rot_body_to_world @ torque_b).tolist(), pb.WORLD_FRAME, physicsClientId=c)

    def camera_pose(self) -> np.ndarray:
        """(4, 4) RDF camera-to-world of the gimbal camera as the body is now."""
        pb, c = self.world.pb, self.world.client
        ls = pb.getLinkState(self.uid, 0, computeForwardKinematics=True, physicsClientId=c)
        rot = np.array(pb.getMatrixFromQuaternion(ls[5])).reshape(3, 3)  # link frame FLU -> world
        flu_to_rdf = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # columns: RDF axes in FLU
        t = np.eye(4)
        t[:3, :3] = rot @ flu_to_rdf
        t[:3, 3] = ls[4]
        return t
