"""unique_cells is np.unique(axis=0), faster: the same rows, first indices and inverse."""

import numpy as np
import pytest

from leafnbv.cells import unique_cells


@pytest.mark.parametrize("d, spread", [(3, 5), (3, 1000), (2, 50), (1, 7), (4, 3)])
def test_unique_cells_is_numpys_row_unique(d, spread):
    rng = np.random.default_rng(d * spread)
    cells = rng.integers(-spread, spread, size=(5000, d))
    want = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    got = unique_cells(cells, return_index=True, return_inverse=True)
    for w, g in zip(want, got):
        np.testing.assert_array_equal(g, w.reshape(g.shape))
    np.testing.assert_array_equal(unique_cells(cells), want[0])
    rows, inv = unique_cells(cells, return_inverse=True)
    np.testing.assert_array_equal(rows[inv], cells)  # the inverse rebuilds every row


def test_rows_too_wide_for_one_key_and_empty_input_fall_back_to_numpy():
    wide = np.array([[0, 0, 0], [2**40, -(2**40), 2**30], [0, 0, 0], [-5, 2**41, 1]], np.int64)
    np.testing.assert_array_equal(unique_cells(wide), np.unique(wide, axis=0))
    rows, first = unique_cells(wide, return_index=True)
    np.testing.assert_array_equal(first, np.unique(wide, axis=0, return_index=True)[1])
    assert unique_cells(np.zeros((0, 3), np.int64)).shape == (0, 3)


def test_sorted_contains_and_merge_are_isin_and_union1d():
    from leafnbv.cells import sorted_contains, sorted_merge

    rng = np.random.default_rng(4)
    for n, k in ((0, 5), (50, 0), (1000, 300), (3, 3000)):
        keys = np.unique(rng.integers(-500, 500, n)).astype(np.int64)
        values = rng.integers(-600, 600, k).astype(np.int64)
        assert np.array_equal(sorted_contains(keys, values), np.isin(values, keys))
        new = np.setdiff1d(np.unique(values), keys)
        merged = sorted_merge(keys, new)
        assert np.array_equal(merged, np.union1d(keys, new)) and merged.dtype == np.int64
