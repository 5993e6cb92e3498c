"""The growing reconstruction's running F1 equals F1 of the merged cloud, frame after frame."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from leafnbv.scenarios.evaluation.incremental import GrowingReconstruction
from leafnbv.scenarios.evaluation.metrics import f1_score


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), frames=st.integers(1, 5))
def test_running_f1_equals_f1_of_the_merged_cloud(seed, frames):
    rng = np.random.default_rng(seed)
    reference = rng.random((400, 3)) * 0.05
    grow = GrowingReconstruction(reference, tolerance=0.002, voxel=0.001)
    for _ in range(frames):
        near = reference[rng.integers(0, 400, 150)] + rng.normal(0, 0.0015, (150, 3))  # noisy views of G
        far = rng.random((20, 3)) * 0.05 + 0.06  # points off the leaves
        pts = np.vstack([near, far])
        grow.add(pts, np.zeros(len(pts), np.int32))
        want = f1_score(grow.points, reference, 0.002)
        got = grow.f1()
        assert (got.precision, got.recall, got.n_reconstruction) == (want.precision, want.recall, want.n_reconstruction)


def test_points_already_in_an_occupied_cell_add_nothing():
    grow = GrowingReconstruction(np.zeros((0, 3)), tolerance=0.002, voxel=0.001)
    assert grow.add(np.array([[0.0001, 0, 0], [0.0002, 0.0001, 0], [0.0015, 0, 0]]), np.array([3, 4, 5])) == 2
    assert grow.add(np.array([[0.0003, 0.0003, 0.0003]]), np.array([9])) == 0
    assert grow.points.tolist() == [[0.0001, 0, 0], [0.0015, 0, 0]] and grow.labels.tolist() == [3, 5]
    assert grow.f1() is None  # no reference: F1 is undefined
