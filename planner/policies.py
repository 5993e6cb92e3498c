"""View-selection policies under a travel budget, and :func:`plan`, the offline tour loop that runs them.

A :class:`PlanningProblem` fixes the plant model, the candidates, their
visible sets and the budget.  :func:`plan` runs a policy from s1 until no
unvisited view is affordable, observing each executed view, and returns the
closed tour (the loop is :func:`~leafnbv.planner.tour.run_tour`, shared with
the closed-loop mission).  Every policy keeps the invariant: the closed tour
(current -> next -> s1) never exceeds the budget, no view repeats, the tour
ends at s1.

Receding horizon scoring (``RecedingHorizon.scoring``):

* ``"paper"`` (default, Sec. V eq. 2): every view of a candidate sequence is
  scored against the current observations O_t and the scores are summed.
* ``"sequential"``: each view is scored against O_t plus what the earlier
  views of the same sequence would reveal; slower, no double counting.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from leafnbv.planner.gains import Gain
from leafnbv.planner.state import ObservationState
from leafnbv.planner.tour import DistanceCharge, TourParts, run_tour
from leafnbv.planner.views import CandidateSet, distance_matrix, tour_cost

EPS = 1e-9  # metres of slack on budget comparisons (float sums of the same legs)


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """Everything a policy may look at.

    Attributes:
        points: (N, 3) float64 metres, world: the plant model.
        leaf_index: (N,) int32 dense leaf per point, -1 for non-leaf.
        candidates: the candidate views; ``candidates.start`` is s1.
        visible: per view, (K_v,) int64 indices into ``points``.
        budget: metres of travel for the closed tour.
        dist: (M, M) float64 metres between views (Euclidean unless a routed
            cost model is given).
    """

    points: np.ndarray
    leaf_index: np.ndarray
    candidates: CandidateSet
    visible: tuple[np.ndarray, ...]
    budget: float
    dist: np.ndarray = field(default=None)

    def __post_init__(self):
        if self.dist is None:
            object.__setattr__(self, "dist", distance_matrix(self.candidates.positions))
        if len(self.visible) != len(self.candidates):
            raise ValueError(f"{len(self.visible)} visible sets for {len(self.candidates)} views")

    @property
    def start(self) -> int:
        return self.candidates.start

    def initial_state(self) -> ObservationState:
        return ObservationState.empty(self.points, self.leaf_index)


class Policy(Protocol):
    name: str

    def next_view(self, problem: PlanningProblem, state: ObservationState, current: int,
                  visited: frozenset[int], budget_left: float) -> int | None: ...


def affordable(problem: PlanningProblem, current: int, visited, budget_left: float) -> np.ndarray:
    """(M,) bool: unvisited views v with d(current, v) + d(v, s1) <= budget_left."""
    d = problem.dist
    ok = d[current] + d[:, problem.start] <= budget_left + EPS
    ok[list(visited)] = False
    return ok


def view_gains(problem: PlanningProblem, state: ObservationState, gain: Gain, views) -> dict[int, float]:
    """Gain of each view in ``views`` against ``state``."""
    return {int(v): gain.score(state.new_points(problem.visible[v]), state) for v in views}


@dataclass(frozen=True)
class Greedy:
    """Greedy NBV: the affordable view with the highest gain (ties: lowest index)."""

    gain: Gain
    name: str = "greedy"

    def next_view(self, problem, state, current, visited, budget_left):
        ok = np.flatnonzero(affordable(problem, current, visited, budget_left))
        if len(ok) == 0:
            return None
        g = view_gains(problem, state, self.gain, ok)
        return max(ok, key=lambda v: (g[int(v)], -v)).item()


@dataclass(frozen=True)
class RecedingHorizon:
    """Best sequence of up to ``window`` distinct unvisited views whose closed cost fits; execute its first."""

    gain: Gain
    window: int = 3
    scoring: str = "paper"
    name: str = "rh"

    def __post_init__(self):
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window}")
        if self.scoring not in ("paper", "sequential"):
            raise ValueError(f"scoring must be 'paper' or 'sequential', got {self.scoring!r}")

    def _sequences(self, problem, current, visited, budget_left):
        """Feasible sequences (tuples of view indices), depth-first with budget pruning."""
        d, s1 = problem.dist, problem.start
        free = [v for v in range(len(problem.candidates)) if v not in visited]
        out = []

        def grow(seq, spent):
            last = seq[-1] if seq else current
            for v in free:
                if v in seq:
                    continue
                c = spent + d[last, v]
                if c + d[v, s1] <= budget_left + EPS:
                    nxt = seq + (v,)
                    out.append(nxt)
                    if len(nxt) < self.window:
                        grow(nxt, c)

        grow((), 0.0)
        return out

    def _score_paper(self, problem, state, seqs):
        views = sorted({v for s in seqs for v in s})
        g = view_gains(problem, state, self.gain, views)
        return [sum(g[v] for v in s) for s in seqs]

    def _score_sequential(self, problem, state, seqs):
        memo_state = {(): state}
        memo_gain = {}

        def state_after(prefix):
            if prefix not in memo_state:
                memo_state[prefix] = state_after(prefix[:-1]).add(problem.visible[prefix[-1]])
            return memo_state[prefix]

        def gain_of(prefix, v):
            key = (prefix, v)
            if key not in memo_gain:
                st = state_after(prefix)
                memo_gain[key] = self.gain.score(st.new_points(problem.visible[v]), st)
            return memo_gain[key]

        return [sum(gain_of(s[:k], s[k]) for k in range(len(s))) for s in seqs]

    def next_view(self, problem, state, current, visited, budget_left):
        seqs = self._sequences(problem, current, visited, budget_left)
        if not seqs:
            return None
        scores = (self._score_paper if self.scoring == "paper" else self._score_sequential)(problem, state, seqs)
        best = max(range(len(seqs)), key=lambda i: (scores[i], -len(seqs[i]), tuple(-x for x in seqs[i])))
        return seqs[best][0]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned closed tour and what it observed.

    Attributes:
        sequence: view indices in visiting order, starting with s1 (the return to s1 is implied).
        tour_length: closed tour length, metres.
        budget: metres.
        state: observations after the last view.
        step_gains: gain of each executed view when it was chosen (s1: 0).
    """

    policy: str
    gain: str
    sequence: tuple[int, ...]
    tour_length: float
    budget: float
    state: ObservationState
    step_gains: tuple[float, ...]

    @property
    def budget_used(self) -> float:
        """Fraction of the budget the closed tour uses."""
        return self.tour_length / self.budget if self.budget > 0 else 0.0


