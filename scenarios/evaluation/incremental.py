"""A reconstruction that grows frame by frame, and its F1 against G kept up to date as it grows.

Every frame's points are merged on a voxel grid: a point whose cell is
already occupied adds nothing, a point in a new cell joins the
reconstruction and stays where it was observed.  So points never move, and
precision and recall can be updated from the new points alone: a new point
is precise when some reference point lies closer than the tolerance; a
reference point is recalled once any reconstruction point does.  The result
equals :func:`~leafnbv.scenarios.evaluation.metrics.f1_score` of the merged
cloud (the tests hold it to that), at a cost linear in the mission.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.cells import point_cell_codes, sorted_contains, sorted_merge
from leafnbv.scenarios.evaluation.metrics import F1Result, check_points


class GrowingReconstruction:
    """Observed points merged on ``voxel`` cells, with running F1 against ``reference`` at ``tolerance``.

    Args:
        reference: (G, 3) float64 metres world: G, what the camera could see of the leaves (may be empty).
        tolerance: metres, > 0: F1's d (strictly closer counts, as the paper's).
        voxel: metres, > 0: cell size of the merge.
    """

    def __init__(self, reference: np.ndarray, tolerance: float, voxel: float = 0.001):
        self.reference = check_points(reference, "reference")
        self.tolerance, self.voxel = float(tolerance), float(voxel)
        self._tree = cKDTree(self.reference) if len(self.reference) else None
        self._recalled = np.zeros(len(self.reference), bool)
        self._precise = 0
        self._cells = np.zeros(0, np.int64)
        """The occupied cells' keys, sorted."""
        self._points: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []

    def _keys(self, points: np.ndarray) -> np.ndarray:
        return point_cell_codes(points, self.voxel)

    def add(self, points: np.ndarray, labels: np.ndarray) -> int:
        """Merge (K, 3) metre world points with their (K,) int leaf labels; returns how many joined."""
        points = check_points(points, "points")
        if len(points) == 0:
            return 0
        keys = self._keys(points)
        uniq, first = np.unique(keys, return_index=True)
        fresh = ~sorted_contains(self._cells, uniq)
        if not fresh.any():
            return 0
        idx = np.sort(first[fresh])
        new = points[idx]
        self._cells = sorted_merge(self._cells, uniq[fresh])
        self._points.append(new)
        self._labels.append(np.asarray(labels)[idx].astype(np.int32))
        if self._tree is not None:
            d, _ = self._tree.query(new, k=1, distance_upper_bound=self.tolerance)
            self._precise += int(np.count_nonzero(d < self.tolerance))
            open_ = np.flatnonzero(~self._recalled)  # reference points no point has reached yet
            if len(open_):
                d, _ = cKDTree(new).query(self.reference[open_], k=1, distance_upper_bound=self.tolerance)
                self._recalled[open_[d < self.tolerance]] = True
        return len(new)

    @property
    def points(self) -> np.ndarray:
        """(R, 3) float64 metres world, in the order they were observed."""
        return np.concatenate(self._points) if self._points else np.zeros((0, 3))

    @property
    def labels(self) -> np.ndarray:
        """(R,) int32 leaf label of each point."""
        return np.concatenate(self._labels) if self._labels else np.zeros(0, np.int32)

    def __len__(self) -> int:
        return int(sum(len(p) for p in self._points))

    def f1(self) -> F1Result | None:
        """F1 of the reconstruction so far (None without a reference)."""
        n_g, n_r = len(self.reference), len(self)
        if n_g == 0:
            return None
        if n_r == 0:
            return F1Result(0.0, 0.0, 0.0, self.tolerance, 0, n_g)
        p, q = self._precise / n_r, float(np.count_nonzero(self._recalled)) / n_g
        return F1Result(p, q, 2 * p * q / (p + q) if p + q > 0 else 0.0, self.tolerance, n_r, n_g)
