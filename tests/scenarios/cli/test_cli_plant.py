"""The plant CLI end to end, and its error handling."""

import json

import pytest

from leafnbv.scenarios.cli.main import main
from leafnbv.sim.plant.io import read_plant


@pytest.mark.slow
def test_generate_info_mesh(tmp_path, capsys):
    out = tmp_path / "p.xyz"
    assert main(["plant", "generate", "--cultivar", "B", "--stage", "1", "--seed", "2", "--voxel", "0.004", "-o", str(out)]) == 0
    c = read_plant(out)
    assert c.name == "p" and c.n_leaves == 9
    capsys.readouterr()
    assert main(["--json", "plant", "info", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["leaves"] == 9 and info["points"] == len(c)
    assert 0.0 <= info["hidden_leaf_fraction_r5"] <= 1.0
    mdir = tmp_path / "m"
    # depth 6, not the default 9: what is checked is the CLI's outputs, not the surfaces (9 costs ~25 CPU-s here)
    assert main(["--json", "plant", "mesh", str(out), "-o", str(mdir), "--depth", "6"]) == 0
    s = json.loads(capsys.readouterr().out)  # with --json, standard output is the JSON alone
    assert s["leaves"] == 9 and s["meshed"] + s["fallback"] + s["unmeshable"] == 9
    objs = sorted(mdir.glob("leaf_*.obj"))
    assert len(objs) == 9 - s["unmeshable"]
    assert (mdir / "meshes.csv").read_text().count("\n") == 10


def test_ply_output(tmp_path):
    out = tmp_path / "p.ply"
    assert main(["plant", "generate", "--stage", "2", "-o", str(out), "--voxel", "0.005"]) == 0
    assert read_plant(out).n_leaves > 0


def test_bad_file_is_one_error_line(tmp_path, capsys):
    bad = tmp_path / "bad.xyz"
    bad.write_text("1 2 3 4 5 6 1 0\n1 2 3\n")
    assert main(["plant", "info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "bad.xyz:2" in err and "Traceback" not in err


def test_generate_a_series_keeps_leaf_ids(tmp_path, capsys):
    out = tmp_path / "series"
    assert main(["--json", "plant", "generate", "--cultivar", "A", "--stages", "4-6", "--voxel", "0.004", "-o", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    names = sorted(p.name for p in out.glob("*.xyz"))
    assert names == ["A2_20220531_a.xyz", "A2_20220608_a.xyz", "A2_20220616_a.xyz"] and len(s["files"]) == 3
    ids = [{(int(c), int(i)) for c, i in read_plant(out / n).leaf_keys} for n in names]
    same = lambda a, b: {i for _, i in a} & {i for _, i in b}
    assert len(same(ids[0], ids[1])) >= len(ids[0]) - 2 and len(same(ids[1], ids[2])) >= len(ids[1]) - 2
    assert s["leaves_over_the_series"] == len({i for x in ids for _, i in x})
    assert main(["plant", "generate", "--stages", "9-2", "-o", str(tmp_path / "x")]) == 2
    assert "--stages '9-2'" in capsys.readouterr().err


def test_a_plant_file_in_metres_gets_the_units_hint_in_info_and_run(tmp_path, capsys):
    """Regression (issue 22, item 13): 'plant info' accepted a 0.3 mm plant and 'run' blamed views.min_altitude."""
    from leafnbv import SCENARIOS_DIR
    from leafnbv.sim.plant.cloud import PlantCloud
    from leafnbv.sim.plant.generator import generate_plant
    from leafnbv.sim.plant.io import write_xyz

    c = generate_plant("B", 1, 0).cloud.voxel_downsample(0.01)
    f = write_xyz(PlantCloud(c.points / 1000, c.rgb, c.class_ids, c.instance_ids), tmp_path / "metres.xyz")
    assert main(["plant", "info", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "metres.xyz: the scan spans only" in err
    assert "not in millimetres?" in err
    assert main(["run", str(SCENARIOS_DIR / "demo.toml"), "--no-rrd", "--out", str(tmp_path / "o"),
                 "--set", f"plant.file={json.dumps(str(f))}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not in millimetres?" in err and "min_altitude" not in err


def test_generate_refuses_a_suffix_it_cannot_read_back_before_generating(tmp_path, capsys):
    """Regression (issue 22, item 15): -o x.csv wrote a file that 'plant info' then refused."""
    out = tmp_path / "x.csv"
    assert main(["plant", "generate", "--stage", "1", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {out}: unknown plant file type '.csv'") and err.count("\n") == 1
    assert not out.exists()
    for suffix in (".txt", ".xyz", ".ply"):
        f = tmp_path / f"x{suffix}"
        assert main(["plant", "generate", "--stage", "1", "--voxel", "0.01", "-o", str(f)]) == 0
        assert main(["plant", "info", "--no-occlusion", str(f)]) == 0
