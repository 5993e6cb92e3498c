"""The battery while flying: state of charge integrated from the rotor speeds, and the low-battery failsafe.

:class:`BatteryMonitor` draws the power of :mod:`~leafnbv.sim.battery`'s
model for every physics step a flight recorded (:meth:`~BatteryMonitor.draw_log`)
or hovers (:meth:`~BatteryMonitor.hover`), and raises the failsafe level as
autopilots do, latched once raised:

* level 1, *low*: remaining charge at or below ``low_soc`` (PX4
  ``BAT_LOW_THR``, default 0.15) or the terminal voltage below ``low_volt``
  for ``low_timer`` seconds (ArduPilot ``BATT_LOW_VOLT`` and
  ``BATT_LOW_TIMER``, 10 s by default; 0 V disables it, as there);
  the action is ``low_action`` (ArduPilot ``BATT_FS_LOW_ACT``: 0 none,
  1 land, 2 RTL; PX4 ``COM_LOW_BAT_ACT`` 3 "return at critical, land at
  emergency").
* level 2, *critical*: ``critical_soc`` (PX4 ``BAT_CRIT_THR``, 0.07) or
  ``critical_volt`` (ArduPilot ``BATT_CRT_VOLT``), action ``critical_action``
  (``BATT_FS_CRT_ACT``).

Sources: PX4 ``src/lib/battery/battery_params.c`` (BAT_LOW_THR 0.15,
BAT_CRIT_THR 0.07, BAT_EMERGEN_THR 0.05); ArduPilot
``libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp`` (copter default
BATT_LOW_VOLT 10.5 V, BATT_LOW_TIMER 10 s, BATT_FS_LOW_ACT values) and
``ArduCopter/events.cpp`` (the failsafe's actions).  Our defaults act at
level 1 by RTL (the autopilots' own defaults only warn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from leafnbv.sim.battery import Charge, EnergyModel, discharge, discharge_one

FailsafeAction = Literal["none", "land", "rtl"]
ACTION_CODES = {"none": 0, "land": 1, "rtl": 2}
"""ArduPilot ``BATT_FS_LOW_ACT`` / ``BATT_FS_CRT_ACT`` numbers of our actions."""
LEVEL_NAMES = {0: "ok", 1: "low", 2: "critical"}


@dataclass(frozen=True)
class FailsafeParams:
    """When the battery failsafe acts, and how (module docstring)."""

    low_soc: float = 0.15
    critical_soc: float = 0.07
    low_volt: float = 0.0
    critical_volt: float = 0.0
    low_timer: float = 10.0
    """Seconds the voltage must stay below a voltage threshold (ArduPilot BATT_LOW_TIMER)."""
    low_action: FailsafeAction = "rtl"
    critical_action: FailsafeAction = "land"

    def action(self, level: int) -> FailsafeAction:
        return {1: self.low_action, 2: self.critical_action}.get(level, "none")


def thrust_axes(quat_xyzw: np.ndarray) -> np.ndarray:
    """(K, 3) body z in the world of quaternions (K, 4) [x, y, z, w]."""
    x, y, z, w = (quat_xyzw[:, k] for k in range(4))
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)


@dataclass
class BatteryMonitor:
    """A battery being drawn: its charge, its last voltage and current, the failsafe level reached, and a
    history for plots (``history`` rows: time s, state of charge, volts, amps; at most one per
    ``history_dt`` seconds)."""

    model: EnergyModel
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)
    charge: Charge = field(default_factory=Charge)
    volts: float = float("nan")
    amps: float = 0.0
    level: int = 0
    level_time: float = float("nan")
    """When the level last rose, s."""
    t: float = 0.0
    paused_s: float = 0.0
    """Seconds hovered that the physics did not fly (planning time): the battery's clock runs this far ahead
    of the physics' (:meth:`draw_log` shifts a log's times by it)."""
    history_dt: float = 0.1
    history: list = field(default_factory=list)
    _below: dict = field(default_factory=dict)

    def __post_init__(self):
        if np.isnan(self.volts):
            self.volts = float(self.model.battery.ocv(self.charge.soc))
        self.history.append((self.t, self.charge.soc, self.volts, 0.0))

    @property
    def soc(self) -> float:
        return self.charge.soc

    @property
    def drawn_wh(self) -> float:
        return self.charge.drawn_wh

    def draw(self, t: np.ndarray, power: np.ndarray, dt: np.ndarray) -> int:
        """Draw ``power`` (K,) W for ``dt`` (K,) s ending at times ``t`` (K,) s; the failsafe level after."""
        if not len(power):
            return self.level
        self.charge, soc, volts, amps = discharge(self.charge, power, dt, self.model.battery)
        self.volts, self.amps, self.t = float(volts[-1]), float(amps[-1]), float(t[-1])
        keep = np.flatnonzero(np.diff(np.floor(np.asarray(t) / self.history_dt), prepend=np.floor(
            self.history[-1][0] / self.history_dt)) > 0)
        self.history.extend(zip(np.asarray(t)[keep].tolist(), soc[keep].tolist(), volts[keep].tolist(),
                                amps[keep].tolist()))
        self._raise(t, soc, volts)
        return self.level

    def draw_one(self, t: float, power: float, dt: float) -> int:
        """:meth:`draw` of one sample (``power`` W for ``dt`` s ending at ``t`` s) in Python floats: the same
        charge, history and failsafe to the bit, for a vehicle that draws every physics step."""
        if not dt > 0:
            return self.draw(np.array([t]), np.array([power]), np.array([dt]))
        self.charge, soc, volts, amps = discharge_one(self.charge, power, dt, self.model.battery)
        self.volts, self.amps, self.t = volts, amps, float(t)
        if math.floor(t / self.history_dt) - math.floor(self.history[-1][0] / self.history_dt) > 0:
            self.history.append((float(t), soc, volts, amps))
        f = self.failsafe
        if self.level < 2 and (soc <= f.critical_soc or f.critical_volt > 0):
            self._raise(np.array([t]), np.array([soc]), np.array([volts]))
        elif self.level < 1 and (soc <= f.low_soc or f.low_volt > 0):
            self._raise(np.array([t]), np.array([soc]), np.array([volts]))
        return self.level

    def _raise(self, t, soc, volts) -> None:
        f = self.failsafe
        for level, soc_thr, volt_thr in ((2, f.critical_soc, f.critical_volt), (1, f.low_soc, f.low_volt)):
            if self.level >= level:
                return
            hit = np.flatnonzero(soc <= soc_thr)
            first = float(t[hit[0]]) if len(hit) else float("inf")
            if volt_thr > 0:
                first = min(first, self._volt_trigger(level, t, volts, volt_thr))
            if np.isfinite(first):
                self.level, self.level_time = level, first
                return

    def _volt_trigger(self, level: int, t, volts, thr: float) -> float:
        """When the voltage had been below ``thr`` for ``low_timer`` s (inf: not yet); remembers a run that
        continues into the next draw."""
        below = volts < thr
        since = self._below.get(level)
        best = float("inf")
        for k in range(len(t)):  # runs of samples below the threshold
            if below[k]:
                since = float(t[k]) if since is None else since
                if t[k] - since >= self.failsafe.low_timer:
                    best = float(t[k])
                    break
            else:
                since = None
        self._below[level] = since
        return best

    def draw_log(self, log, t_offset: float | None = None) -> int:
        """Draw what a :class:`~leafnbv.flight.fly.FlightLog` flew: its rotor speeds, velocity and attitude per
        step (the air taken at rest: wind moves the rotor speeds, not the inflow here); its times are shifted
        by ``t_offset`` s on the battery's clock (default :attr:`paused_s`)."""
        if not len(log.t):
            return self.level
        t_offset = self.paused_s if t_offset is None else t_offset
        dt = np.diff(log.t, append=log.t[-1] + (log.t[-1] - log.t[-2] if len(log.t) > 1 else 0.0))
        power = self.model.electrical_power(log.rotor_speeds, log.velocity, thrust_axes(log.quat_xyzw))
        return self.draw(log.t + dt + t_offset, power, dt)

    def hover(self, t0: float, seconds: float) -> int:
        """Draw a still hover's power for ``seconds`` from time ``t0`` (in 0.1 s samples)."""
        if seconds <= 0:
            return self.level
        n = max(1, int(np.ceil(seconds / 0.1)))
        dt = np.full(n, seconds / n)
        return self.draw(t0 + np.cumsum(dt), np.full(n, self.model.hover_power), dt)

    @property
    def remaining_pct(self) -> int:
        """Remaining charge, whole per cent (MAVLink's battery_remaining)."""
        return int(round(100 * min(max(self.soc, 0.0), 1.0)))
