"""What users hit: a degenerate leaf, a full disk, a read-only folder. Each ends in one clear line or a result."""

import json
import os
import shutil
import subprocess
import sys
from contextlib import contextmanager

import numpy as np
import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.cli.main import main
from leafnbv.sim.plant.cloud import LEAF, PlantCloud
from leafnbv.sim.plant.generator import generate_plant
from leafnbv.sim.plant.io import read_plant, write_xyz

DEMO = SCENARIOS_DIR / "demo.toml"
SMALL_MISSION = ["--set", "views.n_rows=3", "--set", "camera.width=160", "--set", "camera.height=90",
                 "--set", 'planner.budget="B1"', "--set", "output.meshes=false", "--set", "output.rrd=false"]


def plant_with_a_point_leaf(path):
    """A generated plant one of whose leaves has all its points in one place (a bad annotation)."""
    c = generate_plant("B", 2, 0).cloud.voxel_downsample(0.003)
    pts = c.points.copy()
    k = int(np.flatnonzero((c.class_ids == LEAF) & (c.instance_ids == c.instance_ids[c.class_ids == LEAF].max()))[0])
    leaf = (c.class_ids == LEAF) & (c.instance_ids == c.instance_ids[k])
    pts[leaf] = pts[leaf][0]
    write_xyz(PlantCloud(pts, c.rgb, c.class_ids, c.instance_ids, name="pointleaf"), path)
    return path


@pytest.mark.slow
def test_a_leaf_of_coincident_points_is_unmeshable_not_a_segfault(tmp_path):
    """Regression: Poisson crashed the process (exit 139, no message) on a leaf whose points all coincide."""
    f = plant_with_a_point_leaf(tmp_path / "pointleaf.xyz")
    env = {**os.environ, "LEAFNBV_CACHE": str(tmp_path / "cache")}
    # depth 6: the other leaves' surfaces are not what is checked (the default 9 cost ~25 CPU-s in the pool)
    done = subprocess.run([sys.executable, "-m", "leafnbv.scenarios.cli", "--json", "plant", "mesh", str(f),
                           "-o", str(tmp_path / "m"), "--depth", "6"], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-1500:]
    s = json.loads(done.stdout[done.stdout.index("{"):])
    assert s["unmeshable"] == 1 and s["leaves"] == read_plant(f).n_leaves
    rows = (tmp_path / "m" / "meshes.csv").read_text()
    assert "distinct point(s): cannot make a surface" in rows


@pytest.fixture(scope="module")
def odd_plant_mission(tmp_path_factory):
    """One reduced mission through ``leafnbv run`` on a generated plant (B, stage 2) with a leaf of coincident
    points, in a file with a non-ASCII name: ``(exit code, stdout, stderr, out folder)``.  Shared by the two
    regressions it is the case of: the unmeshable leaf does not touch the name's path through the outputs, and
    the name does not touch the meshing."""
    import contextlib
    import io

    tmp = tmp_path_factory.mktemp("odd-plant")
    f = plant_with_a_point_leaf(tmp / "fraise_été_$x$.xyz")
    out = tmp / "out"
    said, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(said), contextlib.redirect_stderr(err):
        code = main(["run", str(DEMO), "--out", str(out), "--set", f"plant.file={json.dumps(str(f))}", *SMALL_MISSION])
    return code, said.getvalue(), err.getvalue(), out


@pytest.mark.slow
def test_a_mission_goes_on_without_a_leaf_it_cannot_mesh(odd_plant_mission):
    code, _, err, out = odd_plant_mission
    assert code == 0, err
    assert json.loads((out / "summary.json").read_text())["status"] == "COMPLETED"


@contextmanager
def tiny_disk(path, size="600k"):
    """A tmpfs of ``size`` at ``path`` (needs root); the test is skipped where it cannot be made."""
    path.mkdir(parents=True, exist_ok=True)
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("making a small disk needs root and mount")
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def _fill(disk, leave: int) -> None:
    """Fill ``disk`` but for about ``leave`` bytes."""
    st = os.statvfs(disk)
    (disk / "filler").write_bytes(b"\0" * max(0, st.f_bavail * st.f_frsize - leave))


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_no_summary_says_running(tmp_path, capsys):
    with tiny_disk(tmp_path / "disk") as disk:
        code = main(["--json", "run", str(DEMO), "--out", str(disk / "m"), *SMALL_MISSION[:-2], "--set", "output.rrd=true"])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.startswith("error: ") and err.count("\n") == 1 and "No space left on device" in err
        summary = disk / "m" / "summary.json"
        assert not summary.exists() or json.loads(summary.read_text())["status"] == "FAILED"


