"""Missions planned without the ground truth: on last week's scan, on it plus what was seen, on a prior file."""

import json

import numpy as np
import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.config import load_scenario
from leafnbv.scenarios.mission.session import run_mission
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.scenarios.sweep.driver import run_grid
from leafnbv.scenarios.sweep.spec import load_sweep
from leafnbv.sim.plant.generator import generate_plant
from leafnbv.sim.plant.io import write_xyz
from leafnbv.sim.plant.registration import transform_cloud

REDUCED = ["views.n_rows=3", "camera.width=160", "camera.height=90", 'planner.budget="B1"', "output.meshes=false",
           "output.rrd=false", "output.figure=false", "plant.voxel=0.003",
           "camera.noise=false"]  # the D405's stereo noise at 160 px wide is ~3 cm at 30 cm: no "on the leaves"


@pytest.fixture(scope="module")
def last_week(tmp_path_factory):
    """The bundled plant's scan one stage earlier (generated A, stage 6, seed 0: the bundled plant is its stage
    7), in the same frame, as a file."""
    path = tmp_path_factory.mktemp("prior") / "A2_20220616_a.xyz"
    return write_xyz(generate_plant("A", 6, 0).cloud.voxel_downsample(0.002), path)


@pytest.fixture(scope="module")
def three_missions(last_week):
    """The bundled plant planned on the truth, on last week's scan, and on last week's scan plus observations.

    The three fly the same true plant: it is loaded and its world built once (a world is reused with its
    vehicle taken out, as the flown environment does); what the planner is given is each mission's own."""
    from leafnbv.sim.world import SimWorld

    out, cloud = {}, None
    with SimWorld() as world:
        for model in ("truth", "prior", "observed"):
            prior = [f'planner.prior_file="{last_week}"', 'planner.prior_registration="none"']
            _, s = load_scenario("demo", REDUCED + [f'planner.model="{model}"'] + prior)
            if cloud is None:
                cloud = load_cloud(s.plant)
                world.load_plant(cloud)
            out[model] = run_mission(s, cloud, progress=False, world=world)
    return out


@pytest.mark.slow
def test_prior_and_observed_missions_complete_and_say_what_they_planned_on(three_missions):
    for model, rec in three_missions.items():
        assert rec.outcome.status.value == "COMPLETED", (model, rec.outcome.detail)
        assert rec.flight.flown_tour <= rec.setup.budget + 1e-9 and len(rec.seen.sequence) >= 2
        assert rec.setup.provenance.model == model
    prior = three_missions["prior"]
    assert prior.setup.provenance.prior == "A2_20220616_a" and prior.setup.provenance.as_dict()["registration"] == {
        "method": "none"}
    # the planner only knows the prior: its model, cylinder and budget are the younger plant's
    truth = three_missions["truth"]
    assert prior.seen.planner_cloud.digest() != truth.seen.planner_cloud.digest()
    assert prior.setup.budget < truth.setup.budget
    leaf_points = lambda rec: int(np.sum(rec.seen.planner_cloud.leaf_index >= 0))  # noqa: E731
    assert leaf_points(prior) < leaf_points(truth)  # A grows from 1267 to 1358 cm^2 of leaf in a week
    # an observed model holds the points the mission observed (observed) and the prior's rest (not observed)
    obs = three_missions["observed"]
    n = len(obs.seen.planner_idx)
    assert 0 < n < len(obs.seen.planner_cloud) and obs.seen.steps[-1].coverage > 0
    assert np.array_equal(obs.seen.planner_idx, np.arange(n))  # the observed block comes first


def test_the_f1_reference_is_the_truths_whatever_the_model(three_missions):
    ref = three_missions["truth"].scene.reference_points
    for model in ("prior", "observed"):
        np.testing.assert_array_equal(three_missions[model].scene.reference_points, ref)
    # and the reconstruction is what the camera saw of the true plant: every point lies on its leaves
    from scipy.spatial import cKDTree

    true_leaves = load_cloud(load_scenario("demo")[1].plant)
    tree = cKDTree(true_leaves.points[true_leaves.leaf_index >= 0])
    for rec in three_missions.values():
        assert np.percentile(tree.query(rec.seen.recon.points)[0], 95) < 0.004


