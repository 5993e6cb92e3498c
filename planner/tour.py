"""The one tour loop: choose -> go (fly or charge) -> observe, until nothing affordable is left.

Every tour the harness plans or flies is this loop with its parts injected
(:class:`TourParts`): the offline planner (:func:`~leafnbv.planner.policies.plan`,
cost and charge a distance matrix, observation the predicted visible set),
the offline planner on a belief that changes with what it saw
(:func:`~leafnbv.scenarios.offline.planning.plan_on_belief`), the MAVLink scan
(:mod:`~leafnbv.scenarios.mavlink.scan`, on the mission's routed costs) and
the closed-loop mission (:mod:`~leafnbv.scenarios.mission.loop`: the move is
a flight in pybullet, the charge the length flown, the observation a camera
frame at the pose reached).  The loop itself holds no state but the sequence
and knows nothing of views, clouds or vehicles: views are candidate indices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

TourEnd = Literal["nothing affordable", "max views", "move failed", "stopped after observing"]
"""Why a tour loop ended: no unvisited view fits the budget (the normal end), ``max_views`` were visited,
``go`` failed (the view was not reached, and is not in the sequence), or ``observe`` said stop."""


@dataclass(frozen=True)
class TourParts:
    """What a tour is made of; each part is a callable, usually a bound method of the caller's working object."""

    choose: Callable[[int, frozenset[int], float], int | None]
    """``choose(here, visited, budget_left)``: the next view (a candidate index), or None when nothing unvisited
    is affordable; ``budget_left`` is what may still be spent on here -> ... -> s1, metres.  The cost model that
    decides what is affordable (Euclidean, routed, routed with a reserve margin) is the chooser's."""
    go: Callable[[int, int], bool]
    """``go(here, view)``: move there and charge the move (a distance, or a flight's flown length); False when
    the move failed, which ends the tour before ``view``."""
    observe: Callable[[int], bool]
    """``observe(view)``: take what ``view`` shows into the planner's belief (s1 first, before anything is
    chosen); False ends the tour after it (a mission whose way home no longer fits, say)."""
    budget_left: Callable[[], float]
    """Metres of the budget not yet charged (what the chooser may still spend)."""


@dataclass(frozen=True)
class Tour:
    """A tour loop's outcome: ``sequence`` the views observed in order, s1 first (the return to s1 is
    implied), and why it ended."""

    sequence: tuple[int, ...]
    ended: TourEnd


def run_tour(start: int, parts: TourParts, max_views: int | None = None) -> Tour:
    """Observe ``start`` (s1), then choose, go and observe until nothing is affordable (or ``max_views`` views
    are in the sequence, or a part stops the tour)."""
    seq = [int(start)]
    if not parts.observe(seq[0]):
        return Tour(tuple(seq), "stopped after observing")
    while max_views is None or len(seq) < max_views:
        here = seq[-1]
        view = parts.choose(here, frozenset(seq), parts.budget_left())
        if view is None:
            return Tour(tuple(seq), "nothing affordable")
        if not parts.go(here, int(view)):
            return Tour(tuple(seq), "move failed")
        seq.append(int(view))
        if not parts.observe(seq[-1]):
            return Tour(tuple(seq), "stopped after observing")
    return Tour(tuple(seq), "max views")


class DistanceCharge:
    """The offline charge: a move here -> view costs ``dist[here, view]`` metres of ``budget``.

    ``dist``: (M, M) float64 metres between candidates (Euclidean or routed).  :meth:`go` and
    :meth:`budget_left` are the :class:`TourParts` of that name.
    """

    def __init__(self, dist: np.ndarray, budget: float):
        self.dist, self.budget, self.spent = dist, budget, 0.0

    def go(self, here: int, view: int) -> bool:
        self.spent += self.dist[here, view]
        return True

    def budget_left(self) -> float:
        return self.budget - self.spent
