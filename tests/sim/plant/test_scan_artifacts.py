"""Generator settings (pot, table, field) and the artifacts a real scanner leaves."""

import numpy as np
import pytest

from leafnbv.sim.plant.cloud import BACKGROUND, LEAF_CLASSES, OTHER, PLANT_CLASSES, TABLE
from leafnbv.sim.plant.generator import GROUND_CLEARANCE, GenParams, generate_plant
from leafnbv.sim.plant.scan import SCAN_LIKE, add_background, line_of_sight, scanner_holes, scramble_instances


@pytest.mark.parametrize("setting", ["table", "field"])
def test_table_and_field_plants_stand_on_the_ground(setting):
    c = generate_plant("B", 8, 1, GenParams(setting=setting)).cloud
    assert OTHER not in c.class_counts()  # no pot
    lo, _ = c.bounds(PLANT_CLASSES)
    assert GROUND_CLEARANCE - 1e-12 <= lo[2] < 0.02  # the crown on the support, nothing below it
    support = c.points[c.class_ids == TABLE]
    assert len(support) and abs(np.median(support[:, 2])) < 0.003
    pot = generate_plant("B", 8, 1).cloud
    assert pot.bounds(PLANT_CLASSES)[0][2] > 0.1 and OTHER in pot.class_counts()


def test_line_of_sight_hides_what_stands_behind():
    """Two parallel sheets seen face on: the near one hides the far one, from either side."""
    g = np.stack(np.meshgrid(np.linspace(-0.05, 0.05, 60), np.linspace(-0.05, 0.05, 60)), -1).reshape(-1, 2)
    near = np.c_[g, np.zeros(len(g))]
    far = np.c_[g, np.full(len(g), -0.03)]
    pts = np.vstack([near, far])
    seen = line_of_sight(pts, np.array([0.0, 0.0, 0.5]))
    assert seen[: len(g)].all() and seen[len(g):].mean() < 0.05
    below = line_of_sight(pts, np.array([0.0, 0.0, -0.5]))
    assert below[len(g):].all() and below[: len(g)].mean() < 0.05


def test_scan_artifacts_keep_every_leaf_and_break_the_generators_habits():
    c = generate_plant("A", 7, 0).cloud
    rng = np.random.default_rng(5)
    holed = scanner_holes(c, 4)
    assert 0.6 * len(c) < len(holed) < 0.97 * len(c)  # holes where no scanner position looked
    assert holed.n_leaves == c.n_leaves
    s = scramble_instances(add_background(holed, 1000, rng), rng)
    assert s.class_counts()[BACKGROUND] == 1000
    assert s.n_leaves == c.n_leaves
    leaf_ids = s.leaf_keys[s.leaf_keys[:, 0] == 1, 1]
    assert not np.array_equal(np.sort(leaf_ids), np.arange(len(leaf_ids)))  # not 0..n-1
    # the same organs, under new names: per (class, old id) one new id
    is_leaf = np.isin(holed.class_ids, LEAF_CLASSES)
    pairs = set(zip(holed.instance_ids[is_leaf].tolist(), s.instance_ids[: len(holed)][is_leaf].tolist()))
    assert len(pairs) == holed.n_leaves


def test_scan_density_is_the_datasets():
    c = generate_plant("A", 7, 0, GenParams.scan_density()).cloud
    assert 0.8e6 < len(c) < 1.6e6  # about 1.2 M points a scan (FACTS.md), before holes
    assert SCAN_LIKE.scanner_views == 4 and SCAN_LIKE.scramble_ids
