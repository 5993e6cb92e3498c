"""Closed-loop missions, reduced: every preset runs, budget and outputs hold, a crash leaves a valid partial summary."""

import json

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.config import ConfigError, load_scenario
from leafnbv.scenarios.mission.compare import compare
from leafnbv.scenarios.cli.dispatch import run_scenario

PRESETS = sorted(SCENARIOS_DIR.glob("*.toml"))
DEMO = SCENARIOS_DIR / "demo.toml"
REDUCED = {
    "mission": ["views.n_rows=3", "camera.width=160", "camera.height=90", "planner.budget=\"B1\"", "output.meshes=false"],
    "offline": ["plants.cultivars=[\"B\"]", "plants.stages=[1]", "plants.voxel=0.004", "planner.budgets=[\"B1\"]",
                "planner.oracle_time_limit=2.0", "run.workers=1"],
    "closed_loop_grid": ["plants.cultivars=[\"A\"]", "plants.stages=[5]", "planner.budgets=[\"B1\"]",
                         "planner.methods=[\"rh-cig\"]", "views.n_rows=3", "camera.width=160", "camera.height=90",
                         "plants.voxel=0.003", "run.workers=1"],
}


def test_presets_exist():
    names = {p.name for p in PRESETS}
    assert {"demo.toml", "paper_offline.toml", "closed_loop_grid.toml", "paper.toml"} <= names


@pytest.mark.parametrize("preset", PRESETS, ids=lambda p: p.name)
def test_every_preset_runs_reduced(preset, tmp_path):
    kind, _ = load_scenario(preset)
    s = run_scenario(preset, REDUCED[kind], tmp_path / "out", progress=False)
    if kind == "mission":
        assert s["status"] == "COMPLETED" and not s["partial"]
        assert s["flown_tour_m"] <= s["budget_m"] + 1e-9
        assert s["views"][0] == 0 and len(set(s["views"])) == len(s["views"]) >= 2
        assert 0 < s["f1"] <= 1
        for f in ("summary.json", "steps.csv", "reconstruction.ply", "mission.png", "mission.rrd"):
            assert (tmp_path / "out" / f).exists(), f
        rows = (tmp_path / "out" / "steps.csv").read_text().splitlines()
        assert len(rows) == s["n_views"] + 3 and rows[1].startswith("takeoff,") and rows[-1].startswith("landing,")
        for phase in ("takeoff", "landing"):  # from and back to the home pad, reported apart from the tour
            assert s[phase]["status"] == "OK" and s[phase]["flown_m"] > 0
        assert s["flown_total_m"] == pytest.approx(s["flown_tour_m"] + s["takeoff"]["flown_m"] + s["landing"]["flown_m"])
    elif kind == "closed_loop_grid":
        assert s["runs"] == s["done"] == 1
        assert "COMPLETED" in (tmp_path / "out" / "closed_loop.md").read_text()
    else:
        assert s["runs"] == s["done"] == 4
        assert "B1_20220513_a" in (tmp_path / "out" / "table_f1.md").read_text()


def test_mission_is_deterministic_and_compare_prints_both(tmp_path):
    ov = REDUCED["mission"]
    a = run_scenario(DEMO, ov + ["output.rrd=false"], tmp_path / "a", progress=False)
    b = run_scenario(DEMO, ov + ["output.rrd=false"], tmp_path / "b", progress=False)
    for k in ("views", "flown_tour_m", "f1", "reconstruction_points"):
        assert a[k] == b[k]
    table = compare([tmp_path / "a", tmp_path / "b"])
    assert "flown_tour_m" in table and table.count("COMPLETED") == 2


@pytest.mark.parametrize("raised, status", [(RuntimeError("simulated crash"), "FAILED"),
                                           (KeyboardInterrupt(), "INTERRUPTED")], ids=["crash", "ctrl-c"])
def test_a_stopped_mission_ends_in_a_final_status_keeping_what_it_saw(tmp_path, monkeypatch, raised, status):
    """Regression: a crash or Ctrl-C left summary.json saying RUNNING."""
    import leafnbv.scenarios.mission.loop as m

    real = m.fly
    calls = {"n": 0}

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise raised
        return real(*a, **k)

    monkeypatch.setattr(m, "fly", flaky)
    with pytest.raises(type(raised)):
        run_scenario(DEMO, REDUCED["mission"] + ["output.rrd=false"], tmp_path, progress=False)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == status and s["partial"] is False and s["n_views"] == 2
    assert status != "FAILED" or "simulated crash" in s["detail"]
    assert (tmp_path / "reconstruction.ply").exists() and (tmp_path / "steps.csv").read_text().count("\n") == 4


def test_a_mission_into_a_used_folder_replaces_every_output(tmp_path):
    """Regression: a failed run left the previous run's reconstruction and figure beside its own summary,
    and a temporary file from a killed write stayed for ever."""
    for name in ("reconstruction.ply", "mission.png", "mission.rrd"):
        (tmp_path / name).write_text("from an earlier run")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "leaf_007.obj").write_text("old")
    (tmp_path / ".summary.json.abc123.part.json").write_text("{")
    (tmp_path / "notes.txt").write_text("mine")
    run_scenario(DEMO, REDUCED["mission"] + ["output.rrd=false", "output.figure=false"], tmp_path, progress=False)
    assert not (tmp_path / "mission.png").exists() and not (tmp_path / "mission.rrd").exists()
    assert (tmp_path / "reconstruction.ply").read_bytes()[:3] == b"ply"
    assert not (tmp_path / "meshes" / "leaf_007.obj").exists()
    assert not list(tmp_path.glob(".*.part*"))
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_bad_scenario_values_name_the_key(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"\[planner\] method: must be one of 'attention', 'cig', 'rh-cig'"):
        load_scenario(DEMO, ['planner.method="magic"'])
    with pytest.raises(ConfigError, match=r"\[camera\]: unknown key 'widht'"):
        load_scenario(DEMO, ["camera.widht=3"])
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "mission"\n[plant]\nstage = 40\n')
    assert main(["run", str(bad)]) == 2
    assert "bad.toml [plant] stage: must be >= 1 and <= 14 (the dataset's 14 scan dates), got 40" in capsys.readouterr().err


def test_a_preset_is_found_by_name():
    kind, s = load_scenario("demo")
    assert kind == "mission" and s.plant.file.endswith("plant_A2_20220620_a.xyz")
