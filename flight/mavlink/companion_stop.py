"""What ends a companion computer's authority over the vehicle (shared by its link and its camera client)."""

from __future__ import annotations

import math

from leafnbv.errors import LeafnbvError
from leafnbv.flight.mavlink.modes import Behaviour


class CompanionStopped(LeafnbvError, RuntimeError):
    """The companion stopped commanding: ``why`` is one of "link lost", "taken over", "failsafe", "crashed",
    "capture lost", "refused"; the message says what happened."""

    def __init__(self, why: str, detail: str):
        super().__init__(detail)
        self.why, self.detail = why, detail


def authority_lost(tel, expected_mode: int | None, flavour, link_timeout: float, low_battery: float,
                   wall_now: float) -> CompanionStopped | None:
    """What in the telemetry ``tel`` (a :class:`~.companion_telemetry.Telemetry`) ends the companion's authority at
    the monotonic wall time ``wall_now`` (s), if anything: no HEARTBEAT for ``link_timeout`` s, a crash
    STATUSTEXT, a mode other than ``expected_mode`` (the custom_mode the companion asked for, None: no check)
    named through ``flavour`` (a battery failsafe when SYS_STATUS is at or below ``low_battery`` percent or a
    STATUSTEXT says so), or disarming."""
    if wall_now - tel.heartbeat_wall > link_timeout:
        return CompanionStopped("link lost", f"no HEARTBEAT from the autopilot for {link_timeout:.0f} s: "
                                "the link is lost; the companion stopped commanding")
    crash = [t for s, t in tel.statustexts if s <= 2 and "crash" in t]
    if crash:
        return CompanionStopped("crashed", f"the autopilot reports {crash[-1]!r}")
    if expected_mode is not None and tel.custom_mode != expected_mode:
        mode = flavour.by_custom(tel.custom_mode) if flavour else None
        name = mode.name if mode else str(tel.custom_mode)
        low = 0 <= tel.battery_remaining <= low_battery
        battery = [t for _, t in tel.statustexts if "batt" in t.lower()]
        if mode is not None and mode.behaviour in (Behaviour.RTL, Behaviour.LAND) and (low or battery):
            why = f"battery {tel.battery_remaining} %" if low else battery[-1]
            return CompanionStopped("failsafe", f"low-battery failsafe: the autopilot switched to {name} ({why}); "
                                    "the companion stopped commanding")
        if mode is not None and flavour.name == "px4" and mode.name == "POSCTL" and any(
                "offboard" in t.lower() for _, t in tel.statustexts):
            return CompanionStopped("failsafe", f"the autopilot left OFFBOARD for {name}: "
                                    f"{[t for _, t in tel.statustexts if 'offboard' in t.lower()][-1]}")
        return CompanionStopped("taken over", f"the mode changed to {name} without the companion asking "
                                "(a pilot or ground station took over); the companion stopped commanding")
    if expected_mode is not None and not tel.armed and tel.heartbeat_wall > -math.inf:
        return CompanionStopped("taken over", "the vehicle was disarmed without the companion asking")
    return None
