"""The demo scenario, reduced, dry-run over MAVLink against the simulated vehicle in lockstep; export."""

import json

import pytest

from leafnbv.flight.mavlink.mission import (CMD_NAV_LAND, CMD_NAV_TAKEOFF, FRAME_GLOBAL, is_home_item, read_wpl)
from leafnbv.scenarios.cli.main import main

REDUCED = ["--set", "views.n_rows=3", "--set", 'planner.budget="B1"', "--set", "camera.width=160", "--set", "camera.height=90"]


@pytest.mark.slow
@pytest.mark.parametrize("flavour,loss", [("ardupilot", "0.1"), ("px4", "0")])
def test_dry_run_flies_the_whole_mission(tmp_path, capsys, flavour, loss):
    """Our ground side reads the flavour from the HEARTBEAT and starts the mission in that autopilot's
    modes; the vehicle takes off from the pad, flies the scan and lands on the pad."""
    out = tmp_path / "dry"
    assert main(["--json", "mavlink", "dry-run", "demo", "--out", str(out), "--loss", loss, "--flavour", flavour,
                 *REDUCED]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["flavour"] == flavour and s["autopilot"] == (3 if flavour == "ardupilot" else 12)
    assert s["uploaded_equals_downloaded"] is True
    # ArduPilot never flies item 0 (home); PX4 reaches it at once (it is where the vehicle stands)
    assert s["items_reached"] == s["items_to_fly"] == s["mission_items"] - (flavour == "ardupilot")
    assert s["vehicle_status"] == "COMPLETED" and s["last_item_reached"]
    assert s["captures_made"] == len(s["views"])
    assert s["flown_path_vehicle_m"] >= s["planned_path_m"] * 0.99 + 2 * 0.06  # plus take-off and landing
    if loss != "0":
        assert s["faults"]["ground"]["dropped"] > 0 and s["faults"]["vehicle"]["dropped"] > 0
    assert (out / "dry_run.tlog").stat().st_size > 1000
    assert len(read_wpl(out / "mission.waypoints")) == s["mission_items"]


def test_export_writes_a_wpl_as_mission_planner_does(tmp_path, capsys):
    f = tmp_path / "scan.waypoints"
    assert main(["--json", "mavlink", "export", "demo", "-o", str(f), *REDUCED]) == 0
    s = json.loads(capsys.readouterr().out)
    lines = f.read_text().splitlines()
    assert lines[0] == "QGC WPL 110" and s["items"] == len(read_wpl(f)) == len(lines) - 1
    items = read_wpl(f)
    assert is_home_item(items[0]) and items[0].frame == FRAME_GLOBAL and items[0].current == 1
    assert items[1].command == CMD_NAV_TAKEOFF and items[-1].command == CMD_NAV_LAND
    assert abs(items[0].z - 30.0) < 0.01  # home altitude above mean sea level: [mavlink] home_alt + the ground
    assert (items[1].x, items[1].y) == (items[0].x, items[0].y) == (items[-1].x, items[-1].y)  # the pad
    assert 10 < s["degE7_step_north_mm"] < 12
