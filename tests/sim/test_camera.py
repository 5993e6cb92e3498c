"""The depth camera against geometry with known answers: planes, a sphere, two labelled leaves."""

import numpy as np
import pytest

from leafnbv.planner.views import look_at_rotation
from leafnbv.sim.plant import organs
from leafnbv.sim.camera import Intrinsics, NoiseModel, render
from leafnbv.sim.plant.obj import write_obj
from leafnbv.sim.world import SimWorld


def pose(pos, target=(0, 0, 0), roll=False):
    pos = np.asarray(pos, float)
    t = np.eye(4)
    r = look_at_rotation(pos, np.asarray(target, float))
    if roll:
        r = r @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    t[:3, :3], t[:3, 3] = r, pos
    return t


def test_intrinsics_from_fov():
    k = Intrinsics.d405()
    assert (k.width, k.height) == (424, 240)
    assert k.fx == pytest.approx(212 / np.tan(np.radians(43.5)))
    assert k.fy == pytest.approx(120 / np.tan(np.radians(29)))
    with pytest.raises(ValueError):
        Intrinsics(10, 10, 5, 5, 5, 5, near=0.5, far=0.1)


@pytest.mark.parametrize("pos, roll", [((0, 0, 0.3), False), ((0, -0.2, 0.25), False), ((0.2, 0.05, 0.25), True)])
@pytest.mark.parametrize("k", [Intrinsics.d405(), Intrinsics(200, 120, 150.0, 140.0, 90.3, 66.7)])
def test_plane_depth_and_back_projection_sub_millimetre(pos, roll, k):
    with SimWorld() as w:
        w.add_ground(0.0)
        t = pose(pos, roll=roll)
        f = render(w, t, k)
    assert f.valid.mean() > 0.5  # the rest of the plane lies beyond the 0.5 m range
    p, _ = f.points_world()
    assert np.abs(p[:, 2]).max() < 1e-4  # every back-projected point on the plane z = 0
    if pos == (0, 0, 0.3):
        assert np.nanmax(np.abs(f.depth - 0.3)) < 1e-4


def test_sphere_at_known_distance(tmp_path):
    r, centre = 0.05, np.array([0.0, 0.0, 0.2])
    v, tri = organs.ellipsoid((r, r, r), nu=96, nv=192)
    path = write_obj(tmp_path / "sphere.obj", v + centre, tri, two_sided=True)
    with SimWorld() as w:
        w.add_mesh_body(path)
        f = render(w, pose([0.3, 0, 0.2], centre))
    p, _ = f.points_world()
    assert len(p) > 1000
    assert np.abs(np.linalg.norm(p - centre, axis=1) - r).max() < 5e-4  # facets: < 0.1 mm sag
    assert np.nanmin(f.depth) == pytest.approx(0.3 - r, abs=5e-4)


def test_segmentation_labels_match_the_leaf_hit(tmp_path):
    from leafnbv.sim.plant.cloud import PlantCloud

    # two flat square "leaves" side by side at z = 0.1, and a stem point cluster
    g = np.linspace(0, 0.04, 41)
    sq = np.array([[x, y, 0.1] for x in g for y in g])
    pts = np.vstack([sq + [-0.05, -0.02, 0], sq + [0.01, -0.02, 0.02]])
    cls = np.ones(len(pts), int)
    inst = np.r_[np.zeros(len(sq), int), np.full(len(sq), 3)]
    cloud = PlantCloud(pts, np.zeros((len(pts), 3)), cls, inst)
    from leafnbv.sim.world import WorldParams

    with SimWorld(WorldParams(ground=False)) as w:
        w.load_plant(cloud, cache_dir=tmp_path)
        assert sorted(w.plant.body_leaf.values()) == [0, 1]
        f = render(w, pose([0.0, 0.0, 0.35], [0, 0, 0.1]))
    p, leaf = f.points_world()
    assert set(np.unique(leaf)) == {0, 1}  # no ground: only the two leaves are hit
    assert min(np.sum(leaf == 0), np.sum(leaf == 1)) > 500
    # each labelled pixel lies on its own leaf's plane and within its square
    assert np.abs(p[leaf == 0, 2] - 0.10).max() < 2e-3 and np.all(p[leaf == 0, 0] < -0.005)
    assert np.abs(p[leaf == 1, 2] - 0.12).max() < 2e-3 and np.all(p[leaf == 1, 0] > 0.005)


