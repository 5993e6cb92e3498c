"""The NBV environment (issue 27): the Gymnasium contract, determinism, the features, and that it is the
paper's offline protocol: the heuristics and the oracle driven through its step give ``leafnbv offline``'s
tours and F1."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import leafnbv.scenarios.gym  # noqa: F401  (registers leafnbv/PlantNBV-v0)
from leafnbv import SCENARIOS_DIR
from leafnbv.errors import LeafnbvError
from leafnbv.planner.gains import CentroidGain, CountGain
from leafnbv.planner.methods import POLICY_METHODS, make_policy
from leafnbv.planner.view_features import VIEW_FEATURES, encode, feature_size
from leafnbv.scenarios.config.offline import load_offline
from leafnbv.scenarios.config.plants import plant_specs
from leafnbv.scenarios.gym.drive import policy_tour, sequence_tour
from leafnbv.scenarios.gym.env import PlantNBVEnv
from leafnbv.scenarios.offline.planning import plan_method
from leafnbv.scenarios.offline.runner import prepare_plant, run_method

PAPER = SCENARIOS_DIR / "paper_offline.toml"
SMALL = ['plants.cultivars=["B"]', "plants.voxel=0.004", "plants.stages=[1, 2]", "planner.oracle_time_limit=20"]


@pytest.fixture(scope="module")
def scenario():
    return load_offline(PAPER, SMALL)


@pytest.fixture(scope="module")
def env(scenario):
    return PlantNBVEnv(scenario=scenario, budget="B1")


def test_check_env_passes_offline(scenario):
    check_env(PlantNBVEnv(scenario=scenario), skip_render_check=True)


def test_make_by_id_gives_the_environment(scenario):
    env = gymnasium.make("leafnbv/PlantNBV-v0", scenario=scenario, budget="B2")
    assert isinstance(env.unwrapped, PlantNBVEnv)
    obs, info = env.reset(seed=1)
    assert obs.shape == (feature_size(24),) and info["action_mask"].dtype == bool
    assert info["budget_m"] == pytest.approx(2 * 2 * np.pi * env.unwrapped.episode.plant.prepared.cands.radius)


@pytest.mark.parametrize("plant", [0, 1])
def test_heuristics_through_the_env_give_leafnbv_offline_tours_and_f1(scenario, env, plant):
    spec = plant_specs(scenario.plants)[plant]
    pp = prepare_plant(spec, scenario)
    for method in POLICY_METHODS:
        row = run_method(spec, scenario, pp, "B1", method)
        got = policy_tour(env, make_policy(method, scenario.planner.window, scenario.planner.scoring),
                          seed=0, options={"plant": spec["name"]})
        assert list(got["sequence"]) == row["sequence"], method
        assert got["f1"] == row["f1"] and got["recall"] == row["recall"], method
        assert got["precision"] == row["precision"], method
        # the coverage reward sums to the coverage the steps after s1 added
        assert got["return"] == pytest.approx(got["coverage"] - got["coverage_start"], abs=1e-12)
        assert got["tour_length_m"] == pytest.approx(row["tour_length_m"], abs=1e-12)


def test_oracle_through_the_env_gives_leafnbv_offline_tour_and_f1(scenario, env):
    spec = plant_specs(scenario.plants)[0]
    pp = prepare_plant(spec, scenario)
    row = run_method(spec, scenario, pp, "B1", "oracle")
    env.reset(options={"plant": 0})
    result, _ = plan_method(env.unwrapped.problem, "oracle", scenario)  # solved on the env's own problem
    assert list(result.sequence) == row["sequence"]
    got = sequence_tour(env, result.sequence, options={"plant": 0})
    assert got["f1"] == row["f1"] and list(got["sequence"]) == row["sequence"]
    heuristics = [policy_tour(env, make_policy(m), options={"plant": 0})["f1"] for m in POLICY_METHODS]
    assert got["f1"] >= max(heuristics) - 1e-12


def test_a_sequence_that_stops_with_views_affordable_reports_the_f1_of_what_it_saw(scenario, env):
    """Regression: a fixed tour that ran out while views were still affordable returned no ``f1`` (a KeyError
    for the caller); it now ends the episode there and scores what the tour observed."""
    spec = plant_specs(scenario.plants)[0]
    row = run_method(spec, scenario, prepare_plant(spec, scenario), "B1", "oracle")
    short = row["sequence"][:2]
    got = sequence_tour(env, short, options={"plant": 0})
    assert list(got["sequence"]) == short and got["action_mask"].any()  # views were left to fly to
    assert 0 < got["f1"] < row["f1"] and 0 < got["recall"] < row["recall"]  # two views: something, not the tour's


def test_incremental_features_are_the_gains_the_heuristics_compute(env):
    env.reset(seed=0, options={"plant": 1})
    u = env.unwrapped
    rng = np.random.default_rng(5)
    done, k = False, len(VIEW_FEATURES)
    while not done:
        problem, state = u.problem, u.state
        f = u.episode.features
        count = [CountGain().score(state.new_points(v), state) for v in problem.visible]
        cig = [CentroidGain().score(state.new_points(v), state) for v in problem.visible]
        np.testing.assert_array_equal(f.new_leaf, count)
        np.testing.assert_allclose(f.cig, cig, rtol=1e-9)
        obs = u.episode.observation()
        ref = encode(problem, state, u.here, u.episode.sequence, u.budget_left())
        np.testing.assert_allclose(obs, ref, rtol=1e-6)
        assert np.array_equal(obs[:-3].reshape(-1, k)[:, 5] > 0, u.action_masks())
        a = int(rng.choice(np.flatnonzero(u.action_masks())))
        _, _, done, _, _ = env.step(a)


def test_reset_is_deterministic_by_seed_and_draws_the_pool(scenario):
    a, b = PlantNBVEnv(scenario=scenario), PlantNBVEnv(scenario=scenario)
    names = set()
    for seed in range(8):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        assert ia["plant"] == ib["plant"] and np.array_equal(oa, ob)
        names.add(ia["plant"])
    assert names == {s["name"] for s in plant_specs(scenario.plants)}  # both plants of the pool drawn


def test_episode_ends_when_nothing_is_affordable_and_tour_fits(env):
    _, info = env.reset(seed=3)
    done, steps = False, 0
    while not done:
        a = int(np.flatnonzero(info["action_mask"])[-1])
        _, r, done, trunc, info = env.step(a)
        steps += 1
        assert r >= 0 and not trunc
    assert not info["action_mask"].any() and "f1" in info and steps >= 1
    assert info["tour_length_m"] <= info["budget_m"] + 1e-9


def test_a_masked_action_ends_the_episode_where_it_is(env):
    _, info = env.reset(seed=0)
    bad = int(np.flatnonzero(~info["action_mask"])[0])  # s1 itself is visited
    _, r, done, _, info2 = env.step(bad)
    assert done and r == 0.0 and info2["invalid_action"] and info2["sequence"] == info["sequence"]


def test_f1_and_cig_rewards(scenario):
    f1_env = PlantNBVEnv(scenario=scenario, reward="f1")
    got = policy_tour(f1_env, make_policy("rh-cig"), options={"plant": 0})
    assert got["return"] == pytest.approx(got["f1"] - f1_env.episode.f1_start, abs=1e-12)
    cig_env = PlantNBVEnv(scenario=scenario, reward="cig")
    _, info = cig_env.reset(options={"plant": 0})
    f = cig_env.episode.features
    a = int(np.argmax(np.where(info["action_mask"], f.cig, -1)))
    expected = f.cig[a] / (np.e * f.n_ref)
    _, r, _, _, _ = cig_env.step(a)
    assert r == pytest.approx(expected) and r > 0


@pytest.mark.parametrize("kwargs, what", [
    ({"fidelity": "teleport"}, "fidelity"), ({"reward": "points"}, "reward"), ({"budget": "B4"}, "budget"),
    ({"budget": -1.0}, "budget"), ({"plants": []}, "plants"), ({"plants": [{"stage": 2}]}, "plants[0]"),
])
def test_bad_arguments_are_one_clear_error(scenario, kwargs, what):
    with pytest.raises(LeafnbvError, match=what.replace("[", r"\[")):
        PlantNBVEnv(scenario=scenario, **kwargs)


def test_async_vector_env_steps_like_single_envs(scenario):
    make = [lambda: PlantNBVEnv(scenario=scenario) for _ in range(2)]
    venv = gymnasium.vector.AsyncVectorEnv(make)
    try:
        obs, infos = venv.reset(seed=[11, 12])
        singles = [PlantNBVEnv(scenario=scenario) for _ in range(2)]
        ref = [e.reset(seed=s)[0] for e, s in zip(singles, (11, 12))]
        np.testing.assert_array_equal(obs, np.stack(ref))
        for _ in range(3):
            acts = np.array([int(np.flatnonzero(m)[0]) for m in infos["action_mask"]])
            obs, rew, term, trunc, infos = venv.step(acts)
            for i, e in enumerate(singles):
                o, r, d, _, _ = e.step(int(acts[i]))
                np.testing.assert_array_equal(obs[i], o)
                assert rew[i] == pytest.approx(r)
                assert not d  # three steps at B1 never exhaust the budget of these plants
    finally:
        venv.close()


def test_learned_gap_table_says_how_much_of_the_gap_a_policy_closes():
    from leafnbv.scenarios.report.tables import learned_gap

    rows = [{"plant": p, "budget": "B1", "method": m, "f1": f} for p, fs in
            (("A2", (0.90, 0.92, 0.96, 0.94)), ("A4", (0.80, 0.84, 0.88, 0.86)))
            for m, f in zip(("cig", "rh-cig", "oracle", "learned:/x/pol.zip"), fs)]
    md = learned_gap(rows)
    # gap: oracle 92 - rh-cig 88 = 4 points; learned 90 - 88 = 2 points: half of it
    assert "| B1 | 2 | 85.00 | 88.00 | 92.00 | 90.00 | 50.0 % |" in md and "Learned (pol)" in md
    worse = [dict(r, f1=0.5) if r["method"].startswith("learned") else r for r in rows]
    assert "-950.0 %" in learned_gap(worse)
