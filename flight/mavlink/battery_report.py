"""The simulated vehicle's battery on the link: SYS_STATUS / BATTERY_STATUS figures and the low-battery failsafe.

A :class:`BatteryLink` attached to a :class:`~.vehicle.SimVehicle` (its
``battery``) draws the modelled battery (:class:`~leafnbv.flight.battery.BatteryMonitor`)
every physics step of a flight (rotor speeds, velocity, attitude) and, while
no leg is flown, at the hover power in the air or the avionics' draw on the
ground.  When the failsafe level rises in flight it does what the autopilot
would: a STATUSTEXT worded as ArduPilot's (``Battery 1 is low 10.49V used
1650 mAh``) and a switch to the flavour's RTL or LAND mode, which a ground
station sees in the HEARTBEAT; on the ground it only warns (ArduPilot takes
no action when disarmed on the ground).  SYS_STATUS carries voltage_battery
(mV), current_battery (cA) and battery_remaining (%); BATTERY_STATUS the
same per cell, the charge consumed (mAh), the energy consumed (hJ) and the
charge state (MAV_BATTERY_CHARGE_STATE OK / LOW / CRITICAL).
"""

from __future__ import annotations

from pymavlink import mavutil

from leafnbv.flight.battery import LEVEL_NAMES, BatteryMonitor
from leafnbv.sim.battery import electrical_power_one
from leafnbv.flight.mavlink.modes import Behaviour

mav = mavutil.mavlink
SEVERITY = {1: mav.MAV_SEVERITY_WARNING, 2: mav.MAV_SEVERITY_CRITICAL}
CHARGE_STATE = {0: mav.MAV_BATTERY_CHARGE_STATE_OK, 1: mav.MAV_BATTERY_CHARGE_STATE_LOW,
                2: mav.MAV_BATTERY_CHARGE_STATE_CRITICAL}


class BatteryLink:
    """``monitor`` drawn by the vehicle it is attached to; ``dt`` the physics step, s."""

    def __init__(self, monitor: BatteryMonitor, dt: float):
        self.monitor, self.dt = monitor, float(dt)
        self.acted = 0
        """The failsafe level already acted on."""
        self.actions: list[tuple[float, str, str]] = []
        """(time s, level, mode switched to or "warn") per failsafe event."""

    # ------------------------------------------------------------------ drawing
    def on_step(self, v, t: float, state) -> None:
        """After a physics step at vehicle time ``t`` with the body's ``state``."""
        dt = t - self.monitor.t
        if dt <= 0:
            return
        axis = state.rotation[:, 2] if state.rotation is not None else (0.0, 0.0, 1.0)
        m = self.monitor.model
        self.monitor.draw_one(t, electrical_power_one(state.rotor_speeds, m.vehicle, m.power, state.velocity, axis), dt)
        self._check(v)

    def on_idle(self, v) -> None:
        """While no leg is flown: hover power in the air, the avionics on the ground, up to vehicle time ``v.t``."""
        dt = v.t - self.monitor.t
        if dt <= 0:
            return
        m = self.monitor.model
        p = m.hover_power if not v.landed else m.power.avionics_w
        self.monitor.draw_one(v.t, p, dt)
        self._check(v)

    def _check(self, v) -> None:
        mon = self.monitor
        if mon.level <= self.acted:
            return
        self.acted = mon.level
        action = mon.failsafe.action(mon.level) if not v.landed else "none"
        v.statustext(SEVERITY[mon.level], f"Battery 1 is {LEVEL_NAMES[mon.level]} {mon.volts:.2f}V used "
                                          f"{1000 * mon.charge.drawn_ah:.0f} mAh")
        role = {"rtl": Behaviour.RTL, "land": Behaviour.LAND}.get(action)
        if role is None or v.behaviour == role:
            self.actions.append((v.t, LEVEL_NAMES[mon.level], "warn" if role is None else v.mode.name))
            return
        mode = v.flavour.for_role(role)
        v.set_mode(mode)
        v.statustext(SEVERITY[mon.level], f"Battery failsafe: {mode.name}")
        self.actions.append((v.t, LEVEL_NAMES[mon.level], mode.name))

    # ------------------------------------------------------------------ reporting
    def sys_status(self) -> tuple[int, int, int]:
        """(voltage_battery mV, current_battery cA, battery_remaining %) for SYS_STATUS."""
        mon = self.monitor
        return int(round(1000 * mon.volts)), int(round(100 * mon.amps)), mon.remaining_pct

    def send_status(self, m) -> None:
        """BATTERY_STATUS (id 0, all cells equal: the model is a pack)."""
        mon = self.monitor
        cells = mon.model.battery.cells
        per_cell = int(round(1000 * mon.volts / cells))
        volts = [per_cell] * cells + [65535] * (10 - cells)  # UINT16_MAX: no such cell
        m.battery_status_send(0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 32767, volts,
                              int(round(100 * mon.amps)), int(round(1000 * mon.charge.drawn_ah)),
                              int(round(mon.charge.drawn_wh * 36.0)), mon.remaining_pct, 0,
                              CHARGE_STATE[mon.level])

    def summary(self) -> dict:
        mon = self.monitor
        return {"soc_end": mon.soc, "volts_end": mon.volts, "drawn_wh": mon.drawn_wh,
                "drawn_mah": 1000 * mon.charge.drawn_ah, "failsafe_level": LEVEL_NAMES[mon.level],
                "failsafe_actions": [{"t": t, "level": lv, "action": a} for t, lv, a in self.actions]}
