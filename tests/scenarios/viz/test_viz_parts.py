"""The recordings' small parts, by hand: classes, frustum outlines, new-voxel filtering, labels, the eye."""

import numpy as np

from leafnbv.scenarios.viz.blueprints import eye_for
from leafnbv.scenarios.viz.mission_png import _ranges
from leafnbv.scenarios.viz.mission_rrd import _NewVoxels
from leafnbv.scenarios.viz.rerun import FIRST_LEAF, NOT_A_LEAF, leaf_class_ids
from leafnbv.scenarios.viz.validation_rrd import BOTH, HPR_ONLY, NEITHER, RENDER_ONLY, agreement_classes, frustum_strips
from leafnbv.sim.camera import Intrinsics


def test_agreement_classes_by_hand():
    cls = agreement_classes(5, hpr=np.array([0, 1]), rendered=np.array([1, 2]))
    assert cls.tolist() == [HPR_ONLY, BOTH, RENDER_ONLY, NEITHER, NEITHER]


def test_leaf_class_ids_leave_room_for_no_return_and_not_a_leaf():
    assert leaf_class_ids(np.array([-1, 0, 3])).tolist() == [NOT_A_LEAF, FIRST_LEAF, FIRST_LEAF + 3]


def test_frustum_outline_is_the_cameras_pyramid():
    k = Intrinsics.from_fov(200, 100, 90.0, 60.0)
    cam = np.eye(4)
    cam[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # RDF: looking along world +x, z up
    cam[:3, 3] = [1.0, 2.0, 3.0]
    strips = frustum_strips(cam, k, depth=0.1)
    assert len(strips) == 5 and all(np.allclose(s[0], cam[:3, 3]) for s in strips[:4])
    rim = strips[4]
    assert np.allclose(rim[0], rim[-1]) and np.allclose(rim[:4, 0], 1.1)  # 0.1 m ahead along +x
    assert np.allclose(np.ptp(rim[:4, 1]), 2 * 0.1 * np.tan(np.radians(45)))  # 90 deg across
    assert np.allclose(np.ptp(rim[:4, 2]), 2 * 0.1 * np.tan(np.radians(30)))  # 60 deg up-down


def test_new_voxels_keep_each_voxel_once_across_captures():
    nv = _NewVoxels(0.01)
    a = np.array([[0.001, 0, 0], [0.002, 0, 0], [0.015, 0, 0]])
    assert nv.keep(a).tolist() == [True, False, True]
    b = np.array([[0.004, 0.0, 0.0], [0.0, -0.005, 0.0], [0.016, 0.0, 0.0]])
    assert nv.keep(b).tolist() == [False, True, False]
    assert nv.keep(np.zeros((0, 3))).tolist() == []


def test_view_ranges_read_as_a_person_writes_them():
    assert _ranges([0, 1, 2, 5, 7, 8]) == "0\u20132, 5, 7\u20138"
    assert _ranges([4]) == "4"


def test_the_eye_looks_at_the_plant_from_the_candidates_side_and_above():
    centre = np.array([0.0, 0.0, 0.2])
    cams = np.array([[0.3, 0.0, 0.1], [0.0, 0.3, 0.3]])
    eye, target = eye_for(centre, cams, 0.3)
    eye = np.asarray(eye)
    assert eye[0] > 0 and eye[1] > 0 and eye[2] > centre[2]
    assert np.linalg.norm(eye[:2]) > 0.3  # outside the candidates' cylinder
    assert np.allclose(target[:2], centre[:2])


def test_the_screenshot_script_names_what_is_missing(monkeypatch, tmp_path, capsys):
    from leafnbv.scenarios.viz import screenshots

    monkeypatch.setattr(screenshots.shutil, "which", lambda name, path=None: None)
    monkeypatch.setattr(screenshots, "glob", lambda pattern: [])
    assert screenshots.main([str(tmp_path / "x.rrd"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: headless viewer: missing xvfb (Xvfb) and mesa-vulkan-drivers (lavapipe)")
    assert "apt-get install xvfb mesa-vulkan-drivers" in err and err.count("\n") == 1
