"""Battery and electrical power of a quadrotor: every figure with its source, or marked an estimate.

Power (momentum theory with a figure of merit).  Rotor ``i`` at speed
``w_i`` (rad/s, from the physics) gives thrust ``T_i = k_f w_i^2``.  Its
ideal induced velocity in hover is ``v_h = sqrt(T / (2 rho A))`` (``A`` the
rotor disc); with an airspeed ``V_par`` in the disc plane it falls to the
root of ``v^4 + V_par^2 v^2 = v_h^4`` (Glauert's forward-flight inflow);
the airspeed along the thrust axis ``V_perp`` (climb) adds ``T V_perp``.
The shaft power is ``T v / FM + T max(V_perp, 0)`` (``FM`` the figure of
merit: ideal over actual hover power, so profile losses are folded into it;
a descent is charged as hover, nothing is recovered: conservative), and the
battery delivers that over the motor and ESC efficiency, plus the avionics'
constant draw.  The parasitic power (drag x speed) is inside ``T V_perp``:
a vehicle tilted into its travel has the airspeed's component along its
thrust axis.  Sources: [Leishman] J. G. Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., Cambridge 2006, ch. 2 (momentum theory, figure of
merit, forward-flight inflow).

Battery.  A LiPo pack of ``cells`` in series: open-circuit voltage a
function of the state of charge (a table), an internal resistance, a
capacity in ampere-hours.  Drawing power ``P`` takes the current
``I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R)`` (``P = I (V_oc - I R)``); the
state of charge falls by ``I dt / capacity``.

Sources per preset:

* [Bitcraze] Crazyflie 2.x: 250 mAh 1S LiPo; "up to 7 minutes" flight time
  (Bitcraze's product page, as quoted on their forum,
  forum.bitcraze.se/viewtopic.php?p=4447).
* [AscTec] AscTec Hummingbird: 3S 2100 mAh LiPo, up to 20 min flight time
  (manufacturer's specification, as the issue cites it; NOT checked here
  against a stored copy of the datasheet).
* [PX4] PX4 ``battery_params.c``: ``BAT_V_CHARGED`` 4.05 V and
  ``BAT_V_EMPTY`` 3.5 V per cell under a 5 C load, ``BAT_V_LOAD_DROP`` 0.3 V
  per cell at full throttle.

The open-circuit curve is an estimate (a typical LiPo resting-voltage table,
4.20 V full to 3.27 V empty per cell, consistent with [PX4]'s loaded
4.05 / 3.5 V plus its 0.3 V load drop); the figures of merit, efficiencies
and avionics draws are estimates within the usual ranges (small rotors
FM 0.4-0.65 [Leishman]), chosen so that each preset's hover endurance
(:func:`hover_endurance_s`) lands near the manufacturer's flight time:
Crazyflie 8 min to empty (7 min to [PX4]'s 15 % low threshold) against
[Bitcraze]'s 7, Hummingbird with the D405 24 min (21 min to 15 %) against
[AscTec]'s "up to 20" (checked in ``tests/sim/test_battery.py``).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from leafnbv.sim.quadrotor import QuadParams

AIR_DENSITY = 1.225
"""kg/m^3, ISA sea level."""

LIPO_SOC = (0.0, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.0)
LIPO_OCV = (3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.93, 4.00, 4.08, 4.20)
"""Open-circuit volts per cell against the state of charge: an estimate (a typical LiPo resting table,
see the module docstring); monotonic, so it inverts."""


@dataclass(frozen=True)
class BatteryParams:
    """A LiPo pack."""

    cells: int
    """In series."""
    capacity_ah: float
    """Ampere-hours."""
    internal_resistance: float
    """Ohm, the whole pack (an estimate per preset)."""
    soc: tuple[float, ...] = LIPO_SOC
    ocv_per_cell: tuple[float, ...] = LIPO_OCV

    def ocv(self, soc) -> np.ndarray:
        """Pack open-circuit volts at state of charge ``soc`` (0-1, array or scalar)."""
        return self.cells * np.interp(np.clip(soc, 0.0, 1.0), self.soc, self.ocv_per_cell)

    def ocv_one(self, soc: float) -> float:
        """:meth:`ocv` of one state of charge, in Python floats (the same operations, so the same bits)."""
        x = min(max(float(soc), 0.0), 1.0)
        xp, fp = self.soc, self.ocv_per_cell
        if x >= xp[-1]:
            return self.cells * float(fp[-1])
        if x <= xp[0]:
            return self.cells * float(fp[0])
        j = bisect.bisect_right(xp, x) - 1
        return self.cells * ((fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j])

    @property
    def energy_wh(self) -> float:
        """Watt-hours from full to empty at open-circuit voltage (the trapezoid of the table)."""
        v = self.cells * np.asarray(self.ocv_per_cell)
        return float(self.capacity_ah * np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(self.soc)))


@dataclass(frozen=True)
class PowerParams:
    """How rotor thrust becomes battery power."""

    figure_of_merit: float
    """Ideal over actual hover power of one rotor (estimate per preset)."""
    motor_efficiency: float
    """Shaft power over battery power, motor and ESC together (estimate per preset)."""
    avionics_w: float
    """Constant draw of the flight controller, radio and sensors, W (estimate per preset)."""
    air_density: float = AIR_DENSITY


@dataclass(frozen=True)
class EnergyModel:
    """A vehicle's battery and its power model."""

    vehicle: QuadParams
    battery: BatteryParams
    power: PowerParams

    def electrical_power(self, rotor_speeds: np.ndarray, velocity_world: np.ndarray | None = None,
                         thrust_axis_world: np.ndarray | None = None) -> np.ndarray:
        """(K,) W drawn from the battery at rotor speeds ``(K, 4)`` rad/s, with the body's ``(K, 3)`` m/s
        velocity relative to the air and its ``(K, 3)`` unit thrust axis (body z), both world frame (None:
        at rest)."""
        return electrical_power(np.atleast_2d(rotor_speeds), self.vehicle, self.power,
                                None if velocity_world is None else np.atleast_2d(velocity_world),
                                None if thrust_axis_world is None else np.atleast_2d(thrust_axis_world))

    @property
    def hover_power(self) -> float:
        """W drawn in a still hover (all rotors at the hover speed)."""
        return float(self.electrical_power(np.full((1, 4), self.vehicle.hover_speed))[0])


