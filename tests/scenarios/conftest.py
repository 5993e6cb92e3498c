"""Fixtures of the scenario tests: small sweep files over the offline grid, and the reduced demo run shared by the
tests that read its outputs."""

from functools import partial
from pathlib import Path

import pytest

from leafnbv import SCENARIOS_DIR

SMALL = """kind = "sweep"
base = "{base}"
[set]
"plants.cultivars" = ["B"]
"plants.stages" = {stages}
"plants.voxel" = {voxel}
"planner.budgets" = ["B1", "B2"]
"planner.methods" = ["attention", "cig"]
{extra}
"""


def write_sweep_file(tmp_path, stages="[1, 2]", voxel=0.004, extra="", name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(SMALL.format(base=SCENARIOS_DIR / "paper_offline.toml", stages=stages, voxel=voxel, extra=extra))
    return p


@pytest.fixture
def sweep_file(tmp_path):
    """``sweep_file(stages="[1, 2]", voxel=0.004, extra="", name="s.toml")``: a sweep of cultivar B plants,
    budgets B1-B2, attention and CIG, written into the test's tmp_path; ``extra`` is appended TOML."""
    return partial(write_sweep_file, tmp_path)


REDUCED_DEMO = ["views.n_rows=3", "camera.width=160", "camera.height=90", 'planner.budget="B1"', "output.meshes=false"]
"""The reduced demo (3 rows of views, a small camera, budget B1) with its recording and figure on: the one run
of :func:`reduced_demo_run` (the tour of tests/scenarios/mission/test_demo_tour_pin.py, with outputs)."""


@pytest.fixture(scope="session")
def reduced_demo_run(tmp_path_factory):
    """One reduced demo mission through ``leafnbv run``'s path (``run_scenario``), shared by the tests that
    read its outputs (once per xdist worker that gets one of them): ``SimpleNamespace(overrides, summary, out,
    record, fixed_density_calls)``, ``overrides`` being :data:`REDUCED_DEMO`.

    ``summary`` is what ``run_scenario`` returned; ``out`` its folder (summary.json, steps.csv,
    reconstruction.ply, mission.png, mission.rrd); ``record`` the ``MissionRecord`` the run wrote them from
    (caught on its way out of ``session.run_mission``); ``fixed_density_calls`` how often the mission computed
    the fixed-density F1.  Readers only: a test must not write into ``out``.  Per worker, not across them: the
    record is an object in this process (and results are not pickled)."""
    from types import SimpleNamespace

    import leafnbv.scenarios.evaluation.fixed_density as fd
    import leafnbv.scenarios.mission.session as session
    from leafnbv.scenarios.cli.dispatch import run_scenario

    calls, records = [], []
    real_f1, real_run = fd.fixed_density_f1, session.run_mission
    out = tmp_path_factory.mktemp("reduced-demo") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(fd, "fixed_density_f1", lambda *a, **k: calls.append(1) or real_f1(*a, **k))
        mp.setattr(session, "run_mission", lambda *a, **k: records.append(real_run(*a, **k)) or records[-1])
        summary = run_scenario(SCENARIOS_DIR / "demo.toml", REDUCED_DEMO, out, progress=False)
    (record,) = records
    return SimpleNamespace(overrides=list(REDUCED_DEMO), summary=summary, out=out, record=record,
                           fixed_density_calls=len(calls))
