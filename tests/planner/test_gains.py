"""CIG and count gains on hand-made leaves (the paper's Fig. 4 situation)."""

import numpy as np

from leafnbv.planner.gains import CentroidGain, CountGain, make_gain
from leafnbv.planner.state import ObservationState

E = np.e


def fig4_leaf():
    """A 2D leaf (metres, z = 0): two observed points 1 cm either side of the origin,
    nine candidate points clustered on the 1 cm circle, nine spread on the 3 cm circle."""
    observed = np.array([[-0.01, 0, 0], [0.01, 0, 0]])
    ang = np.linspace(0, 2 * np.pi, 9, endpoint=False) + 0.1
    clustered = np.c_[0.01 * np.cos(ang), 0.01 * np.sin(ang), np.zeros(9)]
    spread = np.c_[0.03 * np.cos(ang), 0.03 * np.sin(ang), np.zeros(9)]
    pts = np.vstack([observed, clustered, spread, [[0.5, 0.5, 0.5]]])  # last: a stem point
    leaf = np.r_[np.zeros(20, int), -1]
    state = ObservationState.empty(pts, leaf).add(np.array([0, 1]))
    return state, np.arange(2, 11), np.arange(11, 20)


def test_state_statistics_by_hand():
    state, _, _ = fig4_leaf()
    np.testing.assert_allclose(state.centroid[0], [0, 0, 0], atol=1e-15)
    assert state.d95[0] == 0.01 and state.n_observed[0] == 2


def test_fig4_spread_beats_clustered_under_cig_but_not_count():
    state, clustered, spread = fig4_leaf()
    cig, count = CentroidGain(), CountGain()
    # every clustered point sits at d = D95 = 1 cm: exp(1) each; spread ones at 3 cm: exp(3) each
    np.testing.assert_allclose(cig.score(clustered, state), 9 * np.exp(1.0))
    np.testing.assert_allclose(cig.score(spread, state), 9 * np.exp(3.0))
    assert cig.score(spread, state) > cig.score(clustered, state)
    assert count.score(spread, state) == count.score(clustered, state) == 9


def test_non_leaf_points_score_nothing():
    state, _, _ = fig4_leaf()
    assert CountGain().score(np.array([20]), state) == 0
    assert CentroidGain().score(np.array([20]), state) == 0


def test_unobserved_leaf_and_zero_d95_score_e_per_point():
    pts = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [1, 0, 0], [1.05, 0, 0]])
    leaf = np.array([0, 0, 0, 1, 1])
    empty = ObservationState.empty(pts, leaf)
    np.testing.assert_allclose(CentroidGain().score(np.arange(5), empty), 5 * E)
    one = empty.add(np.array([0]))  # one observed point: D95 = 0
    assert one.d95[0] == 0.0
    np.testing.assert_allclose(CentroidGain().score(np.array([1, 2]), one), 2 * E)


def test_far_points_do_not_overflow():
    pts = np.array([[0, 0, 0], [0.001, 0, 0], [0.0011, 0, 0], [100.0, 0, 0]])
    state = ObservationState.empty(pts, np.zeros(4, int)).add(np.array([0, 1, 2]))
    assert np.isfinite(CentroidGain().score(np.array([3]), state))


def test_make_gain():
    assert make_gain("cig").name == "cig" and make_gain("count").name == "count"
    import pytest

    with pytest.raises(ValueError, match="unknown gain"):
        make_gain("entropy")
