"""Nearest-neighbour distances between two point clouds, both ways, kept for the same clouds asked again.

A mission's end scores its reconstruction against the reference three times: the summary's F1 sensitivity
sweep, then twice while writing the recording (:func:`~leafnbv.scenarios.viz.mission_rrd.final_values`), each
~0.2 s at the demo's size.  The last few answers are kept, keyed by the clouds' contents (SHA-1), so a cloud
edited in place is a new cloud and never gets old distances.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.planner.visibility import points_digest

KEEP = 4
"""Cloud pairs kept, least recently used dropped first (a pair of 300,000-point clouds holds 4.8 MB)."""
_KEPT: OrderedDict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = OrderedDict()
_LOCK = threading.Lock()  # a Dask worker runs tasks in several threads of one process


def both_ways(r: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (metres) from each of ``r`` (R, 3 metres) to its nearest in ``g`` (G, 3), and from each of
    ``g`` to its nearest in ``r``: ``(R,)`` and ``(G,)`` float64, fresh arrays the caller may change."""
    key = (points_digest(r), points_digest(g))
    with _LOCK:
        hit = _KEPT.get(key)
        if hit is not None:
            _KEPT.move_to_end(key)
            return hit[0].copy(), hit[1].copy()
    d_r = cKDTree(g).query(r, k=1)[0]
    d_g = cKDTree(r).query(g, k=1)[0]
    with _LOCK:
        _KEPT[key] = (d_r.copy(), d_g.copy())
        while len(_KEPT) > KEEP:
            _KEPT.popitem(last=False)
    return d_r, d_g