def choose_with(policy: Policy, problem: Callable[[], PlanningProblem], state: Callable[[], ObservationState],
                blocked: frozenset[int] = frozenset()) -> Callable[[int, frozenset[int], float], int | None]:
    """A :class:`~leafnbv.planner.tour.TourParts` ``choose``: ``policy`` on the current ``problem()`` and
    ``state()`` (a belief may rebuild both after every observation), never choosing a view in ``blocked``."""

    def choose(here: int, visited: frozenset[int], budget_left: float) -> int | None:
        return policy.next_view(problem(), state(), here, visited | blocked, budget_left)

    return choose


def plan(problem: PlanningProblem, policy: Policy, max_views: int | None = None,
         blocked: frozenset[int] = frozenset()) -> PlanResult:
    """Run ``policy`` from s1 until nothing affordable is left (or ``max_views`` are visited), never choosing a
    view in ``blocked``: the tour loop (:func:`~leafnbv.planner.tour.run_tour`) with ``problem.dist`` as cost
    and charge and each view's visible set as its observation."""
    gain = getattr(policy, "gain", None)
    state = [problem.initial_state()]
    gains: list[float] = []

    def observe(v: int) -> bool:
        now = state[0]
        gains.append(gain.score(now.new_points(problem.visible[v]), now) if gains and gain is not None else 0.0)
        state[0] = now.add(problem.visible[v])
        return True

    charge = DistanceCharge(problem.dist, problem.budget)
    choose = choose_with(policy, lambda: problem, lambda: state[0], blocked)
    parts = TourParts(choose, charge.go, observe, charge.budget_left)
    seq = run_tour(problem.start, parts, max_views).sequence
    return PlanResult(policy.name, getattr(gain, "name", ""), seq, tour_cost(problem.dist, seq), problem.budget,
                      state[0], tuple(gains))
