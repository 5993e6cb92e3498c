"""Collision-safe routes between views: straight if clear, else around the plant on an arc.

A chord between two views on the candidate cylinder passes closer to the
axis than the cylinder and can cut through the plant.  A route is checked
against the plant's points (a KD-tree; the points lie on the leaf surfaces
the meshes hug) by sampling it every few millimetres: every sample must
keep ``clearance`` from every plant point, or at least as much as the
route's own end points have (a close-range view may sit nearer a leaf than
the clearance; the route must not get closer than it).  A blocked chord is
replaced by: out radially to an arc, along the arc about the plant's axis in
steps short enough that each chord stays outside the arc's inner radius, and
back in; the arc moves outward until the route is clear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.errors import LeafnbvError


class RoutingError(LeafnbvError, RuntimeError):
    """No clear route was found between two points."""


@dataclass(frozen=True)
class RoutingParams:
    clearance: float = 0.06
    """Metres between the vehicle centre and any plant point (about its half-span)."""
    sample_step: float = 0.005
    """Metres between checked samples along a route."""
    max_arc_step_deg: float = 15.0
    radial_step: float = 0.02
    """Metres the arc moves outward per retry."""
    max_tries: int = 12


@dataclass(frozen=True, eq=False)
class Obstacle:
    """The plant as routing sees it: a KD-tree of its points (metres, world) and its vertical axis (x, y)."""

    tree: cKDTree
    axis_xy: np.ndarray
    coarse: cKDTree | None = None
    """The points thinned for envelope checks (:func:`~leafnbv.flight.envelope.coarse_tree`)."""

    @staticmethod
    def from_points(points: np.ndarray, axis_xy=None) -> "Obstacle":
        from leafnbv.flight.envelope import coarse_tree

        pts = np.asarray(points, float)
        axis = np.asarray(axis_xy, float) if axis_xy is not None else 0.5 * (pts[:, :2].min(0) + pts[:, :2].max(0))
        return Obstacle(cKDTree(pts), axis, coarse_tree(pts))


def _samples(path: np.ndarray, step: float) -> np.ndarray:
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


def min_clearance(path: np.ndarray, obstacle: Obstacle, step: float = 0.005) -> float:
    """Smallest distance (m) from a polyline (K, 3) to the plant points."""
    return float(obstacle.tree.query(_samples(np.asarray(path, float), step), k=1)[0].min())


def path_length(path: np.ndarray) -> float:
    """Length of a polyline (K, 3), metres."""
    p = np.asarray(path, float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _arc(a: np.ndarray, b: np.ndarray, axis: np.ndarray, r: float, max_step: float) -> np.ndarray:
    ta = np.arctan2(a[1] - axis[1], a[0] - axis[0])
    tb = np.arctan2(b[1] - axis[1], b[0] - axis[0])
    dt = (tb - ta + np.pi) % (2 * np.pi) - np.pi
    n = max(1, int(np.ceil(abs(dt) / max_step)))
    th = ta + dt * np.linspace(0, 1, n + 1)
    z = np.linspace(a[2], b[2], n + 1)
    arc = np.stack([axis[0] + r * np.cos(th), axis[1] + r * np.sin(th), z], 1)
    return np.vstack([a, arc, b])


def route(a, b, obstacle: Obstacle, params: RoutingParams = RoutingParams(), accept=None) -> np.ndarray:
    """(K, 3) waypoints from ``a`` to ``b`` (both included) that keep clear of the plant; ``accept(path)``, if
    given, must also hold (the vehicle's own envelope, :mod:`~leafnbv.flight.envelope`)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d_end = float(obstacle.tree.query(np.vstack([a, b]), k=1)[0].min())
    need = min(params.clearance, 0.95 * d_end)
    straight = np.vstack([a, b])
    if min_clearance(straight, obstacle, params.sample_step) >= need and (accept is None or accept(straight)):
        return straight
    r0 = max(np.linalg.norm(a[:2] - obstacle.axis_xy), np.linalg.norm(b[:2] - obstacle.axis_xy))
    for k in range(params.max_tries):
        r = r0 + k * params.radial_step
        # chords between arc points at angular step s stay outside r cos(s/2): keep that within 5 mm of r
        max_step = min(np.radians(params.max_arc_step_deg), 2 * np.arccos(max(0.0, 1 - 0.005 / r)))
        path = _arc(a, b, obstacle.axis_xy, r, max_step)
        # the arc itself keeps the full clearance; only the legs out to it and back may come as close
        # as their end points are
        if (min_clearance(path[1:-1], obstacle, params.sample_step) >= params.clearance
                and min_clearance(path, obstacle, params.sample_step) >= need and (accept is None or accept(path))):
            return path
    raise RoutingError(f"no route from {a.round(3).tolist()} to {b.round(3).tolist()} keeps {need:.3f} m from the plant "
                       f"(arcs tried up to r = {r:.3f} m)")


def routed_distances(positions: np.ndarray, obstacle: Obstacle, params: RoutingParams = RoutingParams(),
                     accept=None) -> np.ndarray:
    """(M, M) metres: routed path length between every pair of positions (a travel-cost model for the planner);
    ``accept(i, j, path)``, if given, is asked of every route from i to j; inf where no route is found."""
    p = np.asarray(positions, float)
    m = len(p)
    out = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1, m):
            ok = None if accept is None else (lambda path, i=i, j=j: accept(i, j, path))
            try:
                out[i, j] = out[j, i] = path_length(route(p[i], p[j], obstacle, params, ok))
            except RoutingError:
                out[i, j] = out[j, i] = np.inf  # unreachable: never affordable
    return out
