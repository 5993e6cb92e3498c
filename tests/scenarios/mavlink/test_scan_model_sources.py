"""Regression (issue 21): the MAVLink scan ignored ``planner.model`` and ``visibility.model``, planning on the
truth with HPR whatever the scenario said; it now plans as the mission would, before take-off."""

from leafnbv import SCENARIOS_DIR
from leafnbv.planner.views import budgets, tour_cost
from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.mavlink.scan import plan_scan
from leafnbv.scenarios.mission.planning import planner_cloud
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.sim.plant.cloud import planner_model_of

GENERATED = ["views.n_rows=3", 'planner.budget="B1"', 'plant.file=""', "plant.stage=3"]


def test_a_scan_on_a_prior_is_planned_on_the_prior():
    _, s = load_scenario(SCENARIOS_DIR / "demo.toml", GENERATED + ['planner.model="prior"'])
    cloud = load_cloud(s.plant)
    scan = plan_scan(s, cloud)
    prior, _ = planner_cloud(s, cloud)
    assert scan.geo.model.digest() == planner_model_of(prior, s.plant.voxel).digest()
    assert scan.geo.model.digest() != planner_model_of(cloud, s.plant.voxel).digest()
    assert scan.sequence[0] == scan.geo.cands.start and len(set(scan.sequence)) == len(scan.sequence) >= 2
    assert tour_cost(scan.geo.routed, list(scan.sequence)) <= budgets(scan.geo.cands.radius)["B1"] + 1e-9

