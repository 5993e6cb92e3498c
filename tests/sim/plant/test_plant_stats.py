"""Plant statistics of issue 24 (``sim/plant/stats``) on small plants whose answers are known, and the
generator's morphology knobs: deterministic, neutral by default, each moving what it names."""

from functools import lru_cache, partial

import numpy as np
import pytest

from leafnbv.sim.plant.cloud import CROWN, LEAF, OTHER, PlantCloud
from leafnbv.sim.plant.generator import GenParams, Morphology, generate_plant
from leafnbv.sim.plant.stats import leaf_area_m2, overlap_fraction, plant_stats


def _square(side, spacing, z, tilt_deg=0.0, centre=(0.0, 0.0)):
    """(N, 3) points on a square of ``side`` metres tilted about x by ``tilt_deg``, centred at ``centre``, ``z``."""
    u = np.arange(-side / 2, side / 2, spacing) + spacing / 2
    x, y = np.meshgrid(u, u, indexing="ij")
    t = np.radians(tilt_deg)
    return np.stack([x.ravel() + centre[0], y.ravel() * np.cos(t) + centre[1], z + y.ravel() * np.sin(t)], 1)


def _cloud(parts):
    pts = np.concatenate([p for p, _, _ in parts])
    cls = np.concatenate([np.full(len(p), c, np.int16) for p, c, _ in parts])
    inst = np.concatenate([np.full(len(p), i, np.int32) for p, _, i in parts])
    return PlantCloud(pts, np.zeros((len(pts), 3), np.uint8), cls, inst, name="test")


def test_area_inclination_curl_and_density_of_known_leaves():
    # a flat 5 cm square sampled every 0.5 mm, tilted 30 degrees, and a flat 4 cm one; crown at the origin
    cloud = _cloud([(_square(0.05, 0.0005, 0.10, 30.0, (0.1, 0.0)), LEAF, 1),
                    (_square(0.04, 0.0005, 0.12, 0.0, (-0.1, 0.0)), LEAF, 2),
                    (np.array([[0.0, 0.0, 0.0], [0.001, 0.0, 0.0], [0.0, 0.001, 0.0]]), CROWN, 0)])
    s = plant_stats(cloud)
    assert s.leaves == 2
    assert s.largest_leaf_cm2 == pytest.approx(25.0, rel=0.05)
    assert s.leaf_area_cm2 == pytest.approx(41.0, rel=0.05)
    # area-weighted: (25 x 30 + 16 x 0) / 41 degrees; both are flat
    assert s.inclination_deg == pytest.approx(25 * 30 / 41, abs=0.5)
    assert s.curl_mm == pytest.approx(0.0, abs=1e-6)
    assert s.leaf_spacing_mm == pytest.approx(0.5, rel=0.01)
    assert s.overlap == 0.0  # side by side
    assert s.reach_past_pot_m is None  # no pot


def test_area_does_not_depend_on_density():
    a = leaf_area_m2(_square(0.06, 0.0004, 0.0))
    b = leaf_area_m2(_square(0.06, 0.0012, 0.0))
    assert a == pytest.approx(36e-4, rel=0.05) and b == pytest.approx(a, rel=0.05)


def test_overlap_is_the_covered_share_of_the_lower_leaf():
    # the upper leaf covers the left half of the lower one, 2 cm above; 1 mm spacing
    low = _square(0.04, 0.001, 0.10)
    high = _square(0.04, 0.001, 0.12, centre=(-0.02, 0.0))
    pts = np.vstack([low, high])
    idx = np.r_[np.zeros(len(low), np.int64), np.ones(len(high), np.int64)]
    covered_low = 0.5  # half of the lower leaf's points lie under the upper leaf
    assert overlap_fraction(pts, idx) == pytest.approx(covered_low * len(low) / len(pts), abs=0.03)
    # one leaf never covers itself, however folded
    fold = np.vstack([low, low + [0, 0, 0.02]])
    assert overlap_fraction(fold, np.zeros(len(fold), np.int64)) == 0.0


