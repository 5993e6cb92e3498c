"""HPR-versus-rendering validation: set agreement by hand, and a reduced run read back from its .rrd."""

import csv
import json

import numpy as np
import pytest

from leafnbv.scenarios.viz.readback import read_recording
from leafnbv.scenarios.viz.validation_rrd import BOTH, HPR_ONLY, RENDER_ONLY
from leafnbv.scenarios.validate.visibility import agreement, validate_plant
from leafnbv.sim.camera import Intrinsics
from leafnbv.sim.plant.cloud import PLANT_CLASSES
from leafnbv.sim.plant.generator import generate_plant


def test_agreement_by_hand():
    mask = np.array([True, True, True, True, True, False])
    a = agreement(np.array([0, 1, 2, 5]), np.array([1, 2, 3]), mask)  # index 5 is masked out
    assert (a.n_hpr, a.n_render, a.n_both) == (3, 3, 2)
    assert a.iou == pytest.approx(2 / 4) and a.precision == pytest.approx(2 / 3) and a.recall == pytest.approx(2 / 3)
    assert agreement(np.array([], int), np.array([], int), mask).iou == 1.0


@pytest.mark.slow
def test_reduced_validation_writes_tables_and_a_readable_recording(tmp_path):
    cloud = generate_plant("B", 1, 0).cloud.voxel_downsample(0.003)
    rrd = tmp_path / "v.rrd"
    # a quarter-size D405 (212 x 120, the same field of view): the tables, the recording and their agreement with
    # each other are the case, not the depth image's resolution (rendering was a quarter of this test's CPU at 0.5)
    s = validate_plant(cloud, tmp_path / "out", intrinsics=Intrinsics.d405().scaled(0.25), radii=(5.0, 50.0),
                       rrd=rrd, progress=False)
    assert s["views"] == 24
    for k in ("mean_iou", "mean_precision", "mean_recall", "mean_iou_frustum"):
        assert 0.0 < s[k] <= 1.0
    assert s["best_radius"] in (5.0, 50.0) and len(s["planner_effect"]) == 3
    saved = json.loads((tmp_path / "out" / "validation.json").read_text())
    assert saved["mean_iou"] == s["mean_iou"]
    assert (tmp_path / "out" / "views.csv").read_text().count("\n") == 25
    assert (tmp_path / "out" / "leaves.csv").read_text().count("\n") == 1 + 24 * cloud.n_leaves
    c = read_recording(rrd)
    for e in ("/metrics/iou", "/metrics/iou_frustum", "/world/camera", "/world/camera/depth", "/world/camera/leaves"):
        assert sorted(set(c.times(e, "view"))) == list(range(24)), e
    # the agreement: model points once (static), then per view only their classes
    assert c.entities["/world/agreement"].static and sorted(c.times("/world/agreement", "view")) == list(range(24))
    classes = [np.asarray(v) for v in c.column("/world/agreement", "Points3D:class_ids") if v is not None]
    model = cloud.crop_classes(PLANT_CLASSES).voxel_downsample(0.0015)
    leaf = model.leaf_index >= 0
    assert len(classes) == 24 and all(len(k) == len(model) for k in classes)
    with open(tmp_path / "out" / "views.csv") as fh:
        rows = list(csv.DictReader(fh))
    for k, row in zip(classes, rows):  # on leaf points the classes count what views.csv reports
        assert np.sum(k[leaf] == BOTH) == int(row["n_both"])
        assert np.sum(k[leaf] == BOTH) + np.sum(k[leaf] == HPR_ONLY) == int(row["n_hpr"])
        assert np.sum(k[leaf] == BOTH) + np.sum(k[leaf] == RENDER_ONLY) == int(row["n_render"])
    # every candidate's frustum (5 strips each) is drawn, grey; the current one is world/camera
    (strips,) = c.column("/world/candidates/frustums", "LineStrips3D:strips")
    assert len(strips) == 24 * 5
    # the blueprint opens on the agreement: the leaf-coloured plant and the depth cloud hidden in 3D
    (scene,) = c.views_of("3D")
    for e in ("/world/plant", "/world/camera/depth", "/world/camera/leaves"):
        assert scene.overrides[e]["EntityBehavior:visible"] is False
    assert "/world/agreement" not in scene.overrides
    assert sorted(v.contents[0] for v in c.views_of("2D")) == ["$origin/depth", "$origin/leaves"]
    assert c.panels["time_panel"]["TimePanelBlueprint:timeline"] == "view"
    assert "/world/scene/ground" in c.entities and "/legend" in c.entities
