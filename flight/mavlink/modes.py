"""Flight modes of the two autopilot flavours a ground station knows: ArduCopter and PX4.

A HEARTBEAT carries the autopilot (``MAV_AUTOPILOT_ARDUPILOTMEGA`` = 3 or
``MAV_AUTOPILOT_PX4`` = 12) and a ``custom_mode`` whose meaning depends on it:

* ArduCopter numbers its modes (``Copter::Mode::Number`` in ArduPilot's
  ``ArduCopter/mode.h``: STABILIZE 0, ALT_HOLD 2, AUTO 3, GUIDED 4, LOITER 5,
  RTL 6, LAND 9, POSHOLD 16, BRAKE 17); ``MAV_CMD_DO_SET_MODE`` carries the
  number in param2.
* PX4 packs a main mode and a sub mode into ``custom_mode`` as bytes 2 and 3
  (``px4_custom_mode.h``: main MANUAL 1, ALTCTL 2, POSCTL 3, AUTO 4,
  OFFBOARD 6, STABILIZED 7; AUTO sub modes TAKEOFF 2, LOITER 3, MISSION 4,
  RTL 5, LAND 6); ``MAV_CMD_DO_SET_MODE`` carries main in param2 and sub in
  param3.

Each mode maps to what our simulated vehicle does in it (:class:`Behaviour`),
so one vehicle serves either flavour and one ground side drives either.
This module needs no pymavlink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1


class Behaviour(str, Enum):
    """What the vehicle does in a mode."""

    MANUAL = "manual"
    """Pilot-stick modes: there is no pilot here, so only allowed on the ground."""
    HOLD = "hold"
    """Stop and hold position (LOITER, POSHOLD, PX4 HOLD / POSCTL)."""
    BRAKE = "brake"
    """Stop as hard as possible and hold (ArduCopter BRAKE)."""
    MISSION = "mission"
    GUIDED = "guided"
    """Fly to targets a ground station sends (ArduCopter GUIDED, PX4 OFFBOARD)."""
    TAKEOFF = "takeoff"
    RTL = "rtl"
    LAND = "land"


@dataclass(frozen=True)
class Mode:
    name: str
    custom_mode: int
    """As in HEARTBEAT.custom_mode."""
    behaviour: Behaviour


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's custom_mode: main mode in byte 2, sub mode in byte 3."""
    return (main << 16) | (sub << 24)


@dataclass(frozen=True)
class Flavour:
    """One autopilot's conventions: its id in HEARTBEAT, its modes, and which mode plays each role."""

    name: str
    autopilot: int
    modes: tuple[Mode, ...]
    boot_mode: str
    roles: dict
    """Behaviour -> the mode name a ground station picks for it."""

    def mode(self, name: str) -> Mode:
        for m in self.modes:
            if m.name == name:
                return m
        raise ValueError(f"{self.name} has no mode {name!r} (modes: {', '.join(m.name for m in self.modes)})")

    def by_custom(self, custom_mode: int) -> Mode | None:
        for m in self.modes:
            if m.custom_mode == custom_mode:
                return m
        return None

    def for_role(self, behaviour: Behaviour) -> Mode:
        return self.mode(self.roles[behaviour])

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE that select ``mode`` on this autopilot."""
        if self.autopilot == MAV_AUTOPILOT_PX4:
            return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float((mode.custom_mode >> 16) & 0xFF), \
                float((mode.custom_mode >> 24) & 0xFF)
        return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mode.custom_mode), 0.0

    def decode_set_mode(self, param1: float, param2: float, param3: float) -> Mode | None:
        """The mode MAV_CMD_DO_SET_MODE (or SET_MODE) asks for, None if it names none of ours."""
        if not all(map(math.isfinite, (param1, param2))) or not int(param1) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.autopilot == MAV_AUTOPILOT_PX4:
            main, sub = int(param2), int(param3) if math.isfinite(param3) else 0
            m = self.by_custom(px4_custom_mode(main, sub))
            if m is None and main == 4 and sub == 0:  # AUTO without a sub mode: PX4 takes it as HOLD
                m = self.by_custom(px4_custom_mode(4, 3))
            return m
        return self.by_custom(int(param2))


B = Behaviour
ARDUPILOT = Flavour(
    "ardupilot", MAV_AUTOPILOT_ARDUPILOTMEGA,
    (Mode("STABILIZE", 0, B.MANUAL), Mode("ALT_HOLD", 2, B.MANUAL), Mode("AUTO", 3, B.MISSION),
     Mode("GUIDED", 4, B.GUIDED), Mode("LOITER", 5, B.HOLD), Mode("RTL", 6, B.RTL), Mode("LAND", 9, B.LAND),
     Mode("POSHOLD", 16, B.HOLD), Mode("BRAKE", 17, B.BRAKE)),
    boot_mode="STABILIZE",
    roles={B.MISSION: "AUTO", B.GUIDED: "GUIDED", B.HOLD: "LOITER", B.BRAKE: "BRAKE", B.RTL: "RTL",
           B.LAND: "LAND", B.TAKEOFF: "GUIDED", B.MANUAL: "STABILIZE"},
)
PX4 = Flavour(
    "px4", MAV_AUTOPILOT_PX4,
    (Mode("MANUAL", px4_custom_mode(1), B.MANUAL), Mode("ALTCTL", px4_custom_mode(2), B.MANUAL),
     Mode("POSCTL", px4_custom_mode(3), B.HOLD), Mode("STABILIZED", px4_custom_mode(7), B.MANUAL),
     Mode("AUTO.TAKEOFF", px4_custom_mode(4, 2), B.TAKEOFF), Mode("AUTO.LOITER", px4_custom_mode(4, 3), B.HOLD),
     Mode("AUTO.MISSION", px4_custom_mode(4, 4), B.MISSION), Mode("AUTO.RTL", px4_custom_mode(4, 5), B.RTL),
     Mode("AUTO.LAND", px4_custom_mode(4, 6), B.LAND), Mode("OFFBOARD", px4_custom_mode(6), B.GUIDED)),
    boot_mode="AUTO.LOITER",
    roles={B.MISSION: "AUTO.MISSION", B.GUIDED: "OFFBOARD", B.HOLD: "AUTO.LOITER", B.BRAKE: "AUTO.LOITER",
           B.RTL: "AUTO.RTL", B.LAND: "AUTO.LAND", B.TAKEOFF: "AUTO.TAKEOFF", B.MANUAL: "MANUAL"},
)
FLAVOURS = {"ardupilot": ARDUPILOT, "px4": PX4}


def flavour_of(autopilot: int) -> Flavour:
    """The flavour a HEARTBEAT's ``autopilot`` field announces: ArduPilot's for ``ARDUPILOTMEGA``, PX4's
    for anything else.  MAVSDK's own autopilot-side server plugins announce ``MAV_AUTOPILOT_GENERIC`` (0)
    and use PX4's mode numbers (seen on the wire with mavsdk 4.1: custom_mode 0x03040000, AUTO.LOITER)."""
    return ARDUPILOT if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else PX4
