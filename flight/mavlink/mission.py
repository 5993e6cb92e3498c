"""A scan as a MAVLink mission, laid out as Mission Planner writes one; QGC WPL 110 files.

Item 0 is home, item 1 the take-off at the home pad, then per waypoint the
gimbal pitch, the waypoint and (at a view) an image capture, and last the
landing at the pad.  ArduPilot treats item 0 as home and never flies it;
Mission Planner writes home as line 0 and the take-off at line 1 (FACTS.md).

Items are MISSION_ITEM_INT-shaped, in the frames Mission Planner and
QGroundControl send: home in ``MAV_FRAME_GLOBAL`` (0, altitude above mean
sea level), positions in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3, altitude above
home) with x, y latitude and longitude in degE7 (1e-7 degree is ~1.1 cm, a
real quantisation at plant scale: :meth:`Home.degE7_step_m`), or in
``MAV_FRAME_LOCAL_NED`` (1: x, y north and east in metres x 1e4, z down);
items without a position (gimbal, capture) in ``MAV_FRAME_MISSION`` (2).
Yaw (waypoint param4) is a heading in degrees clockwise from north; gimbal
pitch uses ``MAV_CMD_DO_MOUNT_CONTROL`` (negative = down).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np


from leafnbv.errors import LeafnbvError
from leafnbv.flight.mavlink.frames import Home, enu_to_geodetic, enu_to_ned, yaw_enu_to_heading_deg
from leafnbv.flight.trajectory import Waypoint

# MAVLink ids (common.xml), spelled out so this module needs no pymavlink import
FRAME_GLOBAL = 0
FRAME_LOCAL_NED = 1
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
GLOBAL_FRAME_IDS = (0, 3, 5, 6, 10, 11)
CMD_NAV_WAYPOINT = 16
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_MOUNT_CONTROL = 205
CMD_IMAGE_START_CAPTURE = 2000
MOUNT_MODE_MAVLINK_TARGETING = 2


class MissionFileError(LeafnbvError, ValueError):
    """A QGC WPL file that cannot be read; names the file and line."""


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT (params 1-4 float; x, y int32 as the frame scales them; z float)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1

    def same_as(self, other: "MissionItem", tol: float = 1e-4, xy_tol: int = 0) -> bool:
        """Equal item for item (floats within ``tol``, as MAVLink carries float32; x, y within ``xy_tol``
        units: 1 allows the truncation MAVProxy applies to degrees read from a file)."""
        ints = ("seq", "frame", "command", "current", "autocontinue")
        floats = ("param1", "param2", "param3", "param4", "z")

        def close(a, b):
            return (np.isnan(a) and np.isnan(b)) or abs(a - b) <= tol * max(1.0, abs(a))

        return (all(getattr(self, k) == getattr(other, k) for k in ints)
                and abs(self.x - other.x) <= xy_tol and abs(self.y - other.y) <= xy_tol
                and all(close(getattr(self, k), getattr(other, k)) for k in floats))


def is_home_item(it: MissionItem) -> bool:
    """Item 0 as Mission Planner writes home: a NAV_WAYPOINT in a global frame at seq 0."""
    return it.seq == 0 and it.command == CMD_NAV_WAYPOINT and it.frame in (FRAME_GLOBAL, FRAME_GLOBAL_INT)


def home_item(home: Home, home_enu) -> MissionItem:
    """Home as item 0 (MAV_FRAME_GLOBAL: altitude above mean sea level), flagged current."""
    lat, lon, alt = enu_to_geodetic(np.asarray(home_enu, float), home)
    return MissionItem(0, FRAME_GLOBAL, CMD_NAV_WAYPOINT, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)),
                       z=float(home.alt + alt), current=1)


def ensure_home(items: list[MissionItem], home: MissionItem) -> list[MissionItem]:
    """``items`` with ``home`` as item 0 if they have no home line (renumbered), else unchanged."""
    if items and is_home_item(items[0]):
        return list(items)
    return [replace(home, seq=0)] + [replace(it, seq=k + 1, current=0) for k, it in enumerate(items)]


def _xyz(position_enu, home: Home, home_enu: np.ndarray, frame: int) -> tuple[int, int, float]:
    if frame == FRAME_GLOBAL_RELATIVE_ALT:
        lat, lon, alt = enu_to_geodetic(position_enu, home)
        return int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt - home_enu[2])
    n, e, d = enu_to_ned(position_enu)
    return int(round(n * 1e4)), int(round(e * 1e4)), float(d)


def build_mission(waypoints: list[Waypoint], home: Home = Home(), frame: str = "global", hold_s: float = 1.0,
                  takeoff_alt: float | None = None, is_view: list[bool] | None = None,
                  home_enu=None) -> list[MissionItem]:
    """The mission flying ``waypoints`` in order from a take-off at the home pad to a landing there.

    ``home`` is the geodetic point of the world origin; ``home_enu`` (3,) metres world the pad the vehicle
    starts and lands on (default: the ground, z = 0, below the first waypoint).  Relative altitudes are
    above the pad.  ``takeoff_alt`` metres above the pad (default: the first waypoint's).  ``is_view``
    marks the waypoints that are views (gimbal, hold ``hold_s``, capture); the others are routing points
    flown through (default: all are views).
    """
    is_view = [True] * len(waypoints) if is_view is None else list(is_view)
    fr = {"global": FRAME_GLOBAL_RELATIVE_ALT, "local": FRAME_LOCAL_NED}.get(frame)
    if fr is None:
        raise ValueError(f"frame must be 'global' or 'local', got {frame!r}")
    if not waypoints:
        raise ValueError("a mission needs at least one waypoint")
    first = np.asarray(waypoints[0].position, float)
    pad = np.array([first[0], first[1], 0.0]) if home_enu is None else np.asarray(home_enu, float)
    items: list[MissionItem] = [home_item(home, pad)]

    def add(**kw):
        items.append(MissionItem(seq=len(items), **kw))

    x0, y0, _ = _xyz(pad, home, pad, fr)
    alt = float(first[2] - pad[2] if takeoff_alt is None else takeoff_alt)
    add(frame=fr, command=CMD_NAV_TAKEOFF, x=x0, y=y0, z=alt if fr != FRAME_LOCAL_NED else -(pad[2] + alt))
    n_view = 0
    for w, view in zip(waypoints, is_view):
        if view:
            # DO_MOUNT_CONTROL: param1 pitch (deg, negative down), param7 (z) the mount mode
            add(frame=FRAME_MISSION, command=CMD_DO_MOUNT_CONTROL, param1=-float(np.degrees(w.pitch)),
                z=float(MOUNT_MODE_MAVLINK_TARGETING))
        x, y, z = _xyz(w.position, home, pad, fr)
        add(frame=fr, command=CMD_NAV_WAYPOINT, param1=hold_s if view else 0.0, param4=yaw_enu_to_heading_deg(w.yaw),
            x=x, y=y, z=z)
        if view:
            n_view += 1
            add(frame=FRAME_MISSION, command=CMD_IMAGE_START_CAPTURE, param3=1.0, param4=float(n_view))
    add(frame=fr, command=CMD_NAV_LAND, x=x0, y=y0, z=0.0 if fr != FRAME_LOCAL_NED else -float(pad[2]))
    return items


# ------------------------------------------------------------------ QGC WPL
def _scale(frame: int) -> float:
    """File units -> MISSION_ITEM_INT units of x and y: degrees -> degE7, local metres -> 1e-4 m, else as is."""
    return 1e7 if frame in GLOBAL_FRAME_IDS else 1e4 if frame == FRAME_LOCAL_NED else 1.0


def write_wpl(items: list[MissionItem], path) -> Path:
    """A QGC WPL 110 file (tab separated) that QGroundControl and Mission Planner open.

    Written here rather than with ``mavwp.MAVWPLoader.save``, which prints
    coordinates with ``%f`` (1e-6 degree, ~11 cm): too coarse for a plant.
    """
    from leafnbv.atomicio import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="ascii", newline="\n") as fh:
            fh.write("QGC WPL 110\n")
            for it in items:
                s = _scale(it.frame)
                fh.write(f"{it.seq}\t{it.current}\t{it.frame}\t{it.command}\t{it.param1:.8g}\t{it.param2:.8g}\t"
                         f"{it.param3:.8g}\t{it.param4:.8g}\t{it.x / s:.9f}\t{it.y / s:.9f}\t{it.z:.6f}\t{it.autocontinue}\n")
    return path


def read_wpl(path) -> list[MissionItem]:
    """Read a QGC WPL 110 file (our own or another tool's) with pymavlink's loader."""
    from pymavlink import mavwp

    path = Path(path)
    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except FileNotFoundError:
        raise MissionFileError(f"{path}: no such file") from None
    except Exception as exc:  # mavwp raises MAVWPError / ValueError / bare Exception for bad files
        raise MissionFileError(f"{path}: not a QGC WPL 110 mission ({exc})") from None
    out = []
    for k in range(loader.count()):
        w = loader.wp(k)
        s = _scale(w.frame)
        out.append(MissionItem(int(w.seq), int(w.frame), int(w.command), float(w.param1), float(w.param2),
                               float(w.param3), float(w.param4), int(round(w.x * s)), int(round(w.y * s)), float(w.z),
                               int(w.current), int(w.autocontinue)))
    return out
