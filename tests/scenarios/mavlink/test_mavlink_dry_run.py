"""The demo scenario, reduced, dry-run over MAVLink against the simulated vehicle in lockstep; export."""

import json

from leafnbv.flight.mavlink.mission import read_wpl
from leafnbv.scenarios.cli.main import main

REDUCED = ["--set", "views.n_rows=3", "--set", 'planner.budget="B1"', "--set", "camera.width=160", "--set", "camera.height=90"]


def test_dry_run_flies_the_whole_mission(tmp_path, capsys):
    out = tmp_path / "dry"
    assert main(["--json", "mavlink", "dry-run", "demo", "--out", str(out), "--loss", "0.1", *REDUCED]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["uploaded_equals_downloaded"] is True
    assert s["items_reached"] == s["mission_items"] and s["vehicle_status"] == "COMPLETED"
    assert s["captures_made"] == len(s["views"])
    assert s["flown_path_vehicle_m"] >= s["planned_path_m"] * 0.99
    assert s["faults"]["ground"]["dropped"] > 0 and s["faults"]["vehicle"]["dropped"] > 0
    assert (out / "dry_run.tlog").stat().st_size > 1000
    assert len(read_wpl(out / "mission.waypoints")) == s["mission_items"]


def test_export_writes_a_wpl(tmp_path, capsys):
    f = tmp_path / "scan.waypoints"
    assert main(["--json", "mavlink", "export", "demo", "-o", str(f), *REDUCED]) == 0
    s = json.loads(capsys.readouterr().out)
    assert f.read_text().startswith("QGC WPL 110") and s["items"] == len(read_wpl(f))
    assert 10 < s["degE7_step_north_mm"] < 12