def test_noise_is_seeded_and_grows_with_depth():
    with SimWorld() as w:
        w.add_ground(0.0)
        clean = [render(w, pose([0, 0, z])) for z in (0.15, 0.45)]
        noisy = [render(w, pose([0, 0, z]), noise=NoiseModel(), rng=np.random.default_rng(5)) for z in (0.15, 0.45)]
        again = render(w, pose([0, 0, 0.45]), noise=NoiseModel(), rng=np.random.default_rng(5))
    err = [np.nanstd(n.depth - c.depth) for n, c in zip(noisy, clean)]
    assert err[1] / err[0] == pytest.approx((0.45 / 0.15) ** 2, rel=0.15)
    assert np.array_equal(np.isnan(again.depth), np.isnan(noisy[1].depth))
    assert np.allclose(again.depth, noisy[1].depth, equal_nan=True)
    assert 0.95 < noisy[1].valid.mean() / clean[1].valid.mean() < 0.999  # ~1 % random dropout
    with pytest.raises(ValueError, match="Generator"):
        with SimWorld() as w:
            render(w, pose([0, 0, 0.3]), noise=NoiseModel())


def test_world_always_disconnects():
    import pybullet as pb

    with pytest.raises(RuntimeError):
        with SimWorld() as w:
            cid = w.client
            raise RuntimeError("boom")
    assert not pb.isConnected(physicsClientId=cid)


def test_d405_noise_matches_intels_accuracy_at_50_cm_and_follows_the_focal_length():
    from leafnbv.sim.camera import D405_BASELINE, d405_subpixel

    full, demo = Intrinsics.d405(1280, 720), Intrinsics.d405(424, 240)
    model = NoiseModel()
    assert model.sigma(0.50, full) == pytest.approx(0.02 * 0.50)  # Intel: +/-2 % at 50 cm (full resolution)
    assert model.baseline == D405_BASELINE == 0.018
    assert model.sigma(0.07, full) < 0.5e-3  # and sub-millimetre at 7 cm (Intel)
    assert model.sigma(0.3, demo) / model.sigma(0.3, full) == pytest.approx(full.fx / demo.fx)  # f follows resolution
    assert d405_subpixel() == pytest.approx(0.486, abs=1e-3)
    # measured on a rendered plane: the spread of depth is z^2 sigma_d / (f b)
    with SimWorld() as w:
        w.add_ground(0.0)
        clean = render(w, pose([0, 0, 0.30]), demo)
        noisy = render(w, pose([0, 0, 0.30]), demo, NoiseModel(dropout=0.0), np.random.default_rng(1))
    err = (noisy.depth - clean.depth)[noisy.valid & clean.valid]
    assert err.std() == pytest.approx(model.sigma(0.30, demo), rel=0.05)


def test_a_leaf_in_front_of_the_lens_occludes_instead_of_vanishing(tmp_path):
    from leafnbv.sim.camera import d405_min_depth

    assert d405_min_depth(424) == 0.040 and d405_min_depth(1280) == 0.100  # Intel's table
    with SimWorld() as w:
        w.add_ground(0.0)
        pb = w.pb
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.01, 0.01, 0.0005], physicsClientId=w.client)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.01, 0.01, 0.0005], physicsClientId=w.client)
        leaf = pb.createMultiBody(0, col, vis, basePosition=[0, 0, 0.27], physicsClientId=w.client)
        f = render(w, pose([0, 0, 0.30]))  # the plate is 3 cm from the lens, inside the 40 mm minimum depth
    hit = f.body == leaf
    assert hit.sum() > 0.1 * hit.size  # it fills the middle of the view
    assert not f.valid[hit].any() and np.isnan(f.depth[hit]).all()  # no depth there, as on the sensor
    assert f.valid[~hit].mean() > 0.9 and np.nanmax(np.abs(f.depth - 0.30)) < 1e-3  # the ground around it


def test_correlated_noise_and_flying_pixels():
    k = Intrinsics.d405()
    with SimWorld() as w:
        w.add_ground(0.0)
        pb = w.pb
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.5, 0.5, 0.05], physicsClientId=w.client)
        pb.createMultiBody(0, col, col, basePosition=[0.5, 0, 0.05], physicsClientId=w.client)  # a step edge at x = 0
        clean = render(w, pose([0, 0, 0.35]), k)
        corr = render(w, pose([0, 0, 0.35]), k, NoiseModel(correlation_px=3.0, dropout=0.0), np.random.default_rng(2))
        flying = render(w, pose([0, 0, 0.35]), k, NoiseModel(sigma_per_m2=1e-6, flying_pixels=1.0, dropout=0.0),
                        np.random.default_rng(2))
    d = np.where(corr.valid & clean.valid, corr.depth - clean.depth, np.nan)
    a, b = d[:, :-1].ravel(), d[:, 1:].ravel()
    ok = ~np.isnan(a) & ~np.isnan(b)
    assert np.corrcoef(a[ok], b[ok])[0, 1] > 0.8  # neighbours share their error
    z = clean.depth[clean.valid]
    assert np.nanstd(d) == pytest.approx(np.sqrt(np.mean(NoiseModel().sigma(z, k) ** 2)), rel=0.3)
    # at the 5 cm step, pixels take depths between the two surfaces
    between = flying.valid & (flying.depth > 0.26) & (flying.depth < 0.34)
    assert 20 < between.sum() < 0.1 * between.size
