"""A scan as a MAVLink mission: takeoff, per view gimbal + waypoint + capture, return, land; QGC WPL files.

Items are MISSION_ITEM_INT-shaped.  In the global frame
(``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``) x, y are latitude and longitude in
degE7 and z the altitude above home in metres: 1e-7 degree is ~1.1 cm, a
real quantisation at plant scale (:meth:`Home.degE7_step_m`).  In the local
variant (``MAV_FRAME_LOCAL_NED``) x, y are north and east in metres x 1e4
and z is down.  Yaw (waypoint param4) is a heading in degrees clockwise from
north; gimbal pitch uses ``MAV_CMD_DO_MOUNT_CONTROL`` (negative = down).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np


from leafnbv.errors import LeafnbvError
from leafnbv.flight.mavlink.frames import Home, enu_to_geodetic, enu_to_ned, yaw_enu_to_heading_deg
from leafnbv.flight.trajectory import Waypoint

# MAVLink ids (common.xml), spelled out so this module needs no pymavlink import
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_LOCAL_NED = 1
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

    def same_as(self, other: "MissionItem", tol: float = 1e-4) -> bool:
        """Equal item for item (floats within ``tol``, as MAVLink carries float32)."""
        ints = ("seq", "frame", "command", "x", "y", "current", "autocontinue")
        floats = ("param1", "param2", "param3", "param4", "z")
        return all(getattr(self, k) == getattr(other, k) for k in ints) and all(
            abs(getattr(self, k) - getattr(other, k)) <= tol * max(1.0, abs(getattr(self, k))) for k in floats)


def _xyz(position_enu, home: Home, frame: int) -> tuple[int, int, float]:
    if frame == FRAME_GLOBAL_RELATIVE_ALT_INT:
        lat, lon, alt = enu_to_geodetic(position_enu, home)
        return int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt)
    n, e, d = enu_to_ned(position_enu)
    return int(round(n * 1e4)), int(round(e * 1e4)), float(d)


def build_mission(waypoints: list[Waypoint], home: Home = Home(), frame: str = "global", hold_s: float = 1.0,
                  takeoff_alt: float | None = None, is_view: list[bool] | None = None) -> list[MissionItem]:
    """The mission for a scan whose first waypoint is s1; returns to s1 and lands below it.

    ``is_view`` marks the waypoints that are views (gimbal, hold, capture);
    the others are routing points flown through (default: all are views).
    """
    is_view = [True] * len(waypoints) if is_view is None else list(is_view)
    fr = {"global": FRAME_GLOBAL_RELATIVE_ALT_INT, "local": FRAME_LOCAL_NED}.get(frame)
    if fr is None:
        raise ValueError(f"frame must be 'global' or 'local', got {frame!r}")
    if not waypoints:
        raise ValueError("a mission needs at least one waypoint")
    items: list[MissionItem] = []

    def add(**kw):
        items.append(MissionItem(seq=len(items), **kw))

    first = np.asarray(waypoints[0].position, float)
    x0, y0, _ = _xyz(np.array([first[0], first[1], 0.0]), home, fr)
    alt = float(first[2] if takeoff_alt is None else takeoff_alt)
    add(frame=fr, command=CMD_NAV_TAKEOFF, x=x0, y=y0, z=alt if fr != FRAME_LOCAL_NED else -alt)
    n_view = 0
    for w, view in zip(waypoints, is_view):
        if view:
            # DO_MOUNT_CONTROL: param1 pitch (deg, negative down), param7 (z) the mount mode
            add(frame=fr, command=CMD_DO_MOUNT_CONTROL, param1=-float(np.degrees(w.pitch)),
                z=float(MOUNT_MODE_MAVLINK_TARGETING))
        x, y, z = _xyz(w.position, home, fr)
        add(frame=fr, command=CMD_NAV_WAYPOINT, param1=hold_s if view else 0.0, param4=yaw_enu_to_heading_deg(w.yaw),
            x=x, y=y, z=z)
        if view:
            n_view += 1
            add(frame=fr, command=CMD_IMAGE_START_CAPTURE, param3=1.0, param4=float(n_view))
    if not np.allclose(waypoints[-1].position, first):  # a route that does not already end at s1 returns straight
        x, y, z = _xyz(first, home, fr)
        add(frame=fr, command=CMD_NAV_WAYPOINT, param1=0.0, param4=yaw_enu_to_heading_deg(waypoints[0].yaw), x=x, y=y, z=z)
    add(frame=fr, command=CMD_NAV_LAND, x=x0, y=y0, z=0.0)
    return [replace(items[0], current=1)] + items[1:]


# ------------------------------------------------------------------ QGC WPL
def _scale(frame: int) -> float:
    return 1e7 if frame == FRAME_GLOBAL_RELATIVE_ALT_INT else 1e4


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