def electrical_power(w: np.ndarray, p: QuadParams, pw: PowerParams, velocity: np.ndarray | None = None,
                     axis: np.ndarray | None = None) -> np.ndarray:
    """(K,) W of rotor speeds ``w`` (K, 4) rad/s; ``velocity`` and ``axis`` (K, 3) world (see the module)."""
    thrust = p.k_f * w**2  # (K, 4) N
    area = np.pi * p.rotor_radius**2
    v_h2 = thrust / (2.0 * pw.air_density * area)  # (K, 4) (m/s)^2
    if velocity is None or axis is None:
        v_par2, v_perp = np.zeros((len(w), 1)), np.zeros((len(w), 1))
    else:
        along = np.sum(velocity * axis, axis=1)  # (K,) m/s along the thrust axis
        v_par2 = np.maximum(np.sum(velocity**2, axis=1) - along**2, 0.0)[:, None]
        v_perp = along[:, None]
    v_i = np.sqrt(0.5 * (-v_par2 + np.sqrt(v_par2**2 + 4.0 * v_h2**2)))  # Glauert, level flight
    shaft = thrust * v_i / pw.figure_of_merit + thrust * np.maximum(v_perp, 0.0)
    return np.sum(shaft, axis=1) / pw.motor_efficiency + pw.avionics_w


def electrical_power_one(w, p: QuadParams, pw: PowerParams, velocity=None, axis=None) -> float:
    """:func:`electrical_power` of one sample: rotor speeds ``w`` (4,) rad/s, ``velocity`` and ``axis`` (3,)
    world or None.  Python floats in the same order of operations as the array form (numpy sums a row
    left to right), so the result is the same to the bit; a vehicle calls it every physics step, where
    numpy's per-call cost on 4-vectors was most of the battery's time."""
    area = np.pi * p.rotor_radius**2
    if velocity is None or axis is None:
        v_par2, v_perp = 0.0, 0.0
    else:
        vx, vy, vz = (float(c) for c in velocity)
        ax, ay, az = (float(c) for c in axis)
        along = vx * ax + vy * ay + vz * az
        v_par2 = max(vx * vx + vy * vy + vz * vz - along * along, 0.0)
        v_perp = along
    climb = max(v_perp, 0.0)
    total = 0.0
    for wi in w:
        wi = float(wi)
        thrust = p.k_f * (wi * wi)
        v_h2 = thrust / (2.0 * pw.air_density * area)
        v_i = math.sqrt(0.5 * (-v_par2 + math.sqrt(v_par2 * v_par2 + 4.0 * (v_h2 * v_h2))))
        total += thrust * v_i / pw.figure_of_merit + thrust * climb
    return total / pw.motor_efficiency + pw.avionics_w


@dataclass(frozen=True)
class Charge:
    """Where a battery stands: state of charge (0-1), ampere-hours and watt-hours drawn so far."""

    soc: float = 1.0
    drawn_ah: float = 0.0
    drawn_wh: float = 0.0


def current_of(power: np.ndarray, ocv: np.ndarray, resistance: float) -> np.ndarray:
    """(K,) A that delivers ``power`` (K,) W from ``ocv`` (K,) V behind ``resistance`` ohm (capped at the
    maximum-power point, V_oc / 2R, where a real pack would collapse)."""
    if resistance <= 0:
        return power / ocv
    disc = np.maximum(ocv**2 - 4.0 * resistance * power, 0.0)
    return (ocv - np.sqrt(disc)) / (2.0 * resistance)


