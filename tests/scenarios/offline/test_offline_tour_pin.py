"""Pins: offline tours of attention, CIG and RH-CIG on a small generated plant at B1 (issue 21, item 4).

Measured on the code before the tour loop was written once (commit 62b092f), for each model source the
offline planner has (``truth``: the paper's; ``observed``: re-planned on what each view saw; ``prior``).  The
view sequences and the F1 values are pinned in separate asserts: a change to how the F1 reference is computed
moves the F1 pins (re-measure them then) but must not move a view.
"""

import pytest

from leafnbv import SCENARIOS_DIR
from leafnbv.scenarios.config.offline import load_offline
from leafnbv.scenarios.config.plants import plant_specs
from leafnbv.scenarios.offline.runner import prepare_plant, run_method

PAPER = SCENARIOS_DIR / "paper_offline.toml"
SMALL = ['plants.cultivars=["B"]', "plants.voxel=0.004", 'planner.methods=["attention", "cig", "rh-cig"]']

# (model source, plant stage) -> method -> (views, F1)
PINS = {
    ("truth", 1): {
        "attention": ([0, 16, 7, 3, 13, 2, 4, 1], 0.988360492184902),
        "cig": ([0, 16, 7, 3, 13, 15, 1, 4, 2], 0.9895366218236173),
        "rh-cig": ([0, 16, 2, 7, 4, 8, 12, 13, 5, 3, 1], 0.991880695940348),
    },
    ("observed", 2): {
        "attention": ([0, 16, 1, 3, 2, 4, 13, 8, 9, 10, 12, 11], 0.9412992553203628),
        "cig": ([0, 16, 3, 1, 2, 4, 13, 8, 9, 12, 10, 11], 0.9412992553203628),
        "rh-cig": ([0, 12, 1, 2, 3, 4, 8, 16, 17, 9, 10, 11, 13, 6, 5], 0.9516716939886659),
    },
    ("prior", 2): {
        "rh-cig": ([0, 16, 2, 7, 4, 8, 12, 13, 5, 3, 1], 0.957142333256817),
    },
}


@pytest.mark.parametrize("source, stage", list(PINS), ids=[k[0] for k in PINS])
def test_offline_tours_at_b1_are_pinned(source, stage):
    s = load_offline(PAPER, SMALL + [f"plants.stages=[{stage}]", f'planner.model="{source}"'])
    (spec,) = plant_specs(s.plants)
    pp = prepare_plant(spec, s)
    rows = {m: run_method(spec, s, pp, "B1", m) for m in PINS[(source, stage)]}
    assert {m: r["sequence"] for m, r in rows.items()} == {m: v for m, (v, _) in PINS[(source, stage)].items()}
    # F1 apart from the views: it moves when the F1 reference does, the views must not
    for m, (_, f1) in PINS[(source, stage)].items():
        assert rows[m]["f1"] == pytest.approx(f1, abs=1e-9), m
