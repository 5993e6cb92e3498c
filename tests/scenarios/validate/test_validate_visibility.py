"""HPR-versus-rendering validation: set agreement by hand, and a reduced run read back from its .rrd."""

import json

import numpy as np
import pytest

from leafnbv.scenarios.viz.rerun import entity_rows
from leafnbv.scenarios.validate.visibility import agreement, validate_plant
from leafnbv.sim.camera import Intrinsics
from leafnbv.sim.plant.generator import generate_plant


def test_agreement_by_hand():
    mask = np.array([True, True, True, True, True, False])
    a = agreement(np.array([0, 1, 2, 5]), np.array([1, 2, 3]), mask)  # index 5 is masked out
    assert (a.n_hpr, a.n_render, a.n_both) == (3, 3, 2)
    assert a.iou == pytest.approx(2 / 4) and a.precision == pytest.approx(2 / 3) and a.recall == pytest.approx(2 / 3)
    assert agreement(np.array([], int), np.array([], int), mask).iou == 1.0


def test_reduced_validation_writes_tables_and_a_readable_recording(tmp_path):
    cloud = generate_plant("B", 1, 0).cloud.voxel_downsample(0.003)
    rrd = tmp_path / "v.rrd"
    s = validate_plant(cloud, tmp_path / "out", intrinsics=Intrinsics.d405().scaled(0.5), radii=(5.0, 50.0),
                       rrd=rrd, progress=False)
    assert s["views"] == 24
    for k in ("mean_iou", "mean_precision", "mean_recall", "mean_iou_frustum"):
        assert 0.0 < s[k] <= 1.0
    assert s["best_radius"] in (5.0, 50.0) and len(s["planner_effect"]) == 3
    saved = json.loads((tmp_path / "out" / "validation.json").read_text())
    assert saved["mean_iou"] == s["mean_iou"]
    assert (tmp_path / "out" / "views.csv").read_text().count("\n") == 25
    assert (tmp_path / "out" / "leaves.csv").read_text().count("\n") == 1 + 24 * cloud.n_leaves
    rows = entity_rows(rrd)
    assert rows["/metrics/iou"] == 24 and rows["/metrics/iou_frustum"] == 24
    assert rows["/world/agreement"] >= 24  # 24 clouds + the annotation context
    assert "/world/plant" in rows and "/world/candidates/view_00/depth" in rows
    assert sum(1 for e in rows if e.startswith("/world/candidates/view_") and e.endswith("/depth")) == 24
