"""Closed-loop missions, reduced: every preset runs, budget and outputs hold, a crash leaves a valid partial summary."""

import json

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.errors import LeafnbvError
from leafnbv.scenarios.cli.main import main
from leafnbv.scenarios.config import ConfigError, load_scenario
from leafnbv.scenarios.mission.compare import compare
from leafnbv.scenarios.cli.dispatch import run_scenario

PRESETS = sorted(SCENARIOS_DIR.glob("*.toml"))
DEMO = SCENARIOS_DIR / "demo.toml"
REDUCED = {
    "mission": ["views.n_rows=3", "camera.width=160", "camera.height=90", "planner.budget=\"B1\"", "output.meshes=false"],
    # an 8 mm model: four runs in the store and the plant's row in the table are the case, at any model density
    "offline": ["plants.cultivars=[\"B\"]", "plants.stages=[1]", "plants.voxel=0.008", "planner.budgets=[\"B1\"]",
                "planner.oracle_time_limit=2.0", "run.workers=1"],
    # a young plant (stage 2, not 5): the grid engine's path to its tables is the case, not the plant's size
    "closed_loop_grid": ["plants.cultivars=[\"A\"]", "plants.stages=[2]", "planner.budgets=[\"B1\"]",
                         # one view (s1): the grid engine's path to its tables is the case, not the tour's length
                         "planner.methods=[\"rh-cig\"]", "views.n_columns=1", "views.n_rows=1", "camera.width=160",
                         "camera.height=90",
                         "plants.voxel=0.003", "run.workers=1",
                         "output.figure=false"],  # the grid's tables are what is checked, not each mission's figure
}


