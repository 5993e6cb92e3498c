"""A scenario's planned scan as routed waypoints, and ``leafnbv mavlink export``: the scan as a QGC WPL 110 file.

The scan is the scenario's planner run offline on HPR visibility over
routed costs (the same candidates, vehicle and routes a mission flies), its
closed tour turned into body waypoints: every routing point a waypoint to
fly through, every view one to hold at and capture.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from leafnbv.flight.mavlink.frames import Home
from leafnbv.flight.mavlink.mission import build_mission, write_wpl
from leafnbv.flight.trajectory import Waypoint
from leafnbv.scenarios.config.mission import MissionScenario, load_scenario
from leafnbv.scenarios.mission.geometry import MissionGeometry, mission_geometry
from leafnbv.scenarios.mission.run import load_cloud


@dataclass(frozen=True, eq=False)
class Scan:
    """A planned scan: ``points`` the body waypoints from s1 back to s1, ``is_view[k]`` whether point k is a
    view (hold and capture) or a routing point, ``sequence`` the views in order, and the geometry planned on."""

    points: tuple[Waypoint, ...]
    is_view: tuple[bool, ...]
    sequence: tuple[int, ...]
    geo: MissionGeometry


def plan_scan(s: MissionScenario, cloud) -> Scan:
    """The scenario's planned closed tour as routed waypoints."""
    from leafnbv.planner.methods import make_policy
    from leafnbv.planner.policies import PlanningProblem, plan
    from leafnbv.planner.views import budgets
    from leafnbv.planner.visibility import HPRVisibility

    geo = mission_geometry(s, cloud)
    model, cands = geo.model, geo.cands
    vis = HPRVisibility(model.points, s.visibility.radius, plant_key=model.digest())
    problem = PlanningProblem(model.points, model.leaf_index, cands, tuple(vis.visible(v) for v in cands.views),
                              budgets(cands.radius)[s.planner.budget], dist=geo.routed)
    seq = list(plan(problem, make_policy(s.planner.method, s.planner.window, s.planner.scoring)).sequence)
    route = geo.route(seq + [seq[0]])
    points, is_view = [route.stops[0]], [True]
    for k, leg in enumerate(route.legs):
        points.append(Waypoint(leg.end.position, leg.end.yaw, leg.end.pitch))
        is_view.append(k in route.stop_leg_end)
    is_view[-1] = False  # back at s1: no second capture
    return Scan(tuple(points), tuple(is_view), tuple(seq), geo)


def export(scenario_path, out: Path, frame: str = "global", home: Home = Home(), overrides=()) -> dict:
    """Write the planned scan as a QGC WPL 110 mission."""
    _, s = load_scenario(scenario_path, overrides)
    scan = plan_scan(s, load_cloud(s.plant))
    items = build_mission(list(scan.points), home, frame, is_view=list(scan.is_view))
    write_wpl(items, out)
    north, east = home.degE7_step_m()
    return {"file": str(out), "items": len(items), "views": list(scan.sequence), "frame": frame,
            "degE7_step_north_mm": round(north * 1e3, 2), "degE7_step_east_mm": round(east * 1e3, 2)}
