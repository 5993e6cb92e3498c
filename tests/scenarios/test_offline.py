"""The offline sweep on a reduced scenario: outputs, resume, determinism, scenario validation."""


import pytest

from leafnbv.scenarios.config.offline import ConfigError, load_offline, parse_offline
from leafnbv.scenarios.offline.runner import collect, run_offline
from leafnbv.scenarios.report.tables import write_reports

SMALL = {
    "plants": {"cultivars": ["B"], "stages": [1], "voxel": 0.004},
    "planner": {"budgets": ["B1", "B2"], "oracle_time_limit": 5.0},
    "run": {"workers": 1},
}


def test_sweep_outputs_resume_and_determinism(tmp_path):
    s = parse_offline(SMALL)
    rows = run_offline(s, tmp_path / "a", progress=False)
    assert len(rows) == 2 * 4
    for r in rows:
        assert r["tour_length_m"] <= r["budget_m"] + 1e-9
        assert r["sequence"][0] == r["sequence"][0] and len(set(r["sequence"])) == r["views"]
        assert 0.0 < r["f1"] <= 1.0 and r["precision"] == 1.0  # offline R is a subset of G
    by = {(r["budget"], r["method"]): r for r in rows}
    for b in ("B1", "B2"):
        assert by[(b, "oracle")]["covered_leaf_points"] >= max(by[(b, m)]["covered_leaf_points"] for m in ("attention", "cig", "rh-cig"))
    assert by[("B2", "rh-cig")]["covered_leaf_points"] >= by[("B1", "rh-cig")]["covered_leaf_points"] * 0.99
    # resume: a rerun finds everything on disk and changes nothing
    files = sorted((tmp_path / "a" / "runs").glob("*.json"))
    stamps = [f.stat().st_mtime_ns for f in files]
    files[0].unlink()  # as if the sweep had been stopped before this run
    again = run_offline(s, tmp_path / "a", progress=False)
    assert len(again) == 8
    assert [f.stat().st_mtime_ns for f in files[1:]] == stamps[1:]
    # determinism: a fresh sweep gives the same numbers
    fresh = run_offline(s, tmp_path / "b", progress=False)
    strip = lambda rs: [{k: v for k, v in r.items() if not k.startswith("seconds") and k != "oracle"} for r in rs]
    assert strip(fresh) == strip(collect(tmp_path / "a"))
    files = write_reports(fresh, tmp_path / "b")
    table = (tmp_path / "b" / "table_f1.md").read_text()
    assert "B1_20220513_a" in table and "**mean B1**" in table
    assert (tmp_path / "b" / "f1_vs_stage.png").stat().st_size > 1000
    assert (tmp_path / "b" / "runs.csv").read_text().count("\n") == 9


@pytest.mark.parametrize("data, message", [
    ({"planner": {"windw": 3}}, r"\[planner\]: unknown key 'windw'"),
    ({"planner": {"methods": ["cig", "magic"]}}, "unknown method 'magic'"),
    ({"planner": {"window": "three"}}, "'window' must be int"),
    ({"plants": {"stages": [0]}}, "stage 0 outside"),
    ({"views": {"n_rows": 0}}, r"\[views\]: n_columns and n_rows"),
    ({"extra": {}}, r"unknown section \[extra\]"),
    ({"visibility": {"model": "raytrace"}}, "'model' must be 'hpr' or 'render'"),
])
def test_bad_scenarios_name_the_key(data, message):
    with pytest.raises(ConfigError, match=message):
        parse_offline(data, "s.toml")


def test_paper_preset_loads_with_overrides(tmp_path):
    s = load_offline("scenarios/paper.toml", ["planner.window=2", "plants.stages=[3, 4]"])
    assert s.planner.window == 2 and s.plants.stages == (3, 4)
    assert s.views.n_columns * s.views.n_rows == 24 and s.visibility.radius == 50.0
    with pytest.raises(ConfigError, match="no such scenario"):
        load_offline(tmp_path / "missing.toml")


def test_rendered_visibility_sweep(tmp_path):
    s = parse_offline({**SMALL, "visibility": {"model": "render"}, "planner": {"budgets": ["B1"], "methods": ["rh-cig"]}})
    rows = run_offline(s, tmp_path, progress=False)
    assert len(rows) == 1 and rows[0]["tour_length_m"] <= rows[0]["budget_m"] + 1e-9
    hpr = run_offline(parse_offline({**SMALL, "planner": {"budgets": ["B1"], "methods": ["rh-cig"]}}), tmp_path / "h", progress=False)
    assert rows[0]["reference_points"] != hpr[0]["reference_points"]  # a different G: what the camera sees
