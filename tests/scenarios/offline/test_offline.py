"""The offline grid on a reduced scenario, through the one grid engine: outputs, resume, determinism, validation."""

import json
import shutil

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.config.offline import ConfigError, load_offline, parse_offline
from leafnbv.scenarios.sweep.driver import finished_records, paper_row, run_grid
from leafnbv.scenarios.sweep.spec import load_sweep
from leafnbv.scenarios.sweep.store import ResultStore, result_file

SMALL = ['plants.cultivars=["B"]', "plants.stages=[1]", "plants.voxel=0.008", 'planner.budgets=["B1", "B2"]',
         "planner.oracle_time_limit=5.0", "run.workers=1"]
PAPER = SCENARIOS_DIR / "paper_offline.toml"


def _rows(out, overrides=SMALL):
    return [paper_row(r) for r in finished_records(load_sweep(PAPER, overrides), out)]


@pytest.mark.slow
def test_grid_outputs_resume_and_determinism(tmp_path):
    r = run_grid(PAPER, tmp_path / "a", SMALL, progress=False)
    assert r["runs"] == r["done"] == 2 * 4 and r["ran"] == 8
    rows = _rows(tmp_path / "a")
    for row in rows:
        assert row["tour_length_m"] <= row["budget_m"] + 1e-9
        assert row["sequence"][0] == 0 and len(set(row["sequence"])) == row["views"]  # s1 = (column 0, row 0) first
        assert 0.0 < row["f1"] <= 1.0 and row["precision"] == 1.0  # offline R is a subset of G
    by = {(row["budget"], row["method"]): row for row in rows}
    for b in ("B1", "B2"):
        best = max(by[(b, m)]["covered_leaf_points"] for m in ("attention", "cig", "rh-cig"))
        assert by[(b, "oracle")]["covered_leaf_points"] >= best
    assert by[("B2", "rh-cig")]["covered_leaf_points"] >= by[("B1", "rh-cig")]["covered_leaf_points"] * 0.99
    # resume: a rerun finds every run in the store and computes nothing
    stamps = {row["id"]: result_file(tmp_path / "a", row["id"]).stat().st_mtime_ns for row in rows}
    again = run_grid(PAPER, tmp_path / "a", SMALL, progress=False)
    assert again["ran"] == 0 and again["done"] == 8
    assert {i: result_file(tmp_path / "a", i).stat().st_mtime_ns for i in stamps} == stamps
    # determinism: a fresh grid gives the same numbers.  The oracle is bounded by wall time
    # (oracle_time_limit): on a loaded machine it may stop at its incumbent, so its rows are compared only
    # where both grids solved it to optimality; every heuristic row is compared
    run_grid(PAPER, tmp_path / "b", SMALL, progress=False)
    optimal = lambda r: r["method"] != "oracle" or r["oracle"]["status"] == "optimal"
    strip = lambda rs: {x["id"]: {k: v for k, v in x.items() if not k.startswith("seconds") and k != "oracle"}
                        for x in rs}
    a, b = strip(rows), strip(_rows(tmp_path / "b"))
    both = {i for i in a if optimal(next(r for r in rows if r["id"] == i))} & \
        {r["id"] for r in _rows(tmp_path / "b") if optimal(r)}
    assert sum(a[i]["method"] != "oracle" for i in both) == 6
    assert {i: b[i] for i in both} == {i: a[i] for i in both}
    table = (tmp_path / "b" / "table_f1.md").read_text()
    assert "B1_20220513_a" in table and "**mean B1**" in table
    assert (tmp_path / "b" / "f1_vs_stage.png").stat().st_size > 1000
    assert (tmp_path / "b" / "runs.csv").read_text().count("\n") == 9
    assert "| B1 | B1 |" in (tmp_path / "b" / "paper_comparison.md").read_text()


ONE = SMALL[:3] + ['planner.budgets=["B1"]', 'planner.methods=["rh-cig"]', "run.workers=1"]
"""One run: RH-CIG at B1 on the stage-1 plant, HPR visibility."""


@pytest.fixture(scope="module")
def one_grid(tmp_path_factory):
    """The ``ONE`` grid, run once for the tests that start from it (each copies the folder before writing)."""
    out = tmp_path_factory.mktemp("one") / "h"
    run_grid(PAPER, out, ONE, progress=False)
    return out