def test_reach_past_the_pot():
    ring = np.stack([0.07 * np.cos(np.linspace(0, 6.28, 400)), 0.07 * np.sin(np.linspace(0, 6.28, 400)),
                     np.full(400, 0.05)], 1)
    cloud = _cloud([(_square(0.02, 0.0005, 0.15, centre=(0.15, 0.0)), LEAF, 1), (ring, OTHER, 0),
                    (np.zeros((3, 3)) + [[0, 0, 0.1], [0.001, 0, 0.1], [0, 0.001, 0.1]], CROWN, 0)])
    s = plant_stats(cloud)
    assert s.reach_m == pytest.approx(0.16, abs=0.002)
    assert s.reach_past_pot_m == pytest.approx(0.09, abs=0.002)


def test_neutral_morphology_is_the_preset_and_knobs_are_deterministic():
    base = generate_plant("B", 3, 0).cloud
    neutral = generate_plant("B", 3, 0, GenParams(morphology=Morphology())).cloud
    assert np.array_equal(base.points, neutral.points)
    m = Morphology(leaf_area=1.2, clump=0.4, pitch=10.0)
    a = generate_plant("B", 3, 0, GenParams(morphology=m)).cloud
    b = generate_plant("B", 3, 0, GenParams(morphology=m)).cloud
    assert np.array_equal(a.points, b.points) and np.array_equal(a.class_ids, b.class_ids)
    assert not np.array_equal(a.points, base.points)


_stats = lru_cache(maxsize=16)(plant_stats)  # a PlantCloud hashes by identity: keyed by the memoised plant


def _stats_of(generated, **kw):
    """``plant_stats`` of plant A6 (seed 0) with morphology ``kw``; the neutral plant's is shared by the tests."""
    return _stats(generated("A", 6, 0, GenParams(morphology=Morphology(**kw))).cloud)


def test_knobs_move_the_statistic_they_name(generated):
    p = partial(_stats_of, generated)
    base = p()
    assert p(leaf_area=1.4).leaf_area_cm2 == pytest.approx(1.4 * base.leaf_area_cm2, rel=0.06)
    fewer = p(leaf_keep=0.6)
    assert fewer.leaves < base.leaves
    assert fewer.leaf_area_cm2 == pytest.approx(base.leaf_area_cm2, rel=0.15)
    assert p(petiole=1.3).reach_m > base.reach_m + 0.02
    assert p(clump=0.8).overlap > base.overlap + 0.05
    assert p(curl=2.0).curl_mm > base.curl_mm


def test_morphology_out_of_range_is_refused():
    with pytest.raises(ValueError):
        Morphology(leaf_keep=0.0)
    with pytest.raises(ValueError):
        Morphology(clump=1.5)


def test_upright_makes_a_taller_narrower_plant(generated):
    p = partial(_stats_of, generated)
    base, up = p(), p(upright=0.4)
    assert up.height_m > base.height_m + 0.005 and up.reach_m < base.reach_m - 0.02
    assert up.cylinder_aspect > base.cylinder_aspect + 0.1
    # towards vertical, never past it: the reach keeps shrinking up to fully upright petioles
    assert p(upright=1.0).reach_m < 0.6 * base.reach_m < up.reach_m
    with pytest.raises(ValueError):
        Morphology(upright=1.2)


def test_hanging_leaves_reach_below_the_rim_and_rest_on_it_inside_the_pot(generated):
    from leafnbv.sim.plant.cloud import EMERGENT_LEAF, STEM

    params = GenParams()
    rim_z, rim_r = params.pot_height, params.pot_radius

    def organs_of(**kw):
        cloud = generated("A", 6, 0, GenParams(morphology=Morphology(**kw))).cloud
        p = cloud.points[np.isin(cloud.class_ids, (LEAF, STEM, EMERGENT_LEAF))]
        return p, np.hypot(p[:, 0], p[:, 1])

    p, r = organs_of()
    assert p[:, 2].min() > rim_z  # today's plant stays above its pot
    p, r = organs_of(droop=3.0)
    assert p[:, 2].min() < rim_z - 0.02 and np.all(r[p[:, 2] < rim_z] >= rim_r)  # hanging outside the pot
    # short, strongly arched petioles would pass through the pot's wall: those points rest on the rim
    p, r = organs_of(droop=6.0, petiole=0.4)
    inside = r < rim_r
    assert np.all(p[inside, 2] >= rim_z) and np.count_nonzero(p[inside, 2] == rim_z) > 100
