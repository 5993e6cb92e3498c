"""The D405's default errors (issue 23, item 1): each is on by default, each has its switch, and each would be
caught missing: a flat plate seen head-on gives the sourced sigma, correlated over the census window, flying
pixels only at its edge, and holes."""

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from leafnbv.scenarios.config.flown_sections import CameraSection
from leafnbv.sim.camera import (D405_CENSUS_WINDOW, D405_CORRELATION_PX, D405_HOLES, Intrinsics, NoiseModel,
                                d405_subpixel, render)
from leafnbv.sim.world import SimWorld

Z_PLATE, Z_GROUND = 0.20, 0.35
K = dataclasses.replace(Intrinsics.d405(848, 480), far=0.5)


def _down(z):
    cam = np.eye(4)
    cam[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    cam[:3, 3] = [0, 0, z]
    return cam


@pytest.fixture(scope="module")
def plate_frames():
    """A 10 x 10 cm plate 20 cm below the camera, the ground 35 cm below: clean, default noise, and switches off."""
    with SimWorld() as w:
        w.add_ground(0.0)
        pb = w.pb
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 0.05, 0.005], physicsClientId=w.client)
        pb.createMultiBody(0, col, col, basePosition=[0, 0, Z_GROUND - Z_PLATE - 0.005], physicsClientId=w.client)
        cam = _down(Z_GROUND)
        clean = render(w, cam, K)
        noisy = render(w, cam, K, NoiseModel(), np.random.default_rng(3))
        off = render(w, cam, K, NoiseModel(correlation_px=0.0, flying_pixels=0.0, holes=0.0), np.random.default_rng(3))
    return clean, noisy, off


def test_defaults_are_the_d405s_and_on():
    m = NoiseModel()
    assert m.correlation_px == pytest.approx(D405_CENSUS_WINDOW / np.sqrt(12)) and m.correlation_px > 2
    assert m.flying_pixels > 0 and m.holes == D405_HOLES > 0
    c = CameraSection()  # the flown default: the D405's recommended 848 x 480, every error on
    assert (c.width, c.height) == (848, 480)
    n = c.noise_model()
    assert n.correlation_px == pytest.approx(D405_CORRELATION_PX, abs=1e-3) and n.flying_pixels > 0 and n.holes > 0


def test_plate_head_on_gives_the_sourced_sigma(plate_frames):
    clean, noisy, _ = plate_frames
    plate = clean.valid & (np.abs(clean.depth - Z_PLATE) < 1e-3)
    inner = plate & ~binary_dilation(~plate, iterations=6)  # away from the plate's edge
    err = (noisy.depth - clean.depth)[inner & noisy.valid]
    sigma = Z_PLATE**2 * d405_subpixel() / (K.fx * 0.018)  # the stereo law with Intel's 2 % at 50 cm
    assert np.std(err) == pytest.approx(sigma, rel=0.1)
    assert np.abs(np.mean(err)) < 0.3 * sigma


def test_noise_is_correlated_over_the_window(plate_frames):
    clean, noisy, off = plate_frames
    plate = clean.valid & (np.abs(clean.depth - Z_PLATE) < 1e-3)
    inner = plate & ~binary_dilation(~plate, iterations=6)

    def lag1(frame):
        d = np.where(inner & frame.valid, frame.depth - clean.depth, np.nan)
        a, b = d[:, :-1].ravel(), d[:, 1:].ravel()
        ok = ~np.isnan(a) & ~np.isnan(b)
        return np.corrcoef(a[ok], b[ok])[0, 1]

    # a Gaussian of sigma s correlates neighbours by exp(-1 / (4 s^2)): 0.96 at the census window's 2.6 px
    assert lag1(noisy) == pytest.approx(np.exp(-1 / (4 * D405_CORRELATION_PX**2)), abs=0.03)
    assert abs(lag1(off)) < 0.05  # switched off: independent per pixel


def test_flying_pixels_only_at_the_plates_edge(plate_frames):
    clean, noisy, off = plate_frames
    plate = clean.valid & (np.abs(clean.depth - Z_PLATE) < 1e-3)
    edge = binary_dilation(plate, iterations=1) & binary_dilation(~plate, iterations=1)
    # between the plate and the ground by more than 6 sigma of either surface: a mixed depth
    s_plate, s_ground = NoiseModel().sigma(Z_PLATE, K), NoiseModel().sigma(Z_GROUND, K)
    between = noisy.valid & (noisy.depth > Z_PLATE + 6 * s_plate) & (noisy.depth < Z_GROUND - 6 * s_ground)
    assert between.sum() > 0.2 * edge.sum()  # the edge has them
    assert not (between & ~edge).any()  # and nothing else does
    between_off = off.valid & (off.depth > Z_PLATE + 6 * s_plate) & (off.depth < Z_GROUND - 6 * s_ground)
    assert not between_off.any()  # switched off: none


def test_holes_take_their_fraction_in_patches(plate_frames):
    clean, noisy, off = plate_frames
    lost = clean.valid & ~noisy.valid
    lost_off = clean.valid & ~off.valid
    extra = lost.mean() / clean.valid.mean() - lost_off.mean() / clean.valid.mean()
    assert extra == pytest.approx(D405_HOLES, abs=0.006)
    # patches, not salt: a lost pixel's neighbour is far more often lost than the random dropout makes it
    a, b = lost[:, :-1], lost[:, 1:]
    assert (a & b).sum() / max(1, a.sum()) > 0.3
