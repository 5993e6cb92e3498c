"""The flown pipeline (issue 23, items 3-5): fusion averages agreeing views, model labels come from geometry,
registration pulls drifted frames back and does not spoil motion-capture poses."""

import dataclasses

import numpy as np
import pytest

from leafnbv.scenarios.mission.reconstruction import FlownReconstruction
from leafnbv.sim.camera import Intrinsics, NoiseModel, render
from leafnbv.sim.state_estimate import EstimateModel, PoseEstimator, pose_error
from leafnbv.sim.world import SimWorld

K = dataclasses.replace(Intrinsics.d405(424, 240), far=0.5)
PLATE_Z = 0.05


def _look_down(x, y, z, tilt_deg=0.0):
    c, s = np.cos(np.radians(tilt_deg)), np.sin(np.radians(tilt_deg))
    r = np.diag([1.0, -1.0, -1.0]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = r, [x, y, z]
    return t


def _scene(w):
    """A plate with three blocks on it: structure every axis of a registration can lock onto."""
    pb = w.pb
    w.add_ground(0.0)
    for half, pos in (([0.08, 0.08, 0.005], [0, 0, PLATE_Z - 0.005]), ([0.015, 0.02, 0.012], [0.03, 0.02, PLATE_Z + 0.012]),
                      ([0.02, 0.01, 0.02], [-0.03, -0.02, PLATE_Z + 0.02]), ([0.01, 0.01, 0.008], [0.0, -0.05, PLATE_Z + 0.008])):
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=w.client)
        pb.createMultiBody(0, col, col, basePosition=pos, physicsClientId=w.client)


def _plate_points():
    u, v = np.meshgrid(np.linspace(-0.07, 0.07, 80), np.linspace(-0.07, 0.07, 80))
    return np.c_[u.ravel(), v.ravel(), np.full(u.size, PLATE_Z)]


def _pipeline(method="raw", labels="model", estimate="truth", registration=False, noise=NoiseModel(), tol=0.004):
    model = _plate_points()
    keys = np.tile([1, 7], (len(model), 1))  # one leaf: class 1, instance 7
    return FlownReconstruction(method, labels, tol, registration, 2.5, 0.001, EstimateModel(estimate), noise,
                               model, keys, np.array([[1, 7]]))


def _fly(pipe, poses, noise, estimate="truth", seed=0, *more):
    """``pipe`` (and each of ``more``) fed the frames rendered at ``poses``: each pipeline gets the same frames
    and pose estimates (one render per pose, not one per pipeline)."""
    est = PoseEstimator(EstimateModel(estimate), np.random.default_rng(seed), np.zeros(3))
    rng = np.random.default_rng(seed + 1)
    with SimWorld() as w:
        _scene(w)
        for i, (cam, dist) in enumerate(poses):
            frame = render(w, cam, K, noise, rng)
            pose = est.estimate(cam, dist)
            for p in (pipe, *more):
                p.add(i, frame, pose, dist)
    return pipe


POSES = [(_look_down(0.01 * i, -0.005 * i, 0.22, 4 * i - 8), 0.3 * i) for i in range(5)]


def test_model_labels_come_from_geometry():
    pipe = _fly(_pipeline(labels="model"), POSES[:1], None)
    f = pipe.frames[0]
    world = pipe.world_points(f)
    on = np.abs(world[:, 2] - PLATE_Z) < 0.001
    assert np.all(f.ids[on & (np.abs(world[:, 0]) < 0.06) & (np.abs(world[:, 1]) < 0.06)] == 7)
    assert np.all(f.ids[world[:, 2] < 0.01] == -1)  # the ground, far from every model point
    # the blocks stand more than the tolerance off the model's plate: not leaf, though the camera saw them
    assert np.all(f.ids[world[:, 2] > PLATE_Z + 0.006] == -1)


def test_fusion_averages_the_views_where_they_agree():
    noise = NoiseModel(correlation_px=0.0, flying_pixels=0.0, holes=0.0, dropout=0.0)
    # a label tolerance far above the noise, so that labelling does not truncate the noise it is measured by
    # both pipelines fed the same five frames (before: two flights with the same seeds rendered them twice)
    raw, fused = _pipeline("raw", noise=noise, tol=0.03), _pipeline("fused", noise=noise, tol=0.03)
    _fly(raw, POSES, noise, "truth", 0, fused)

    def spread(pipe):
        p, _ = pipe.cloud()
        flat = (p[:, 0] > 0.05) & (p[:, 0] < 0.07) & (np.abs(p[:, 1]) < 0.07)  # open plate, clear of the blocks
        flat &= np.abs(p[:, 2] - PLATE_Z) < 0.015
        return np.std(p[flat, 2] - PLATE_Z)

    # five views at independent noise: the fused depth error is well below a single frame's
    assert spread(fused) < 0.7 * spread(raw)


