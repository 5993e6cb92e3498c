"""Distinct integer grid cells, fast: ``np.unique(cells, axis=0)`` without its row-wise sort.

``np.unique(..., axis=0)`` views each row as one structured value and sorts those, about ten times slower
than sorting one int64 per row.  :func:`unique_cells` packs each (N, D) row into a single int64 key
relative to the rows' minimum (mixed radix over the rows' spans), which orders the rows exactly as the
lexicographic row order numpy uses, so every result (values, first indices, inverse) is the same array
``np.unique(cells, axis=0, ...)`` gives.  Rows spanning more than 2^62 keys fall back to numpy's own.
Pure numpy: importable from every layer (the planner included).
"""

from __future__ import annotations

import numpy as np


def unique_cells(cells: np.ndarray, return_index: bool = False, return_inverse: bool = False):
    """As ``np.unique(cells, axis=0, return_index=..., return_inverse=...)`` for (N, D) integer ``cells``.

    Returns the (M, D) int64 distinct rows in lexicographic order, then (if asked) the (M,) index of each
    one's first occurrence and the (N,) inverse (row i of ``cells`` is distinct row ``inverse[i]``).
    """
    c = np.asarray(cells)
    if c.ndim != 2 or len(c) == 0 or c.shape[1] == 0 or not np.issubdtype(c.dtype, np.integer):
        return _numpy(c, return_index, return_inverse)
    c = c.astype(np.int64, copy=False)
    lo = c.min(axis=0)
    span = c.max(axis=0) - lo + 1
    if float(np.prod(span.astype(np.float64))) >= 2.0**62:
        return _numpy(c, return_index, return_inverse)
    rel = c - lo
    key = rel[:, 0].copy()
    for j in range(1, c.shape[1]):
        key *= span[j]
        key += rel[:, j]
    res = np.unique(key, return_index=return_index, return_inverse=return_inverse)
    ukey = res[0] if isinstance(res, tuple) else res
    rows = np.empty((len(ukey), c.shape[1]), np.int64)
    rest = ukey.copy()
    for j in range(c.shape[1] - 1, 0, -1):
        rows[:, j] = rest % span[j]
        rest //= span[j]
    rows[:, 0] = rest
    rows += lo
    if not isinstance(res, tuple):
        return rows
    extra = list(res[1:])
    if return_inverse:
        extra[-1] = extra[-1].reshape(-1)
    return (rows, *extra)


def _numpy(c: np.ndarray, return_index: bool, return_inverse: bool):
    res = np.unique(c, axis=0, return_index=return_index, return_inverse=return_inverse)
    if return_inverse:
        res = (*res[:-1], res[-1].reshape(-1))
    return res


def sorted_contains(sorted_keys: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(N,) bool: which of ``values`` (N,) occur in ``sorted_keys`` (M,), sorted ascending; as
    ``np.isin(values, sorted_keys)`` with one binary search a value instead of a sort of both."""
    values = np.asarray(values)
    if len(sorted_keys) == 0:
        return np.zeros(values.shape, bool)
    pos = np.minimum(np.searchsorted(sorted_keys, values), len(sorted_keys) - 1)
    return sorted_keys[pos] == values


def sorted_merge(sorted_keys: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``sorted_keys`` (M,) with ``new`` (K,) inserted: both sorted ascending and distinct, no value in both;
    as ``np.union1d`` (the same array) without sorting the M kept keys again."""
    if len(new) == 0:
        return sorted_keys
    return np.insert(sorted_keys, np.searchsorted(sorted_keys, new), new)


def cell_codes(cells: np.ndarray) -> np.ndarray:
    """One int64 per integer cell (..., 3), 21 bits an axis: cells within +-2^20 of the origin (+-1 km at 1 mm).
    Codes order cells lexicographically, so equal cells have equal codes and a sort of codes sorts cells."""
    c = np.asarray(cells, np.int64) + (1 << 20)
    return (c[..., 0] << 42) | (c[..., 1] << 21) | c[..., 2]


def point_cell_codes(points: np.ndarray, voxel: float) -> np.ndarray:
    """(N,) :func:`cell_codes` of the ``voxel``-sized cells (metres) holding the (N, 3) ``points`` (metres)."""
    return cell_codes(np.floor(np.asarray(points) / voxel).astype(np.int64))