def test_a_changed_configuration_is_recomputed_not_reused(tmp_path, one_grid):
    """Regression: an offline rerun into the same folder reused runs whatever the configuration said."""
    base = ONE
    shutil.copytree(one_grid, tmp_path, dirs_exist_ok=True)  # the folder a first ``run_grid(.., base)`` left
    (first,) = _rows(tmp_path, base)
    changed = base + ["planner.window=1", "visibility.radius=5"]
    r = run_grid(PAPER, tmp_path, changed, progress=False)
    assert r["ran"] == 1
    (second,) = _rows(tmp_path, changed)
    assert second["id"] != first["id"] and second["sequence"] != first["sequence"]
    assert len(ResultStore(tmp_path, create=False).rows()) == 2  # both kept, each under its own configuration


@pytest.mark.parametrize("data, message", [
    ({"planner": {"windw": 3}}, r"\[planner\]: unknown key 'windw'"),
    ({"planner": {"methods": ["cig", "magic"]}}, r"\[planner\]:? methods:\[1\] must be one of 'attention', 'cig'"),
    ({"planner": {"window": "three"}}, r"\[planner\] window: must be an integer, got 'three'"),
    ({"plants": {"stages": [0]}}, r"\[plants\] stages:\[0\] must be >= 1 and <= 14"),
    ({"views": {"n_rows": 0}}, r"\[views\]: n_columns and n_rows"),
    ({"views": {"arc_deg": [90.0]}}, r"\[views\] arc_deg: must be a list of 2 values"),
    ({"extra": {}}, r"unknown section or key 'extra'"),
    ({"visibility": {"model": "raytrace"}}, r"\[visibility\] model: must be one of 'hpr', 'render', got 'raytrace'"),
    ({"visibility": {"radius": float("nan")}}, r"\[visibility\] radius: must be a finite number"),
])
def test_bad_scenarios_name_the_key(data, message):
    with pytest.raises(ConfigError, match=message):
        parse_offline(data, "s.toml")


def test_paper_preset_loads_with_overrides(tmp_path):
    s = load_offline(SCENARIOS_DIR / "paper.toml", ["planner.window=2", "plants.stages=[3, 4]"])
    assert s.planner.window == 2 and s.plants.stages == (3, 4)
    assert s.views.n_columns * s.views.n_rows == 24 and s.visibility.radius == 50.0
    with pytest.raises(ConfigError, match="no such scenario"):
        load_offline(tmp_path / "missing.toml")


@pytest.mark.slow
def test_rendered_visibility_grid(tmp_path, one_grid):
    one = ONE
    run_grid(PAPER, tmp_path / "r", one + ['visibility.model="render"'], progress=False)
    (rendered,) = _rows(tmp_path / "r", one + ['visibility.model="render"'])
    (hpr,) = _rows(one_grid, one)
    assert rendered["tour_length_m"] <= rendered["budget_m"] + 1e-9
    assert rendered["reference_points"] != hpr["reference_points"]  # a different G: what the camera sees
    assert json.loads(json.dumps(rendered))["method"] == "rh-cig"


def test_a_prior_s_cylinder_keeps_above_the_ground_as_the_truth_s_does():
    """Regression (issue 21): the offline prior's cylinder left out the ground, putting its lowest row 3 mm
    above the field; the truth's and a mission's keep ``views.min_altitude`` above it."""
    from leafnbv.scenarios.config.plants import load_cloud, plant_specs
    from leafnbv.scenarios.offline.runner import prepare_plant

    # an 8 mm model: the cylinders' rows against the field's ground are the case, at any model density (the
    # ground and both cylinders come from the same cloud); HPR on the 4 mm model was half of this test's CPU
    s = load_offline(PAPER, ['plants.cultivars=["B"]', "plants.stages=[3]", "plants.voxel=0.008",
                             'plants.setting="field"', 'planner.model="prior"', 'planner.methods=["cig"]'])
    (spec,) = plant_specs(s.plants)
    pp = prepare_plant(spec, s)
    floor = load_cloud(spec).ground_z() + s.views.min_altitude
    assert min(v.position[2] for v in pp.planner.cands.views) >= floor - 1e-9
    assert min(v.position[2] for v in pp.cands.views) >= floor - 1e-9