def discharge(start: Charge, power: np.ndarray, dt: np.ndarray, b: BatteryParams):
    """Draw ``power`` (K,) W for ``dt`` (K,) s each from ``start``.

    Returns ``(end, soc, volts, amps)``: the :class:`Charge` after the last sample and, per sample, (K,)
    the state of charge after it, the terminal volts and the amps.  The open-circuit voltage is taken at
    each sample's state of charge (two passes: the first with the start's, which moves by well under 1 %
    over a leg)."""
    power, dt = np.asarray(power, float), np.asarray(dt, float)
    if not len(power):
        return start, np.zeros(0), np.zeros(0), np.zeros(0)
    soc = np.full(len(power), start.soc)
    for _ in range(2):
        ocv = b.ocv(soc)
        amps = current_of(power, ocv, b.internal_resistance)
        drawn = start.drawn_ah + np.cumsum(amps * dt) / 3600.0
        soc = start.soc - (drawn - start.drawn_ah) / b.capacity_ah
    volts = ocv - amps * b.internal_resistance
    wh = start.drawn_wh + float(np.sum(power * dt)) / 3600.0
    return Charge(float(soc[-1]), float(drawn[-1]), wh), soc, volts, amps


def discharge_one(start: Charge, power: float, dt: float, b: BatteryParams) -> tuple[Charge, float, float, float]:
    """:func:`discharge` of one sample, in Python floats with the same operations (the same bits):
    ``(end, soc, volts, amps)``."""
    power, dt = float(power), float(dt)
    r = b.internal_resistance
    soc = start.soc
    for _ in range(2):
        ocv = b.ocv_one(soc)
        amps = power / ocv if r <= 0 else (ocv - math.sqrt(max(ocv * ocv - 4.0 * r * power, 0.0))) / (2.0 * r)
        drawn = start.drawn_ah + amps * dt / 3600.0
        soc = start.soc - (drawn - start.drawn_ah) / b.capacity_ah
    volts = ocv - amps * r
    return Charge(soc, drawn, start.drawn_wh + power * dt / 3600.0), soc, volts, amps


def hover_endurance_s(m: EnergyModel, to_soc: float = 0.0) -> float:
    """Seconds of still hover from full to ``to_soc`` (the figure a manufacturer's flight time compares to)."""
    p = m.hover_power
    # integrate in 1 s steps: the voltage sags as the charge falls, so the current grows
    c, t = Charge(), 0.0
    while t < 86400:
        c2, soc, *_ = discharge(c, np.full(60, p), np.ones(60), m.battery)
        if c2.soc <= to_soc:
            return t + float(np.argmax(soc <= to_soc) + 1)
        c, t = c2, t + 60.0
    return t


# ------------------------------------------------------------------ presets
def crazyflie_energy(v: QuadParams) -> EnergyModel:
    """Crazyflie 2.x: [Bitcraze] 250 mAh 1S; the rest estimates (module docstring)."""
    return EnergyModel(v, BatteryParams(cells=1, capacity_ah=0.250,  # [Bitcraze]
                                        internal_resistance=0.15),  # ohm, estimate for a 250 mAh cell and its connector
                       PowerParams(figure_of_merit=0.45,  # estimate, small rotors [Leishman]
                                   motor_efficiency=0.40,  # estimate: brushed coreless motors, MOSFET drive
                                   avionics_w=0.35))  # W, estimate: STM32F405 + nRF51 + sensors, ~0.1 A at 3.7 V


def hummingbird_energy(v: QuadParams) -> EnergyModel:
    """AscTec Hummingbird: [AscTec] 3S 2100 mAh; the rest estimates (module docstring)."""
    return EnergyModel(v, BatteryParams(cells=3, capacity_ah=2.100,  # [AscTec]
                                        internal_resistance=0.06),  # ohm, estimate for a 3S 2100 mAh pack
                       PowerParams(figure_of_merit=0.55,  # estimate, 8" rotors [Leishman]
                                   motor_efficiency=0.75,  # estimate: brushless motors and ESCs
                                   avionics_w=3.0))  # W, estimate: autopilot boards and radio


ENERGY_PRESETS = {"crazyflie": crazyflie_energy, "hummingbird": hummingbird_energy}


def energy_model(v: QuadParams, capacity_ah: float = 0.0) -> EnergyModel:
    """The energy model of vehicle ``v`` (by its preset name), its pack's capacity replaced if ``capacity_ah``
    is above 0."""
    try:
        m = ENERGY_PRESETS[v.name](v)
    except KeyError:
        raise ValueError(f"no battery model for vehicle {v.name!r}: use one of {sorted(ENERGY_PRESETS)}") from None
    if capacity_ah > 0:
        from dataclasses import replace

        m = replace(m, battery=replace(m.battery, capacity_ah=float(capacity_ah)))
    return m