def _drifted_vio(noise):
    """The five POSES flown with a VIO estimate drifting 1 % of the distance, registered: ``(pipeline, rel)``,
    ``rel`` (4, 2) metres: each later frame's position error relative to the first frame (the map's frame: a
    global offset is not observable), as estimated and as registered."""
    drift = dataclasses.replace(EstimateModel("vio"), vio_drift=0.01)
    pipe = _pipeline(estimate="vio", registration=True, noise=noise)
    pipe.estimate = drift
    est = PoseEstimator(drift, np.random.default_rng(0), np.zeros(3))
    rng = np.random.default_rng(1)
    with SimWorld() as w:
        _scene(w)
        for i, (cam, dist) in enumerate(POSES):
            pipe.add(i, render(w, cam, K, noise, rng), est.estimate(cam, dist), dist)
    first = pipe.frames[0]
    rel = np.array([(pose_error(np.linalg.inv(first.estimated) @ f.estimated, np.linalg.inv(first.true) @ f.true)[0],
                     pose_error(np.linalg.inv(first.pose) @ f.pose, np.linalg.inv(first.true) @ f.true)[0])
                    for f in pipe.frames[1:]])
    return pipe, rel


def test_registration_pulls_drifted_frames_back():
    pipe, rel = _drifted_vio(NoiseModel(correlation_px=0.0, flying_pixels=0.0, holes=0.0))
    e = pipe.pose_errors()
    assert rel[-1, 0] > 0.008  # the drift was there
    # registration pulls the most drifted frame back by a quarter here (a plate and three blocks at 424 x 240,
    # sigma ~3.5 mm); without it nothing moves.  On the flown demo it halves the mean pose error (EXPERIMENTS.md)
    assert rel[-1, 1] < 0.85 * rel[-1, 0]
    assert np.mean(rel[:, 1]) < 0.95 * np.mean(rel[:, 0])
    assert len(e) == len(POSES)


def test_registration_does_not_spoil_motion_capture():
    noise = NoiseModel()
    pipe = _fly(_pipeline(estimate="mocap", registration=True, noise=noise), POSES, noise, estimate="mocap")
    e = pipe.pose_errors()
    before = np.mean([x["estimate_error_m"] for x in e])
    after = np.mean([x["registered_error_m"] for x in e])
    assert after < before + 0.0005


def test_registration_keeps_fits_between_noisy_frames():
    """Regression (issue 23): a gate on the prior alone dropped 8 of the 9 ICP edges between frames with the
    full sensor noise (their correction was mostly the fit's own error), so the drifted frames stayed drifted."""
    pipe, rel = _drifted_vio(NoiseModel())  # correlated noise, flying pixels, holes
    assert pipe.icp_edges["kept"] > pipe.icp_edges["tried"] // 2
    # relative to the first frame the drift averages 7.4 mm; the gate on the prior alone left 4.4 mm, now 2.6 mm
    assert np.mean(rel[:, 1]) < 0.45 * np.mean(rel[:, 0])


def test_the_same_frames_register_to_the_same_bits():
    """Open3D's ICP sums in parallel on TBB, split differently from call to call: on two threads the registered
    poses of the same frames differed in their last bits from run to run.  leafnbv registers on one thread
    (leafnbv.open3d_threads); afterwards Open3D's thread limit is what it was."""
    import open3d as o3d

    from leafnbv.open3d_threads import one_thread

    before = o3d.utility.get_max_threads()
    runs = [_drifted_vio(NoiseModel())[0] for _ in range(2)]
    poses = {b"".join(f.pose.tobytes() for f in p.frames) for p in runs}
    assert len(poses) == 1 and len(runs[0].frames) == len(POSES)
    assert o3d.utility.get_max_threads() == before
    with one_thread(), one_thread():  # nested blocks: the limit holds until the outer one closes
        assert o3d.utility.get_max_threads() == 1
    assert o3d.utility.get_max_threads() == before


def test_a_tsdf_reconstruction_is_the_same_every_time():
    """Open3D extracts the TSDF grid's surface points in an order that changes from call to call on several
    threads; the merge keeps the first point of each 1 mm cell, so the reconstruction changed with it."""
    noise = NoiseModel()
    pipe = _fly(_pipeline(method="tsdf", noise=noise), POSES, noise)
    (p1, l1), (p2, l2) = pipe.cloud(), pipe.cloud()
    assert len(p1) > 100 and p1.tobytes() == p2.tobytes() and l1.tobytes() == l2.tobytes()
