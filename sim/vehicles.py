"""Vehicle presets: every figure with its source.

Two vehicles:

* ``crazyflie``: a Crazyflie 2.x (27-30 g).  It cannot carry the D405
  (Bitcraze: 27 g take-off weight, 42 g maximum take-off weight, so about
  15 g of payload); it stays as the small-vehicle preset.
* ``hummingbird``: an AscTec Hummingbird-class quadrotor (0.5 kg, 0.34 m
  motor to motor) carrying a RealSense D405 on a one-axis gimbal ahead of
  its front rotor discs.  The default for missions, which fly the D405.

Sources, abbreviated below:

* [RotorPy] RotorPy 3.0 (pip ``rotorpy``, ``rotorpy/vehicles/crazyflie_params.py``
  and ``hummingbird_params.py``), the figures its own simulator flies; its
  Crazyflie file cites Forster 2015 ("System Identification of the Crazyflie
  2.0 Nano Quadrocopter") and Eschmann et al. 2024 ("Data-Driven System
  Identification of Quadrotors Subject to Motor Delays").
* [Bitcraze] Bitcraze's Crazyflie 2.x specification (27 g take-off, 42 g
  maximum take-off) and motor step test (0 to 25 k RPM in about 180 ms: a
  first-order lag reaches 92 % in 2.5 tau, so tau is about 0.07 s, matching
  [RotorPy]'s 0.072 s).
* [Intel] Intel RealSense D405: 42 x 42 x 23 mm case (realsense-ros
  ``_d405.urdf.xacro``, after the D400 datasheet rev. 017), 18 mm stereo
  baseline (same file: infra2 at -0.018 m), about 60 g (Intel's product
  specification; realsense-ros carries 72 g marked "not reliable").
* [AscTec] AscTec Hummingbird: 200 g maximum payload (manufacturer's specification).

Derived figures say how they are derived; estimates say so.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from leafnbv.sim.quadrotor import QuadParams

D405_MASS = 0.060
"""kg [Intel]."""
D405_DEPTH = 0.023
"""Case depth along the optical axis, m [Intel]."""
D405_SIDE = 0.042
"""Case width and height, m [Intel] (the gimbal link's collision box in the URDF)."""


def crazyflie() -> QuadParams:
    """Crazyflie 2.x: [RotorPy] figures, motor lag cross-checked with [Bitcraze]."""
    arm = 0.043  # m [RotorPy]
    rotor_radius = 0.023  # m: estimate from its 45-47 mm propellers (kept from the original URDF)
    half_xy = float(arm / np.sqrt(2) + rotor_radius)  # a box spanning the rotor discs (derived): 0.0534 m
    return QuadParams(
        name="crazyflie", urdf="quadrotor_cf2.urdf",
        mass=0.030,  # kg [RotorPy] ([Bitcraze]: 27 g bare)
        inertia=(1.43e-5, 1.43e-5, 2.89e-5),  # kg m^2 [RotorPy]
        arm=arm,
        k_f=2.3e-8,  # N/(rad/s)^2 [RotorPy], from 14.5 g thrust at 2500 rad/s
        k_m=7.8e-10,  # N m/(rad/s)^2 [RotorPy]
        w_max=2500.0,  # rad/s [RotorPy]; thrust-to-weight 1.95
        w_min=0.0,
        motor_tau=0.072,  # s [RotorPy], [Bitcraze] step test
        rotor_radius=rotor_radius,
        parasitic_drag=(0.0, 0.0, 0.0),  # N/(m/s)^2 [RotorPy]
        rotor_drag=(10.2506e-7, 7.553e-7),  # k_d, k_z, kg/rad [RotorPy]
        collision_half_extent=(half_xy, half_xy, 0.0145),  # z: [Bitcraze] 29 mm height
        camera_offset=(0.03, 0.0, -0.004),  # notional camera (it cannot lift a D405): matches the URDF
        max_tilt_deg=35.0,
    )


def hummingbird() -> QuadParams:
    """AscTec Hummingbird [RotorPy] carrying a D405 [Intel] ([AscTec]: 200 g payload; the D405 is 60 g)."""
    arm = 0.17  # m [RotorPy]
    rotor_radius = 0.10  # m [RotorPy]
    half_xy = float(arm / np.sqrt(2) + rotor_radius)  # a box spanning the rotor discs (derived): 0.2202 m
    # the D405 sits just ahead of the front rotor discs, so the props stay out of its view, and 20 mm
    # below the rotor plane (estimate); its centre is half a case depth ahead of the gimbal axis
    cam = (half_xy + 0.5 * D405_DEPTH + 0.005, 0.0, -0.02)
    base_mass, base_inertia = 0.500, (3.65e-3, 3.68e-3, 7.03e-3)  # kg, kg m^2 [RotorPy]
    x, y, z = cam
    # the D405 as a point mass at its mount (derived); the battery is assumed placed so that the
    # centre of mass stays at the body origin (its own shift's inertia is neglected: an estimate)
    inertia = (float(base_inertia[0] + D405_MASS * (y * y + z * z)), float(base_inertia[1] + D405_MASS * (x * x + z * z)),
               float(base_inertia[2] + D405_MASS * (x * x + y * y)))
    return QuadParams(
        name="hummingbird", urdf="quadrotor_hummingbird.urdf",
        mass=base_mass + D405_MASS,
        inertia=inertia,
        arm=arm,
        k_f=5.57e-6,  # N/(rad/s)^2 [RotorPy]
        k_m=1.36e-7,  # N m/(rad/s)^2 [RotorPy]
        w_max=1500.0,  # rad/s [RotorPy]
        w_min=0.0,
        motor_tau=0.005,  # s [RotorPy]
        rotor_radius=rotor_radius,
        parasitic_drag=(0.5e-2, 0.5e-2, 1e-2),  # N/(m/s)^2 [RotorPy]
        rotor_drag=(1.19e-4, 2.32e-4),  # k_d, k_z, kg/rad [RotorPy]
        collision_half_extent=(half_xy, half_xy, 0.04),  # z: estimate (frame, legs and battery)
        camera_offset=cam,
        payload_mass=D405_MASS,
        max_tilt_deg=35.0,
    )


PRESETS = {"crazyflie": crazyflie, "hummingbird": hummingbird}
MISSION_DEFAULT = "hummingbird"
"""The preset missions fly: it can lift the D405 the mission's camera stands for."""


def preset(name: str, **overrides) -> QuadParams:
    """A named preset with fields overridden (from a scenario)."""
    try:
        base = PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown vehicle preset {name!r}: use one of {sorted(PRESETS)}") from None
    return replace(base, **overrides)
