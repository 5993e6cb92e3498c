"""fly-route on the bundled plant: a routed leg, planned vs flown, the recording, bad input."""

import json

import pytest

import numpy as np

from leafnbv.flight.routing import min_clearance
from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.cli.plant_jobs import BUNDLED_PLANT
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.mission.geometry import mission_geometry
from leafnbv.scenarios.viz.readback import read_recording
from leafnbv.scenarios.viz.rerun import entity_rows
from leafnbv.sim.plant.io import read_plant


def test_cross_column_leg_is_routed_clear_of_the_plant():
    geo = mission_geometry(MissionScenario(), read_plant(BUNDLED_PLANT))
    plan = geo.route([3, 19])
    path = np.vstack([leg.start.position for leg in plan.legs] + [plan.legs[-1].end.position])
    assert len(plan.legs) > 1  # the 0 deg -> 90 deg chord cuts the plant
    ends = np.vstack([plan.stops[0].position, plan.stops[-1].position])
    need = min(geo.routing.clearance, 0.95 * geo.obstacle.tree.query(ends)[0].min())
    assert min_clearance(path, geo.obstacle) >= need - 1e-9
    assert plan.planned_length > geo.chord(3, 19)


@pytest.mark.slow
def test_fly_route_reports_and_records(tmp_path, capsys):
    rrd = tmp_path / "f.rrd"
    assert main(["--json", "fly-route", str(BUNDLED_PLANT), "--views", "0,5", "--rrd", str(rrd)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "OK" and s["views"] == [0, 5]
    assert s["planned_m"] <= s["flown_m"] < 1.1 * s["planned_m"]
    assert s["max_tracking_error_m"] < 0.02
    rows = entity_rows(rrd)
    assert rows["/world/vehicle"] > 10 and "/world/flown_path" in rows and "/world/reference_path" in rows
    c = read_recording(rrd)
    assert [v.origin for v in c.views_of("3D")] == ["/world"]
    assert c.panels["time_panel"]["TimePanelBlueprint:timeline"] == "sim_time"
    assert c.entities["/world/vehicle"].timelines >= {"sim_time"}


def test_bad_views_are_one_error_line(capsys):
    assert main(["fly-route", str(BUNDLED_PLANT), "--views", "0,99"]) == 2
    assert "0..23" in capsys.readouterr().err
    assert main(["fly-route", str(BUNDLED_PLANT), "--views", "a,b"]) == 2
