"""What the planner has observed so far: a pure value, updated by returning a new one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _members(leaf_index: np.ndarray, n_leaves: int) -> tuple[np.ndarray, ...]:
    """``n_leaves`` read-only (N_l,) int64 arrays: the indices where ``leaf_index`` (N,) equals each leaf, ascending."""
    order = np.argsort(leaf_index, kind="stable")  # stable: ascending indices within each leaf
    ends = np.searchsorted(leaf_index[order], np.arange(n_leaves + 1), side="left")
    return tuple(_ro(order[ends[k]:ends[k + 1]].astype(np.int64)) for k in range(n_leaves))


@dataclass(frozen=True, eq=False)
class ObservationState:
    """Observed points of the plant model and per-leaf statistics CIG needs.

    Attributes:
        points: (N, 3) float64 metres, world: the model cloud (shared, read-only).
        leaf_index: (N,) int32 dense leaf per point, -1 for non-leaf.
        observed: (N,) bool, True where the point has been seen (O_t).
        centroid: (L, 3) float64 metres, mean of each leaf's observed points (NaN if none).
        d95: (L,) float64 metres, 95th percentile of observed distances to the centroid (NaN if none).
        n_observed: (L,) int64 observed points per leaf.
        leaf_members: L arrays, (N_l,) int64 ascending: the points of each leaf (shared, read-only; built by
            :meth:`empty`, so that :meth:`add` touches only a leaf's own points, not all N per leaf).
    """

    points: np.ndarray
    leaf_index: np.ndarray
    observed: np.ndarray
    centroid: np.ndarray
    d95: np.ndarray
    n_observed: np.ndarray
    leaf_members: tuple[np.ndarray, ...] | None = None

    @staticmethod
    def empty(points: np.ndarray, leaf_index: np.ndarray) -> "ObservationState":
        """Nothing observed yet (O_0 = {})."""
        points = _ro(np.asarray(points, np.float64))
        leaf_index = _ro(np.asarray(leaf_index, np.int32))
        n_leaves = int(leaf_index.max()) + 1 if len(leaf_index) and leaf_index.max() >= 0 else 0
        return ObservationState(
            points, leaf_index, _ro(np.zeros(len(points), bool)),
            _ro(np.full((n_leaves, 3), np.nan)), _ro(np.full(n_leaves, np.nan)), _ro(np.zeros(n_leaves, np.int64)),
            _members(leaf_index, n_leaves),
        )

    @property
    def n_leaves(self) -> int:
        return len(self.d95)

    def new_points(self, visible: np.ndarray) -> np.ndarray:
        """(K,) int64: the indices of ``visible`` not yet observed."""
        visible = np.asarray(visible, np.int64)
        return visible[~self.observed[visible]]

    def add(self, visible: np.ndarray) -> "ObservationState":
        """A new state with ``visible`` (indices) observed; leaf statistics recomputed for touched leaves."""
        visible = np.asarray(visible, np.int64)
        obs = self.observed.copy()
        obs[visible] = True
        centroid, d95, count = self.centroid.copy(), self.d95.copy(), self.n_observed.copy()
        touched = np.unique(self.leaf_index[visible])
        members = self.leaf_members if self.leaf_members is not None else _members(self.leaf_index, self.n_leaves)
        for leaf in touched[touched >= 0]:
            m = members[leaf]
            pts = self.points[m[obs[m]]]  # the rows of obs & (leaf_index == leaf), in the same order
            mu = pts.mean(axis=0)
            centroid[leaf] = mu
            d95[leaf] = np.percentile(np.linalg.norm(pts - mu, axis=1), 95)
            count[leaf] = len(pts)
        return ObservationState(self.points, self.leaf_index, _ro(obs), _ro(centroid), _ro(d95), _ro(count), members)

    def covered_leaf_points(self) -> int:
        """Observed leaf points: the paper's objective."""
        return int(np.sum(self.observed & (self.leaf_index >= 0)))
