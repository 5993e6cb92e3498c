"""The flown fidelity of the NBV environment (issue 27): the Gymnasium contract with pybullet flights, and a
tour through it that charges the flown length and ends landed."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.gym.env import PlantNBVEnv

pytestmark = pytest.mark.slow

POOL = {"plants": {"cultivars": ["B"], "stages": [1], "voxel": 0.004}}


@pytest.fixture(scope="module")
def mission():
    """The demo's mission with a smaller image: what is checked here is the contract and the charging, not the
    sensor (the 848 x 480 frames were half of these tests' CPU time)."""
    return load_scenario("demo", ["plant.voxel=0.004", "camera.width=212", "camera.height=120"])[1]


def test_check_env_passes_flown(mission):
    env = PlantNBVEnv(fidelity="flown", scenario=POOL, mission=mission)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_a_flown_tour_charges_what_was_flown_and_lands(mission):
    env = PlantNBVEnv(fidelity="flown", scenario=POOL, mission=mission, reward="f1")
    try:
        obs, info = env.reset(seed=0)
        rec = env.episode.rec
        f1_start, total, done, steps = env.episode._last_f1, 0.0, False, 0
        seen_obs = [obs]
        while not done:
            cig = obs[:-3].reshape(env.n_views, -1)[:, 1]
            before = rec.charged
            obs, r, done, _, info = env.step(int(np.argmax(np.where(info["action_mask"], cig, -1))))
            seen_obs.append(obs)
            steps += 1
            total += r
            assert rec.charged > before  # the flight is charged
            assert rec.seen.steps[-1].flown_m > 0
        assert info["status"] == "COMPLETED" and rec.flight.landing is not None and steps >= 2
        assert rec.charged <= rec.setup.budget + 1e-9
        assert total == pytest.approx(info["f1"] - f1_start, abs=1e-12)  # the f1 reward sums to the tour's F1 gain
        assert info["f1"] > 0.3
        # the next reset on the same plant flies in the same world (its vehicle taken out), to the same numbers
        world, first = env._flown._world, (list(rec.seen.sequence), rec.charged, info["f1"], rec.flight.flown_total)
        obs, info = env.reset(seed=0)
        assert env._flown._world is world and world.vehicle_uid is not None
        # and on the set-up planned for the first (geometry, costs, F1 reference), in a record of its own
        again = env.episode.rec
        assert again is not rec and again.setup is rec.setup
        assert again.scene.reference_points is rec.scene.reference_points
        again_obs = [obs]
        for v in first[0][1:]:
            obs, _, done, _, info = env.step(v)
            again_obs.append(obs)
        rec = env.episode.rec
        assert done and (list(rec.seen.sequence), rec.charged, info["f1"], rec.flight.flown_total) == first
        assert len(again_obs) == len(seen_obs) and all(np.array_equal(a, b) for a, b in zip(again_obs, seen_obs))
    finally:
        env.close()
    assert env._flown._world is None


def test_a_pool_plant_is_loaded_once_and_a_changed_file_again(tmp_path):
    """Resets on the same plant share one read-only cloud; a plant file that changed on disk is read again."""
    from leafnbv import SCENARIOS_DIR
    from leafnbv.scenarios.config.offline import load_offline
    from leafnbv.scenarios.gym.flown import FlownRunner
    from leafnbv.sim.plant.generator import generate_plant
    from leafnbv.sim.plant.io import write_plant

    runner = FlownRunner(None, load_offline(SCENARIOS_DIR / "paper_offline.toml"))
    spec = {"name": "B1", "cultivar": "B", "stage": 1, "seed": 0}
    a = runner.cloud(spec)
    assert runner.cloud(dict(spec)) is a and not a.points.flags.writeable
    assert runner.cloud({**spec, "seed": 1}) is not a
    f = tmp_path / "p.xyz"
    write_plant(generate_plant("B", 1, 0).cloud.voxel_downsample(0.006), f)
    first = runner.cloud({"name": "p", "file": str(f)})
    write_plant(generate_plant("B", 1, 1).cloud.voxel_downsample(0.006), f)
    again = runner.cloud({"name": "p", "file": str(f)})
    assert again is not first and len(again) != len(first)
