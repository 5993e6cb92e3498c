"""Information gains: the attention baseline's count and the paper's centroid-based gain (CIG).

Both score only leaf points (``leaf_index >= 0``) among the newly visible
indices of a candidate view, given an :class:`~planner.state.ObservationState`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from leafnbv.planner.state import ObservationState


class Gain(Protocol):
    """Utility of observing ``new_idx`` (indices not yet observed) from ``state``."""

    name: str

    def score(self, new_idx: np.ndarray, state: ObservationState) -> float: ...


@dataclass(frozen=True)
class CountGain:
    """Attention-driven baseline as the paper implements it: the number of newly visible leaf points."""

    name: str = "count"

    def score(self, new_idx: np.ndarray, state: ObservationState) -> float:
        return float(np.count_nonzero(state.leaf_index[np.asarray(new_idx, np.int64)] >= 0))


@dataclass(frozen=True)
class CentroidGain:
    """CIG, the paper's equation (1): sum over new leaf points of exp(d / D95).

    d is the point's distance to the centroid of its leaf's observed points and
    D95 the 95th percentile of the observed points' distances to that centroid.

    The two cases the paper leaves open:

    * a leaf with nothing observed yet, and a leaf whose D95 is below
      ``min_d95`` (one observed point gives D95 = 0): each new point of it
      scores ``exp(1)``, the score of a point exactly at the robust radius of
      a known leaf.  A first glimpse of a leaf is worth as much per point as
      reaching the edge of what is known of one; the first view of a mission
      therefore ranks exactly like the count gain, times e.
    * the exponent is capped at ``max_exponent`` so a far point on a leaf
      seen from one spot cannot overflow float64.
    """

    name: str = "cig"
    min_d95: float = 1e-3
    """Metres; about the scan's point spacing."""
    max_exponent: float = 50.0

    def score(self, new_idx: np.ndarray, state: ObservationState) -> float:
        new_idx = np.asarray(new_idx, np.int64)
        leaf = state.leaf_index[new_idx]
        keep = leaf >= 0
        if not np.any(keep):
            return 0.0
        idx, leaf = new_idx[keep], leaf[keep]
        d95 = state.d95[leaf]
        known = np.isfinite(d95) & (d95 >= self.min_d95)
        total = np.e * np.count_nonzero(~known)
        if np.any(known):
            d = np.linalg.norm(state.points[idx[known]] - state.centroid[leaf[known]], axis=1)
            total += float(np.exp(np.minimum(d / d95[known], self.max_exponent)).sum())
        return float(total)


GAINS = {"count": CountGain, "cig": CentroidGain}


def make_gain(name: str) -> Gain:
    """A gain by name: "count" or "cig"."""
    try:
        return GAINS[name]()
    except KeyError:
        raise ValueError(f"unknown gain {name!r}: use one of {sorted(GAINS)}") from None
