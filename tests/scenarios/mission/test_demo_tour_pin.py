"""Pins: the reduced demo mission's tour and the MAVLink scan planned on its geometry (issue 21, item 4).

Measured on the code before the tour loop was written once (commit 62b092f); a refactor of the loop, the
model builder or the loader must leave them exactly as they are.  The view sequences and the F1 are pinned in
separate asserts on purpose: a change to how the F1 reference G is computed moves the F1 pins (re-measure
them then) but must not move a view.
"""

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.mavlink.scan import plan_scan
from leafnbv.scenarios.config.plants import load_cloud

DEMO = SCENARIOS_DIR / "demo.toml"
REDUCED = ["views.n_rows=3", "camera.width=160", "camera.height=90", 'planner.budget="B1"', "output.meshes=false"]

DEMO_VIEWS = [0, 3, 6, 4, 5, 2, 1]
"""Re-measured when issue 23's realistic defaults (correlated stereo noise, flying pixels and holes; a VIO pose
estimate with registration; observe matched by geometry through model labels) met issue 21's world meshes (a
scan's leaves as sheets on their own points): the same views as before both.  Issue 23 on the Poisson world
alone gave [0, 4, 6, 7, 3, 2, 1]."""
DEMO_F1 = 0.16156162217409992
"""The running paper F1 (2 mm, every point, world frame) of the frames as placed at capture, on the views above.
Re-measured when registration's gate took in the fit's own error (issue 23's mocap study: the gate on the prior
alone dropped most ICP edges between noisy frames; the views did not move).  Before: 0.13601594224646313
(gate on the prior alone), 0.1340278816328339 (issue 23 on the Poisson world), 0.1300182297013684 (sheet world, ideal chain),
0.13933851909918124 (Poisson world, ideal chain; issue 22, item 4)."""
SCAN_VIEWS = (0, 6, 8, 5, 2, 1)


@pytest.fixture(scope="module")
def reduced_demo():
    _, s = load_scenario(DEMO, REDUCED)
    return s, load_cloud(s.plant)


def test_reduced_demo_flies_the_pinned_tour(reduced_demo_run):
    """The reduced demo as ``leafnbv run`` flies it: the session-wide run (tests/scenarios/conftest.py), whose
    overrides are this file's."""
    assert reduced_demo_run.overrides == REDUCED
    rec = reduced_demo_run.record
    assert str(rec.status) == "COMPLETED"
    assert rec.sequence == DEMO_VIEWS
    assert [st.view for st in rec.steps] == DEMO_VIEWS
    # F1 apart from the views: it moves when the F1 reference does, the views must not
    assert rec.steps[-1].f1 == pytest.approx(DEMO_F1, abs=1e-9)


def test_mavlink_scan_plans_the_pinned_tour(reduced_demo):
    s, cloud = reduced_demo
    assert plan_scan(s, cloud).sequence == SCAN_VIEWS