@pytest.mark.slow
def test_a_mission_on_last_weeks_scan_runs_from_the_cli(tmp_path, capsys, last_week):
    """On a prior file, here last week's scan of the bundled plant moved 2 cm: ICP places it, the summary
    reports the residual."""
    from leafnbv.sim.plant.io import read_plant

    moved = np.eye(4)
    moved[:3, 3] = (0.02, -0.01, 0.0)
    path = write_xyz(transform_cloud(read_plant(last_week), moved), tmp_path / "last_week.xyz")
    args = ["--json", "run", str(SCENARIOS_DIR / "demo.toml"), "--out", str(tmp_path / "run"), "--no-rrd"]
    # one view: the prior's registration (before any flight) and the CLI's path to the summary are the case
    one_view = ["views.n_columns=1", "views.n_rows=1"]
    for ov in REDUCED + one_view + ['planner.model="prior"', f'planner.prior_file="{path}"']:
        args += ["--set", ov]
    assert main(args) == 0
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert '"registration"' in capsys.readouterr().out  # the printed summary says it too
    assert s["status"] == "COMPLETED" and s["planner_model"]["prior"] == "last_week"
    reg = s["planner_model"]["registration"]
    assert reg["method"] == "icp" and 0.0005 < reg["rmse_m"] < 0.006 and reg["fitness"] > 0.5
    assert np.allclose(reg["translation_m"], [-0.02, 0.01, 0.0], atol=0.004)


def test_a_prior_file_counts_by_its_content_in_the_run_id(tmp_path):
    a, b = tmp_path / "a.xyz", tmp_path / "b.xyz"
    write_xyz(generate_plant("A", 6, 0).cloud.voxel_downsample(0.006), a)
    b.write_bytes(a.read_bytes())
    mission = SCENARIOS_DIR / "demo.toml"

    def run_id(*extra):
        (r,) = load_sweep(mission, ['planner.model="prior"', *extra]).runs
        return r.id

    same = run_id(f'planner.prior_file="{a}"')
    assert run_id(f'planner.prior_file="{b}"') == same  # the same scan under another name: the same run
    b.write_text(b.read_text().replace("\n", " \n", 1))  # an edited header: other bytes, another run
    assert run_id(f'planner.prior_file="{b}"') != same
    # planning on the truth, the prior's settings change nothing: one run
    (t1,) = load_sweep(mission, ["planner.prior_age=1"]).runs
    (t2,) = load_sweep(mission, ["planner.prior_age=3", f'planner.prior_file="{a}"']).runs
    assert t1.id == t2.id


@pytest.mark.slow
def test_the_model_sources_preset_expands_and_an_offline_grid_plans_on_a_prior(tmp_path):
    sw = load_sweep(SCENARIOS_DIR / "sweeps" / "model_sources.toml")
    assert len(sw.runs) == 1134 and sw.duplicates == 234  # truth runs do not depend on prior_age
    # an 8 mm model: the prior, its cylinder and G are what is checked, at any model density (4 mm cost ~3 CPU-s more)
    small = ['plants.cultivars=["B"]', "plants.stages=[3]", "plants.voxel=0.008", 'planner.budgets=["B1"]',
             'planner.methods=["cig"]', "run.workers=1"]
    rows = {}
    for model in ("truth", "prior", "observed"):
        r = run_grid(SCENARIOS_DIR / "paper_offline.toml", tmp_path / model, small + [f'planner.model="{model}"'],
                     progress=False)
        assert r["done"] == 1
        rows[model] = json.loads(next((tmp_path / model / "runs").glob("*/result.json")).read_text())["result"]
    for model in ("prior", "observed"):
        row = rows[model]
        assert row["planner_model"]["prior"] == "B1_20220520_a" and 0 < row["f1"] <= 1
        assert row["tour_length_m"] <= row["budget_m"] + 1e-9 < rows["truth"]["budget_m"]  # the prior's cylinder
        assert row["reference_points"] == rows["truth"]["reference_points"]  # G is the truth's
