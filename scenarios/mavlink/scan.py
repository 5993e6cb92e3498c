"""A scenario's planned scan as routed waypoints, its home pad and geofence, and ``leafnbv mavlink export``.

The scan is the scenario's planner run offline on its own model source and
visibility model over routed costs (the same candidates, vehicle and routes
a mission flies: :mod:`~leafnbv.scenarios.mission.preplanned`), its
closed tour turned into body waypoints: every routing point a waypoint to
fly through, every view one to hold at and capture.  The mission a
mission's vehicle flies starts and ends on the home pad beside the plant
(:meth:`~leafnbv.scenarios.mission.geometry.MissionGeometry.takeoff`): the
take-off climbs to above the pad, the route from there to s1 and back is
routed round the plant as every other leg, and the landing descends from
above the pad.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from leafnbv.flight.mavlink.frames import Home
from leafnbv.flight.mavlink.items import Geofence
from leafnbv.flight.mavlink.mission import build_mission, write_wpl
from leafnbv.flight.trajectory import Waypoint
from leafnbv.scenarios.config.mission import MissionScenario, load_scenario
from leafnbv.scenarios.mission.geometry import MissionGeometry
from leafnbv.scenarios.mission.preplanned import preplan_tour
from leafnbv.scenarios.config.plants import load_cloud


@dataclass(frozen=True, eq=False)
class Scan:
    """A planned scan: ``points`` the body waypoints from above the home pad through s1, the tour and s1 back
    to above the pad, ``is_view[k]`` whether point k is a view (hold and capture) or a routing point,
    ``sequence`` the views in order, and the geometry planned on."""

    points: tuple[Waypoint, ...]
    is_view: tuple[bool, ...]
    sequence: tuple[int, ...]
    geo: MissionGeometry


def plan_scan(s: MissionScenario, cloud) -> Scan:
    """The scenario's planned closed tour (:func:`~leafnbv.scenarios.mission.preplanned.preplan_tour`: its
    ``planner.model`` and ``visibility.model``, routed costs) as routed waypoints."""
    tour = preplan_tour(s, cloud)
    geo, seq = tour.geo, list(tour.sequence)
    route = geo.route(seq + [seq[0]])
    up, down = geo.takeoff(), geo.landing()
    # above the pad (where NAV_TAKEOFF ends), the routed way to s1, the tour, the way back to above the pad;
    # the climb before and the descent after are the take-off's and the landing's own
    points, is_view = [], []
    for leg in up.legs[:-1]:
        points.append(Waypoint(leg.end.position, leg.end.yaw, leg.end.pitch))
        is_view.append(False)
    points.append(route.stops[0])
    is_view.append(True)
    for k, leg in enumerate(route.legs):
        points.append(Waypoint(leg.end.position, leg.end.yaw, leg.end.pitch))
        is_view.append(k in route.stop_leg_end)
    is_view[-1] = False  # back at s1: no second capture
    for leg in down.legs[:-1]:
        points.append(Waypoint(leg.end.position, leg.end.yaw, leg.end.pitch))
        is_view.append(False)
    return Scan(tuple(points), tuple(is_view), tuple(seq), geo)


def origin_of(s: MissionScenario) -> Home:
    """The geodetic point of the world origin, from the scenario's ``[mavlink]`` section."""
    m = s.mavlink
    return Home(m.home_lat, m.home_lon, m.home_alt)


def home_of(scan: Scan) -> np.ndarray:
    """(3,) metres world: the home pad the vehicle starts from and lands on, on the ground beside the plant
    (``[pad]``, the mission's pad)."""
    pad = scan.geo.pad.position
    return np.array([pad[0], pad[1], scan.geo.ground_z], float)


def rtl_alt_of(s: MissionScenario, scan: Scan, home_enu) -> float:
    """Metres above home an RTL climbs to: over the top of what routing keeps clear of (the true plant and
    scene with ``routing.obstacle = "truth"``, even when the planner planned on a smaller prior) by the routing
    and RTL clearances."""
    top = max(float(scan.geo.model.points[:, 2].max()), float(scan.geo.obstacle.tree.data[:, 2].max()))
    return top + s.routing.clearance + s.mavlink.rtl_clearance - float(home_enu[2])


def geofence_of(s: MissionScenario, scan: Scan, home_enu) -> Geofence:
    """The cylinder around the plant holding every candidate view, the scan, home and the RTL altitude,
    widened by ``[mavlink] geofence_margin``."""
    pts = np.array([w.position for w in scan.geo.waypoints] + [p.position for p in scan.points] + [home_enu], float)
    centre = np.asarray(scan.geo.cands.centre[:2], float)
    margin = s.mavlink.geofence_margin
    radius = float(np.hypot(*(pts[:, :2] - centre).T).max()) + margin
    top = max(float(pts[:, 2].max()), float(home_enu[2]) + rtl_alt_of(s, scan, home_enu))
    return Geofence((float(centre[0]), float(centre[1])), radius, float(home_enu[2]) - 0.01, top + margin)


def scan_mission(s: MissionScenario, cloud, frame: str = "global"):
    """``(scan, home_enu, items)``: the planned scan and its mission, home at item 0, take-off at 1."""
    scan = plan_scan(s, cloud)
    home_enu = home_of(scan)
    items = build_mission(list(scan.points), origin_of(s), frame, is_view=list(scan.is_view), home_enu=home_enu)
    return scan, home_enu, items


def export(scenario_path, out: Path, frame: str = "global", overrides=()) -> dict:
    """Write the planned scan as a QGC WPL 110 mission as Mission Planner writes one (home on line 0)."""
    _, s = load_scenario(scenario_path, overrides)
    scan, home_enu, items = scan_mission(s, load_cloud(s.plant), frame)
    write_wpl(items, out)
    north, east = origin_of(s).degE7_step_m()
    return {"file": str(out), "items": len(items), "views": list(scan.sequence), "frame": frame,
            "home_enu_m": [round(float(v), 4) for v in home_enu],
            "degE7_step_north_mm": round(north * 1e3, 2), "degE7_step_east_mm": round(east * 1e3, 2)}
