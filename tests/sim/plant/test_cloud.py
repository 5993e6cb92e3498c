"""PlantCloud invariants and label-keeping voxel downsampling."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafnbv.sim.plant.cloud import PlantCloud


def test_arrays_are_read_only_and_shapes_checked():
    c = PlantCloud(np.zeros((2, 3)), np.zeros((2, 3)), [1, 2], [0, 0])
    with pytest.raises(ValueError):
        c.points[0, 0] = 1.0
    with pytest.raises(ValueError, match="rgb must have shape"):
        PlantCloud(np.zeros((2, 3)), np.zeros((3, 3)), [1, 2], [0, 0])
    with pytest.raises(ValueError, match="points must have shape"):
        PlantCloud(np.zeros((2, 2)), np.zeros((2, 3)), [1, 2], [0, 0])


def test_voxel_majority_vote_by_hand():
    # voxel 1 m: voxel A holds three leaf-7 points and two stem points; voxel B one stem point
    pts = np.array([[0.1, 0.1, 0.1], [0.2, 0.1, 0.1], [0.3, 0.1, 0.1], [0.5, 0.5, 0.5], [0.6, 0.5, 0.5], [1.5, 0.1, 0.1]])
    cls = [1, 1, 1, 2, 2, 2]
    inst = [7, 7, 7, 0, 0, 3]
    rgb = [[0, 0, 0], [30, 30, 30], [60, 60, 60], [255, 0, 0], [255, 0, 0], [1, 2, 3]]
    c = PlantCloud(pts, rgb, cls, inst)
    d = c.voxel_downsample(1.0)
    assert len(d) == 2
    assert d.class_ids.tolist() == [1, 2] and d.instance_ids.tolist() == [7, 3]
    # position and colour are the mean of the winning label's points only
    np.testing.assert_allclose(d.points[0], [0.2, 0.1, 0.1])
    assert d.rgb[0].tolist() == [30, 30, 30]


def test_voxel_tie_goes_to_smaller_class():
    c = PlantCloud([[0.1, 0, 0], [0.2, 0, 0]], np.zeros((2, 3)), [9, 1], [0, 0])
    assert c.voxel_downsample(1.0).class_ids.tolist() == [1]


def test_negative_instance_ids_survive_downsampling():
    c = PlantCloud([[0.1, 0, 0], [5.2, 0, 0]], np.zeros((2, 3)), [1, 2], [-1, 12])
    assert sorted(c.voxel_downsample(1.0).instance_ids.tolist()) == [-1, 12]


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 300), st.floats(0.01, 0.5), st.integers(0, 1000))
def test_downsample_properties(n, voxel, seed):
    rng = np.random.default_rng(seed)
    c = PlantCloud(rng.random((n, 3)), rng.integers(0, 256, (n, 3)), rng.choice([1, 2, 9], n), rng.integers(0, 3, n))
    d = c.voxel_downsample(voxel)
    cells = np.unique(np.floor((c.points - c.points.min(0)) / voxel), axis=0)
    assert len(d) == len(cells)  # one point per occupied voxel
    # every output label pair existed in the input
    src = set(zip(c.class_ids.tolist(), c.instance_ids.tolist()))
    assert set(zip(d.class_ids.tolist(), d.instance_ids.tolist())) <= src
    assert d.points.min() >= c.points.min() - 1e-12 and d.points.max() <= c.points.max() + 1e-12
    assert np.array_equal(c.voxel_downsample(voxel).points, d.points)  # deterministic


def test_digest_changes_with_labels():
    a = PlantCloud(np.zeros((2, 3)), np.zeros((2, 3)), [1, 2], [0, 0])
    b = PlantCloud(np.zeros((2, 3)), np.zeros((2, 3)), [1, 2], [0, 1])
    assert a.digest() != b.digest()
    assert a.digest() == PlantCloud(np.zeros((2, 3)), np.ones((2, 3)), [1, 2], [0, 0]).digest()
