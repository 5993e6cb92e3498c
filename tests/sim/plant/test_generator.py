"""The generator against the dataset's published figures, its trends and determinism."""

import numpy as np
import pytest

from leafnbv.scenarios.report.plant import occlusion_estimate
from leafnbv.sim.plant.cloud import BERRY, EMERGENT_LEAF, FLOWER, LEAF, STEM
from leafnbv.sim.plant.generator import generate_plant
from leafnbv.sim.plant.io import read_xyz, write_xyz
from leafnbv.sim.plant.stages import parse_stage, stage_name, stage_spec

# FACTS.md: (plant, stage) -> (leaves, leaf area cm^2), the dataset authors' figures.
PUBLISHED = {
    ("A", 1): (7, 660), ("A", 2): (6, 681), ("A", 3): (8, 885), ("A", 4): (8, 1175),
    ("A", 5): (8, 1176), ("A", 13): (14, 1906), ("A", 14): (19, 1600),
    ("B", 1): (9, 383), ("B", 2): (9, 583), ("B", 11): (21, 1534), ("B", 12): (25, 1661),
    ("B", 13): (23, 1865), ("B", 14): (24, 1723),
}


def test_stage_names_follow_the_dataset():
    assert stage_name("A", 1) == "A2_20220512_a"
    assert stage_name("A", 14) == "A2_20220729_a"
    assert stage_name("B", 10) == "B1_20220630_a"
    assert parse_stage("B1_20220630_a") == ("B", 10)
    assert parse_stage("a7") == ("A", 7)
    with pytest.raises(ValueError):
        parse_stage("C3")
    with pytest.raises(ValueError):
        stage_spec("A", 15)


@pytest.mark.parametrize("key", sorted(PUBLISHED))
def test_published_stages_match_leaf_count_and_area(key):
    leaves, area_cm2 = PUBLISHED[key]
    p = generate_plant(*key, seed=3)
    c = p.cloud
    n_leaf = int(np.sum(c.leaf_keys[:, 0] == LEAF))
    assert abs(n_leaf - leaves) <= 2
    assert abs(p.total_leaf_area_m2 * 1e4 - area_cm2) <= 0.3 * area_cm2
    # independent of the generator's bookkeeping: ~1 point per mm^2 on leaves
    pts_area_cm2 = np.sum(c.class_ids == LEAF) * (1e-3) ** 2 * 1e4
    assert abs(pts_area_cm2 - area_cm2) <= 0.3 * area_cm2


def test_interpolated_stages_lie_between_neighbours():
    for s in range(6, 13):
        spec = stage_spec("A", s)
        assert not spec.published
        assert 8 <= spec.n_leaves <= 14
        assert 0.1176 <= spec.leaf_area_m2 <= 0.1906


def test_same_seed_same_plant_other_seed_other_plant():
    a, b, c = generate_plant("B", 6, 11), generate_plant("B", 6, 11), generate_plant("B", 6, 12)
    assert np.array_equal(a.cloud.points, b.cloud.points)
    assert np.array_equal(a.cloud.rgb, b.cloud.rgb)
    assert np.array_equal(a.cloud.instance_ids, b.cloud.instance_ids)
    assert len(a.cloud) != len(c.cloud) or not np.array_equal(a.cloud.points, c.cloud.points)


def test_organs_and_classes(generated):
    early, late = generated("A", 1), generated("A", 13)
    assert FLOWER not in early.cloud.class_counts() and BERRY not in early.cloud.class_counts()
    counts = late.cloud.instance_counts()
    assert counts[FLOWER] == 12 and counts[BERRY] == 10 and counts[EMERGENT_LEAF] == 2
    # one petiole per leaf plus one stalk per flower and berry
    assert counts[STEM] == 14 + 2 + 12 + 10
    # leaf points about 1 mm apart
    leaf = late.cloud.leaf_points(0)
    from scipy.spatial import cKDTree

    nn = cKDTree(leaf).query(leaf, k=2)[0][:, 1]
    assert 0.0002 < np.median(nn) < 0.0012


def test_generated_file_reads_like_a_scan(tmp_path):
    p = generate_plant("A", 3, 0).cloud
    back = read_xyz(write_xyz(p, tmp_path / f"{p.name}.xyz"))
    assert back.name == "A2_20220525_a"
    assert back.n_leaves == p.n_leaves
    np.testing.assert_allclose(back.points, p.points, atol=1e-9)


@pytest.mark.parametrize("cultivar", ["A", "B"])
def test_leaf_count_and_occlusion_rise_with_stage(cultivar, generated):
    def hidden(stage):
        c = generated(cultivar, stage, 0).cloud  # the plant counted below, not built a second time
        return occlusion_estimate(c, voxel=0.004, hpr_radius=5.0, n_azimuth=8).hidden_fraction

    early = [generated(cultivar, s, 0).cloud.n_leaves for s in (1, 2)]
    late = [generated(cultivar, s, 0).cloud.n_leaves for s in (13, 14)]
    assert min(late) > max(early)
    h_early, h_late = hidden(1), hidden(13)
    assert h_late > h_early + 0.1