def test_a_full_disk_during_a_sweep_keeps_the_store_and_says_so(tmp_path, capsys, sweep_file):
    spec = sweep_file(stages="[1, 2, 3]")
    with tiny_disk(tmp_path / "disk", "2m") as disk:
        _fill(disk, 48_000)
        code = main(["--json", "sweep", str(spec), "--out", str(disk / "s"), "--workers", "1"])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
        assert "Traceback" not in err and ("disk" in err or "No space left" in err)


@contextmanager
def read_only(path):
    """``path`` remounted read-only (root ignores file modes, so a bind mount is the honest way)."""
    if os.geteuid() != 0:
        os.chmod(path, 0o555)
        yield path
        os.chmod(path, 0o755)
        return
    made = subprocess.run(["mount", "--bind", str(path), str(path)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot bind-mount here: {made.stderr.decode().strip()}")
    try:
        if subprocess.run(["mount", "-o", "remount,ro,bind", str(path)], capture_output=True).returncode != 0:
            pytest.skip("cannot remount read-only here")
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_status_and_report_read_a_store_in_a_read_only_folder(tmp_path, sweep_file, capsys):
    """Regression: 'sweep status' on a valid store in a read-only folder said it was not a usable store."""
    spec = sweep_file()
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 0
    capsys.readouterr()
    with read_only(out):
        assert main(["--json", "sweep", "status", str(spec), "--out", str(out)]) == 0
        st = json.loads(capsys.readouterr().out)
        assert st["done"] == 8 and st["pending"] == 0
        assert main(["report", str(spec), "--out", str(out), "--to", str(tmp_path / "elsewhere")]) == 0
        assert (tmp_path / "elsewhere" / "runs.csv").exists()
        assert main(["report", str(spec), "--out", str(out)]) == 2  # its own report folder cannot be written
        err = capsys.readouterr().err
        assert err.startswith("error: ") and "report" in err and "Read-only file system" in err


def test_a_truncated_mesh_cache_entry_is_one_warning_and_rebuilt(tmp_path, monkeypatch, capsys):
    """Regression (issue 22, item 10): a truncated cache entry gave BadZipFile on every rerun."""
    monkeypatch.setenv("LEAFNBV_CACHE", str(tmp_path / "cache"))
    cloud = generate_plant("B", 1, 0).cloud.voxel_downsample(0.006)
    f = write_xyz(cloud.subset(np.isin(cloud.leaf_index, [0, 1])), tmp_path / "p.xyz")  # two leaves: two meshes
    # Poisson depth 6: the cache entry's life is what is checked, not the surfaces (depth 9 cost ~2 CPU-s here)
    assert main(["--json", "plant", "mesh", str(f), "-o", str(tmp_path / "m1"), "--depth", "6"]) == 0
    entries = sorted((tmp_path / "cache" / "meshes").glob("*.npz"))
    entries[0].write_bytes(entries[0].read_bytes()[:100])
    capsys.readouterr()
    for _ in range(2):  # rebuilt once, then a plain hit
        assert main(["--json", "plant", "mesh", str(f), "-o", str(tmp_path / "m2"), "--depth", "6"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: damaged cache entry") == 1 and "BadZipFile" in err and "Traceback" not in err
    assert (tmp_path / "m1" / "meshes.csv").read_text() == (tmp_path / "m2" / "meshes.csv").read_text()


def test_a_non_ascii_plant_name_flies_and_writes_every_output_and_says_only_what_it_wrote(odd_plant_mission):
    """Regression (issue 22, item 8): a non-ASCII plant file name flew the whole mission, then failed writing
    reconstruction.ply (non-ASCII PLY comment), exit 1.  Also (item 15) 'run' listed files it did not write
    (meshes/, with output.meshes = false), and chord_total_m came out below chord_tour_m."""
    code, said, err, out = odd_plant_mission
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "COMPLETED" and s["plant"] == "fraise_été_$x$"
    assert read_plant(out / "reconstruction.ply").name == "reconstruction"  # readable, named by its file
    assert (out / "mission.png").stat().st_size > 0
    assert f"outputs in {out}/ (summary.json, steps.csv, reconstruction.ply, mission.png)" in said
    assert "meshes/" not in said and "mission.rrd" not in said and not (out / "meshes").exists()
    assert s["chord_total_m"] == pytest.approx(s["chord_tour_m"]) and s["chord_tour_m"] > 0


def test_outputs_that_cannot_be_written_are_one_line_before_any_work(tmp_path, capsys):
    """Regression (issue 22, item 9): --rrd into a read-only folder was a RuntimeError from rerun after the
    work, exit 1.  A read-only mount stops root too (permission bits do not), as does a parent that is a file."""
    plant = write_xyz(generate_plant("B", 1, 0).cloud.voxel_downsample(0.006), tmp_path / "p.xyz")
    (tmp_path / "ro").mkdir()
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cases = [(["validate-visibility", str(plant), "--no-planner", "--out", str(tmp_path / "v"), "--rrd", "RO/v.rrd"],
              "--rrd"),
             (["fly-route", str(plant), "--views", "0,1", "--rrd", "RO/sub/f.rrd"], "--rrd"),
             (["run", str(DEMO), "--out", "RO/m"], "--out"),
             (["plant", "mesh", str(plant), "-o", "RO/meshes"], "-o"),
             (["plant", "generate", "-o", "RO/p.xyz"], "-o"),
             (["mavlink", "export", "demo", "-o", "RO/m.waypoints"], "-o")]
    with read_only(tmp_path / "ro") as ro:
        for argv, option in cases:
            for parent, why in ((ro, "Read-only file system"), (blocker, "is a file, not a folder")):
                argv_here = [x.replace("RO", str(parent)) for x in argv]
                assert main(argv_here) == 2, argv_here
                err = capsys.readouterr().err
                assert err.startswith(f"error: {option} {parent}/") and err.count("\n") == 1, err
                assert why in err and "Traceback" not in err
    assert not (tmp_path / "v").exists()  # validate-visibility did not start its work
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "p.xyz", "ro"]


def test_spawn_without_a_display_says_so_and_keeps_the_recording(tmp_path, capsys, monkeypatch):
    """Regression (issue 22, item 14): --spawn without a display exited 0 without a word, dropped the
    recording and waited 17 s for a viewer that never came."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "out"
    # one view and no figure: the recording and what is said about it are what is checked, for a tour of any length
    one_view = ["--set", "output.figure=false", "--set", "views.n_columns=1", "--set", "views.n_rows=1"]
    assert main(["run", str(DEMO), "--out", str(out), "--spawn", *SMALL_MISSION, *one_view]) == 0
    std = capsys.readouterr()
    warning = [line for line in std.err.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and "--spawn: no display" in warning[0] and "viewer was not opened" in warning[0]
    assert (out / "mission.rrd").stat().st_size > 0 and f"{out}/mission.rrd" in warning[0]
    assert "mission.rrd)" in std.out  # listed among the outputs


def test_a_damaged_route_cache_entry_is_one_warning_and_rebuilt(tmp_path, monkeypatch):
    """Regression (issue 22, item 10): an empty routes/*.npy raised EOFError on every rerun."""
    import numpy as np

    from leafnbv import SCENARIOS_DIR
    from leafnbv.cachefile import CacheWarning
    from leafnbv.scenarios.config import load_scenario
    from leafnbv.scenarios.mission.geometry import mission_geometry
    from leafnbv.scenarios.config.plants import load_cloud

    monkeypatch.setenv("LEAFNBV_CACHE", str(tmp_path))
    _, s = load_scenario(SCENARIOS_DIR / "demo.toml", ['plant.file=""', "plant.stage=1", "views.n_rows=3",
                                                       "plant.voxel=0.004"])
    cloud = load_cloud(s.plant)
    first = mission_geometry(s, cloud, cloud).routed
    (entry,) = (tmp_path / "routes").glob("*.npy")
    for damage in (b"", entry.read_bytes()[:40]):
        entry.write_bytes(damage)
        with pytest.warns(CacheWarning, match="damaged cache entry"):
            again = mission_geometry(s, cloud, cloud).routed
        assert np.array_equal(again, first) and np.array_equal(np.load(entry), first)
