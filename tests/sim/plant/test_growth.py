"""One seed, one plant: leaves keep their identity across the 14 stages, grow, rarely vanish; flowers become berries."""

import numpy as np
import pytest

from leafnbv.sim.plant import growth
from leafnbv.sim.plant.cloud import BERRY, EMERGENT_LEAF, FLOWER, LEAF, STEM
from leafnbv.sim.plant.generator import STALK_ID0, generate_plant
from leafnbv.sim.plant.growth import plant_life
from leafnbv.sim.plant.stages import N_STAGES, stage_spec


def _leaves(p):
    """{instance id: (class, area m^2, centroid (3,))} of a generated plant's leaves (classes 1 and 9)."""
    return {int(inst): (int(cls), float(a), p.cloud.leaf_points(k).mean(axis=0))
            for k, ((cls, inst), a) in enumerate(zip(p.cloud.leaf_keys, p.leaf_area_m2))}


@pytest.mark.parametrize("cultivar", ["A", "B"])
def test_the_life_has_the_published_counts_at_every_stage(cultivar):
    life = plant_life(cultivar, 0)
    for k in range(1, N_STAGES + 1):
        spec = stage_spec(cultivar, k)
        here = life.leaves_at(k)
        assert sum(lf.is_leaf(k) for lf in here) == spec.n_leaves
        assert sum(not lf.is_leaf(k) for lf in here) == spec.n_emergent
        kinds = [t.kind(k) for t in life.trusses_at(k)]
        assert kinds.count("flower") == spec.n_flowers and kinds.count("berry") == spec.n_berries
    assert 0.8 <= min(life.area_scale) and max(life.area_scale) <= 1.2  # the fit, not the correction, sizes leaves


@pytest.mark.slow
@pytest.mark.parametrize("cultivar", ["A", "B"])
def test_a_leaf_of_stage_k_is_the_same_leaf_at_k_plus_1(cultivar, series_of):
    series = series_of(cultivar, range(1, N_STAGES + 1), seed=0)  # generate_series; later tests read its plants
    unfolds = {lf.id: lf.unfolds for lf in plant_life(cultivar, 0).leaves}
    gone_total = kept_total = 0
    ever = set()
    for k in range(1, N_STAGES):
        a, b = _leaves(series[k - 1]), _leaves(series[k])
        ever |= set(a)
        kept = [i for i in a if i in b]
        gone = [i for i in a if i not in b]
        kept_total += len(kept)
        gone_total += len(gone)
        assert all(i not in ever for i in set(b) - set(a))  # a new id is a new leaf, never an old one back
        # the losses are the oldest leaves
        assert all(unfolds[i] <= min(unfolds[j] for j in kept) for i in gone)
        for i in kept:
            ca, cb = a[i][2], b[i][2]
            turn = np.angle(np.exp(1j * (np.arctan2(cb[1], cb[0]) - np.arctan2(ca[1], ca[0]))))
            assert abs(np.degrees(turn)) < 10  # same attachment: the leaf stays on its side of the crown
            if a[i][0] == LEAF and b[i][0] == LEAF:
                assert b[i][1] > 0.85 * a[i][1]  # grown, or about the same once mature
            if a[i][0] == EMERGENT_LEAF and b[i][0] == LEAF:
                assert b[i][1] > a[i][1]  # it unfolded
    assert gone_total / (gone_total + kept_total) < 0.15  # rarely vanishes


def test_young_leaves_grow_and_old_leaves_spread(generated):
    life = plant_life("A", 0)
    leaf = next(lf for lf in life.leaves if lf.unfolds == 6)  # unfolds at stage 6, present for several stages
    areas = [generated("A", k, 0).leaf_area_m2 for k in (6, 7, 8)]
    keys = [generated("A", k, 0).cloud.leaf_keys for k in (6, 7, 8)]
    mine = [a[(kk[:, 0] == LEAF) & (kk[:, 1] == leaf.id)][0] for a, kk in zip(areas, keys)]
    assert mine[0] < mine[1] < mine[2]  # expanding
    assert mine[1] / mine[0] > 1.5
    # petiole elevation falls with age: the leaf's centroid gets lower relative to its distance out
    p6, p12 = generated("A", 6, 0).cloud, generated("A", 12, 0).cloud

    def slope(c):
        k = int(np.flatnonzero((c.leaf_keys[:, 0] == LEAF) & (c.leaf_keys[:, 1] == leaf.id))[0])
        m = c.leaf_points(k).mean(axis=0)
        crown_z = c.points[c.class_ids == 5][:, 2].max()
        return (m[2] - crown_z) / np.hypot(m[0], m[1])

    assert slope(p12) < slope(p6)


def test_flowers_become_berries_under_the_same_id(generated):
    life = plant_life("A", 0)
    set_fruit = [t for t in life.trusses if 1 <= t.opens < t.sets <= N_STAGES]
    assert len(set_fruit) >= 5
    t = set_fruit[0]
    before, after = generated("A", t.sets - 1, 0).cloud, generated("A", t.sets, 0).cloud
    assert np.any((before.class_ids == FLOWER) & (before.instance_ids == t.id))
    assert np.any((after.class_ids == BERRY) & (after.instance_ids == t.id))
    for c in (before, after):  # its stalk keeps its stem id
        assert np.any((c.class_ids == STEM) & (c.instance_ids == STALK_ID0 + t.id))


def test_a_stage_is_the_same_whatever_was_generated_before():
    growth.plant_life.cache_clear()
    alone = generate_plant("B", 7, 4).cloud
    for k in (3, 12, 7):
        generate_plant("B", k, 4)
        generate_plant("A", k, 4)
    growth.plant_life.cache_clear()
    generate_plant("B", 2, 4)
    again = generate_plant("B", 7, 4).cloud
    assert alone.digest() == again.digest() and np.array_equal(alone.rgb, again.rgb)
