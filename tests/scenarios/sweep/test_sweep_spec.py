"""Sweep files: expansion into runs, stable ids, batches, and errors that name what is wrong."""

import json
from functools import lru_cache

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.config.offline import ConfigError
from leafnbv.scenarios.sweep.driver import batches
from leafnbv.scenarios.sweep.spec import load_sweep, prepare_key


@lru_cache(maxsize=None)
def shipped(name: str):
    """``load_sweep`` of a shipped sweep file, once per worker (the tests only read it): the closed-loop noise
    sweep alone expands 2,268 missions (~2 CPU-s); two tests read it."""
    return load_sweep(SCENARIOS_DIR / "sweeps" / name)


def test_axes_expand_into_runs_with_stable_ids(tmp_path, sweep_file):
    a = load_sweep(sweep_file(extra='[axes]\n"planner.window" = [2, 3]\n"plants.seed" = [0, 1]'))
    assert len(a.runs) == 2 * 2 * 2 * 2 * 2 and a.axis_names == ("planner.window", "plants.seed")
    assert len({r.id for r in a.runs}) == len(a.runs)
    again = load_sweep(sweep_file(extra='[axes]\n"plants.seed" = [1, 0]\n"planner.window" = [3, 2]',
                                  name="t.toml"))
    assert {r.id for r in again.runs} == {r.id for r in a.runs}  # same runs, described in another order
    r = next(r for r in a.runs if r.axes == {"planner.window": 3, "plants.seed": 1, "plant": "B1_20220520_a",
                                              "budget": "B2", "method": "cig"})
    assert r.config["scenario"]["planner"]["window"] == 3 and r.config["plant"]["seed"] == 1
    # a value that changes nothing the run computes from does not change its id: the duplicates merge
    dup = load_sweep(sweep_file(extra='[axes]\n"run.workers" = [1, 2]', name="u.toml"))
    assert len(dup.runs) == 8 and dup.duplicates == 8
    # the plain scenario is a sweep without axes and gives the same ids as the sweep built on it
    assert {r.id for r in load_sweep(SCENARIOS_DIR / "paper_offline.toml").runs} == \
           {r.id for r in shipped("paper.toml").runs}


def test_unquoted_dotted_keys_mean_the_same_as_quoted(tmp_path, sweep_file):
    quoted = load_sweep(sweep_file(extra='[axes]\n"plants.seed" = [0, 1]'))
    bare = sweep_file(name="bare.toml").read_text().replace('"plants.voxel"', "plants.voxel")
    (tmp_path / "bare.toml").write_text(bare + '[axes]\nplants.seed = [0, 1]\n')
    assert [r.id for r in load_sweep(tmp_path / "bare.toml").runs] == [r.id for r in quoted.runs]


def test_run_ids_name_what_is_computed_not_how_it_is_written(tmp_path, sweep_file):
    plain = {r.id for r in load_sweep(sweep_file()).runs}
    ints = sweep_file(extra='"views.arc_deg" = [0, 90]', name="i.toml")
    assert {r.id for r in load_sweep(ints).runs} == plain  # [0, 90] is [0.0, 90.0]
    from leafnbv.sim.plant.generator import generate_plant
    from leafnbv.sim.plant.io import write_plant

    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        write_plant(generate_plant("B", 1, 0).cloud.voxel_downsample(0.004), tmp_path / d / "p.xyz")
    ids = {d: {r.id for r in load_sweep(sweep_file(extra=f'"plants.plants_dir" = "{tmp_path / d}"',
                                                  name=f"{d}.toml")).runs} for d in ("a", "b")}
    assert ids["a"] == ids["b"]  # the same plant in another folder: the same runs
    with open(tmp_path / "b" / "p.xyz", "a") as fh:
        fh.write("1.0 2.0 3.0 0 0 0 1 0\n")  # one more point: another plant
    changed = {r.id for r in load_sweep(tmp_path / "b.toml").runs}
    assert not changed & ids["a"]


def test_runs_of_one_plant_form_one_batch(tmp_path, sweep_file):
    sw = load_sweep(sweep_file(extra='[axes]\n"planner.window" = [2, 3]\n"plants.seed" = [0, 1]'))
    b = batches(sw.runs)
    # the window does not change the prepared plant, the generator seed does: 2 plants x 2 seeds
    assert len(b) == 4 and all(len(x) == 8 for x in b)
    assert all(len({json.dumps(prepare_key(dict(cfg))) for _, cfg in x}) == 1 for x in b)
    assert [len(x) for x in batches(sw.runs, max_runs=5)] == [5, 3] * 4
    assert sorted(i for x in b for i, _ in x) == sorted(r.id for r in sw.runs)


def test_mission_and_grid_bases_expand(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(f'kind = "sweep"\nbase = "{SCENARIOS_DIR / "demo.toml"}"\n[axes]\nseed = [0, 1, 2]\n'
                 '"camera.sigma_per_m2" = [0.002, 0.004]\n')
    sw = load_sweep(p)
    assert sw.base_kind == "mission" and len(sw.runs) == 6 and {r.kind for r in sw.runs} == {"mission"}
    assert sorted({r.config["scenario"]["seed"] for r in sw.runs}) == [0, 1, 2]
    noise = shipped("closed_loop_noise.toml")
    assert len(noise.runs) == 28 * 3 * 3 * 3 * 3


@pytest.mark.parametrize("extra, match", [
    ('[axes]\n"planner.window" = 3', "non-empty list"),
    ('[axes]\n"planner.windw" = [3]', "windw"),
    ('[axes]\n"planner.window" = [0]', "window"),
    ('[sweep]\nx = 1', "unknown key 'sweep'"),
])
def test_bad_sweeps_name_what_is_wrong(tmp_path, extra, match, sweep_file):
    with pytest.raises(ConfigError, match=match):
        load_sweep(sweep_file(extra=extra))


def test_missing_base(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('kind = "sweep"\nbase = "nope.toml"\n')
    with pytest.raises(ConfigError, match="nope.toml: no such scenario file"):
        load_sweep(p)




def test_every_shipped_sweep_loads_and_the_settings_sweep_pairs_pot_with_field():
    for f in sorted((SCENARIOS_DIR / "sweeps").glob("*.toml")):
        assert shipped(f.name).runs, f.name
    sw = shipped("settings_b1.toml")
    settings = [r.config["scenario"]["plant"]["setting"] for r in sw.runs]
    assert len(sw.runs) == 36 and settings.count("pot") == settings.count("field") == 18
    assert {r.config["scenario"]["planner"]["budget"] for r in sw.runs} == {"B1"}