def test_presets_exist():
    names = {p.name for p in PRESETS}
    assert {"demo.toml", "paper_offline.toml", "closed_loop_grid.toml", "paper.toml"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("preset", [pytest.param(p, marks=pytest.mark.reduced_demo) if p == DEMO else p for p in PRESETS],
                         ids=lambda p: p.name)
def test_every_preset_runs_reduced(preset, tmp_path, monkeypatch, request):
    import leafnbv.scenarios.evaluation.fixed_density as fd

    kind, _ = load_scenario(preset)
    out = tmp_path / "out"
    if preset == DEMO:  # the reduced demo is the run the tests reading its outputs share (tests/scenarios/conftest.py)
        run = request.getfixturevalue("reduced_demo_run")
        assert run.overrides == REDUCED["mission"]
        s, out, f1_calls = run.summary, run.out, run.fixed_density_calls
    else:
        calls = []
        real = fd.fixed_density_f1
        monkeypatch.setattr(fd, "fixed_density_f1", lambda *a, **k: calls.append(1) or real(*a, **k))
        s = run_scenario(preset, REDUCED[kind], out, progress=False)
        f1_calls = len(calls)
    if kind == "mission":
        # the summary rewritten after the recording carries its time, the metrics were counted once
        assert f1_calls == 1 and s["timings_s"]["logging"] > 0
        assert json.loads((out / "summary.json").read_text()) == s
        assert s["status"] == "COMPLETED" and not s["partial"]
        assert s["flown_tour_m"] <= s["budget_m"] + 1e-9
        assert s["views"][0] == 0 and len(set(s["views"])) == len(s["views"]) >= 2
        assert 0 < s["f1"] <= 1
        for f in ("summary.json", "steps.csv", "reconstruction.ply", "mission.png", "mission.rrd"):
            assert (out / f).exists(), f
        rows = (out / "steps.csv").read_text().splitlines()
        assert len(rows) == s["n_views"] + 3 and rows[1].startswith("takeoff,") and rows[-1].startswith("landing,")
        for phase in ("takeoff", "landing"):  # from and back to the home pad, reported apart from the tour
            assert s[phase]["status"] == "OK" and s[phase]["flown_m"] > 0
        assert s["flown_total_m"] == pytest.approx(s["flown_tour_m"] + s["takeoff"]["flown_m"] + s["landing"]["flown_m"])
    elif kind == "closed_loop_grid":
        assert s["runs"] == s["done"] == 1
        assert "COMPLETED" in (out / "closed_loop.md").read_text()
    else:
        assert s["runs"] == s["done"] == 4
        assert "B1_20220513_a" in (out / "table_f1.md").read_text()


@pytest.mark.slow
def test_mission_is_deterministic_and_compare_prints_both(tmp_path, reduced_demo_run):
    # the shared reduced demo (recording and figure on) and the same mission again without them: what is written
    # afterwards is no part of the mission, so the numbers must be the same
    assert reduced_demo_run.overrides == REDUCED["mission"]
    a = reduced_demo_run.summary
    b = run_scenario(DEMO, REDUCED["mission"] + ["output.rrd=false", "output.figure=false"], tmp_path / "b",
                     progress=False)
    for k in ("views", "flown_tour_m", "f1", "reconstruction_points"):
        assert a[k] == b[k]
    table = compare([reduced_demo_run.out, tmp_path / "b"])
    assert "flown_tour_m" in table and table.count("COMPLETED") == 2


@pytest.mark.slow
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
    with pytest.raises(type(raised)):  # no figure: what is checked is the summary, the cloud and the steps
        run_scenario(DEMO, REDUCED["mission"] + ["output.rrd=false", "output.figure=false"], tmp_path, progress=False)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == status and s["partial"] is False and s["n_views"] == 2
    assert status != "FAILED" or "simulated crash" in s["detail"]
    assert (tmp_path / "reconstruction.ply").exists() and (tmp_path / "steps.csv").read_text().count("\n") == 4


ONE_VIEW = ["views.n_columns=1", "views.n_rows=1"]


@pytest.fixture(scope="module")
def one_view_into_a_used_folder(tmp_path_factory):
    """The reduced demo on one view (s1 alone, high up), without recording or figure, run into a folder holding an
    earlier run's outputs, a stray temporary file and a file of the user's: ``(summary, folder)``.  Shared by the
    landing test (its one-view case) and the used-folder test: what is in the folder does not touch the flight,
    and one view writes every output a longer tour does."""
    out = tmp_path_factory.mktemp("used")
    for name in ("reconstruction.ply", "mission.png", "mission.rrd"):
        (out / name).write_text("from an earlier run")
    (out / "meshes").mkdir()
    (out / "meshes" / "leaf_007.obj").write_text("old")
    (out / ".summary.json.abc123.part.json").write_text("{")
    (out / "notes.txt").write_text("mine")
    ov = REDUCED["mission"] + ["output.rrd=false", "output.figure=false"] + ONE_VIEW
    return run_scenario(DEMO, ov, out, progress=False), out


@pytest.mark.slow
def test_a_mission_into_a_used_folder_replaces_every_output(one_view_into_a_used_folder):
    """Regression: a failed run left the previous run's reconstruction and figure beside its own summary,
    and a temporary file from a killed write stayed for ever."""
    s, out = one_view_into_a_used_folder
    assert s["status"] == "COMPLETED" and s["n_views"] == 1
    assert not (out / "mission.png").exists() and not (out / "mission.rrd").exists()
    assert (out / "reconstruction.ply").read_bytes()[:3] == b"ply"
    assert not (out / "meshes" / "leaf_007.obj").exists()
    assert not list(out.glob(".*.part*"))
    assert (out / "notes.txt").read_text() == "mine"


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


@pytest.mark.parametrize("high", [ONE_VIEW, ["views.min_altitude=0.2"]], ids=["one-view", "high-rows"])
def test_landing_from_a_high_first_view_touches_nothing(tmp_path, high, request):
    """Regression (issue 22, 1): a landing from a high s1 ended ``COLLISION: landing: ground`` with the body
    resting 6 mm above the pad: pybullet's speculative contact points (positive distance, no force) were taken
    for a touch."""
    if high == ONE_VIEW:  # the one-view mission the used-folder test reads too
        s, _ = request.getfixturevalue("one_view_into_a_used_folder")
    else:
        ov = REDUCED["mission"] + ["output.rrd=false", "output.figure=false"]
        s = run_scenario(DEMO, ov + high, tmp_path, progress=False)
    assert s["status"] == "COMPLETED", s["detail"]
    assert s["landing"]["status"] == "OK" and s["landing"]["flown_m"] > 0


def test_a_second_run_into_a_folder_in_use_is_refused_before_any_work(tmp_path, capsys):
    """Regression (issue 22, 3): two runs into one --out both exited 0, leaving one's summary.json beside the
    other's mission.rrd.  The second is one error line naming the folder, exit 2, the folder untouched."""
    import subprocess
    import sys

    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"from": "the run in flight"}')
    holder = subprocess.Popen(  # a run in flight: another process holding the folder's writer lock
        [sys.executable, "-c", "import sys; from leafnbv.scenarios.mission.writer_lock import mission_folder\n"
         f"with mission_folder({str(out)!r}):\n    print('held', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["run", str(DEMO), "--out", str(out), "--no-rrd", "--set", "views.n_rows=3"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: {out}: another run is writing into this folder")
        assert f"(pid {holder.pid})" in err[0]
        assert (out / "summary.json").read_text() == '{"from": "the run in flight"}'  # nothing cleared or written
    finally:
        holder.communicate("")
    # the holder is gone: the kernel dropped its lock, and the folder is free again
    from leafnbv.scenarios.mission.writer_lock import mission_folder

    with mission_folder(out):
        with pytest.raises(LeafnbvError, match="another run is writing"):  # also within one process
            with mission_folder(out):
                pass


def test_a_mission_that_cannot_afford_its_first_view_does_not_fly(tmp_path, capsys):
    """Regression (issue 22, 2): with take-off and landing charged ([pad] charge) and a pad 5 m out, B1 cannot
    pay the take-off to s1 and the landing back; the mission flew anyway, used 461.5 % of the budget and
    printed 'flown -0.000 m'.  Now: one error line, exit 2, nothing flown, the summary says why."""
    out = tmp_path / "out"
    ov = [x for o in REDUCED["mission"] + ["pad.charge=true", "pad.outside=5.0"] for x in ("--set", o)]
    assert main(["run", str(DEMO), "--out", str(out), "--no-rrd", *ov]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip() and "view/s]" not in ln]  # no progress bar
    assert len(err) == 1 and err[0].startswith("error: budget B1 (") and "cannot pay the take-off" in err[0], err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "FAILED" and "cannot pay the take-off" in s["detail"] and s["n_views"] == 0
    assert s.get("takeoff") is None and not (out / "steps.csv").exists()  # it never left the pad


def test_the_tour_flown_is_never_negative():
    """Regression (issue 22, 2): with no tour flown, flown_total - take-off - landing came out -2e-16 in floating
    point and the terminal printed 'flown -0.000 m'."""
    from leafnbv.scenarios.mission.record import FlightRecord, Transit

    a, c = 2.52342948498507, 1.55350050175778  # (0 + a + c) - a - c == -2.2e-16
    takeoff, landing = Transit("takeoff", a, a, 1.0, 0.0, "OK"), Transit("landing", c, c, 2.0, 0.0, "OK")
    flight = FlightRecord(flown_total=0.0 + a + c, planned_total=0.0 + a + c, takeoff=takeoff, landing=landing)
    assert flight.flown_total - a - c < 0  # the arithmetic that printed -0.000
    assert flight.flown_tour == 0.0 and f"{flight.flown_tour:.3f}" == "0.000"


def test_a_charged_take_off_that_fits_the_budget_is_not_refused():
    from leafnbv.planner.views import budgets
    from leafnbv.scenarios.mission.affordable import BudgetError, check_first_view
    from leafnbv.scenarios.mission.geometry import mission_geometry
    from leafnbv.scenarios.config.plants import load_cloud

    _, s = load_scenario(DEMO, REDUCED["mission"] + ["pad.charge=true"])
    geo = mission_geometry(s, load_cloud(s.plant))
    b1 = budgets(geo.cands.radius)["B1"]
    need = (geo.takeoff().planned_length + geo.landing().planned_length) * (1 + s.planner.reserve_margin)
    assert need < b1
    check_first_view(s, geo, b1)  # the default pad beside the plant: affordable
    with pytest.raises(BudgetError, match="cannot pay the take-off"):
        check_first_view(s, geo, 0.99 * need)


@pytest.fixture(scope="module")
def reference_runs(tmp_path_factory):
    """``reference_runs(name)``: the reduced mission as is ("default"), with a 5 cm planner model ("voxel"), and with
    a camera that sees to 15 cm only ("far"); labelled by the camera (a perfect segmenter), so that what is
    measured is the reference G, not what a 5 cm model does to model labels (issue 23).  Each is flown once, when a
    test first asks for it: each test needs two of the three (and under xdist the two tests may land on two
    workers)."""
    ov = REDUCED["mission"] + ["output.rrd=false", "output.figure=false", 'reconstruction.labels="camera"']
    variants = {"default": [], "voxel": ["plant.voxel=0.05"], "far": ["camera.far=0.15"]}
    done = {}

    def run(name):
        if name not in done:
            done[name] = run_scenario(DEMO, ov + variants[name], tmp_path_factory.mktemp(name), progress=False)
        return done[name]

    return run


def test_the_f1_reference_is_the_true_plant_whatever_the_planner_is_given(reference_runs):
    """Regression (issue 22, 4): G was the planner model's points, so plant.voxel=0.05 left 69 reference points and
    F1 0.006.  G is the true leaves at a fixed 1.5 mm, whatever plant.voxel."""
    d, v = reference_runs("default"), reference_runs("voxel")
    assert d["reference_points"] == v["reference_points"] > 1000
    assert v["f1"] > 0.5 * d["f1"] > 0  # a coarse planner model plans worse; the metric does not collapse
    for s in (d, v):  # recall against every true leaf point, beside G's
        assert s["leaf_points"] == d["leaf_points"] >= s["reference_points"]
        assert 0 < s["recall_all_leaves"] <= s["recall"] <= 1


def test_a_camera_that_sees_less_does_not_score_higher(reference_runs):
    """Regression (issue 22, 4): G was what the mission's own camera could see, so camera.far=0.15 shrank G and
    raised F1 from 0.49 to 0.81."""
    d, f = reference_runs("default"), reference_runs("far")
    assert f["reference_points"] == d["reference_points"]  # G does not depend on the camera flown
    assert f["f1"] < d["f1"] and f["recall"] < d["recall"] and f["recall_all_leaves"] < d["recall_all_leaves"]


# views 1 m farther out than the plant's edge see nothing with the camera's 0.5 m far plane, as 10 m would
# (10 m is the schema's limit: its B1 of 63 m flew ~126 s of physics for the same verdict)
@pytest.mark.parametrize("blind", [["views.standoff=1.0"], ["camera.far=0.06"], ["plant.file=FAR_LEAF"]],
                         ids=["standoff-1m", "far-plane-short-of-the-views", "a-leaf-10m-away"])
def test_a_mission_that_sees_no_leaf_says_so_and_exits_2(tmp_path, capsys, blind):
    """Regression (issue 22, 5): a mission whose views saw no leaf printed 'F1 0.00 %' beside f1: null in
    summary.json.  Now the summary says "no view saw a leaf" (f1, precision, recall null; recall of all leaf
    points 0) and ``run`` ends in one error line with exit 2, its outputs kept."""
    far = tmp_path / "far.xyz"  # two leaves 10 m apart on a stem: the cylinder is 10 m wide
    far.write_text("//X Y Z R G B class instance\n" + "".join(
        f"{x} {y} 100 40 170 60 1 {k}\n" for k, pts in ((1, [(0, 0), (5, 0), (10, 0), (0, 5)]),
                                                          (2, [(10000, 0), (10005, 0), (10000, 5)])) for x, y in pts)
        + "0 0 0 100 100 100 2 3\n0 0 50 100 100 100 2 3\n")
    blind = [b.replace("FAR_LEAF", json.dumps(str(far))) for b in blind]
    out = tmp_path / "out"
    # one view (s1 alone, which sees no leaf in each of the three cases as every view does): what is checked is
    # the summary's verdict, null scores and exit code when nothing was seen, which do not depend on the tour's length
    ov = [x for o in REDUCED["mission"] + ["output.figure=false"] + blind + ONE_VIEW for x in ("--set", o)]
    assert main(["run", str(DEMO), "--out", str(out), "--no-rrd", *ov]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error")]
    assert len(err) == 1 and err[0].startswith("error: no view saw a leaf"), err
    assert str(out) in err[0]  # where the outputs are
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "COMPLETED" and s["saw_leaf"] is False and "no view saw a leaf" in s["detail"]
    assert s["f1"] is None and s["precision"] is None and s["recall"] is None and s["reconstruction_points"] == 0
    assert s["recall_all_leaves"] == 0.0 and s["leaf_points"] > 0
