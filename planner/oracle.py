"""Optimal oracle: the paper's problem definition solved exactly as a MILP (HiGHS via scipy).

maximise   the number of leaf points seen from at least one visited view
subject to the closed tour through the visited views, starting and ending
           at s1, is at most the budget; no view repeats.

Formulation (M views, G point groups):

* ``x_v`` binary: view v is visited; ``x_s1 = 1``.
* ``e_ij`` binary: the tour goes i -> j (i != j; a zero-cost self-loop at s1
  stands for the tour that never leaves); in- and out-degree of v equal x_v.
* ``f_ij >= 0`` single-commodity flow from s1, ``f_ij <= (M - 1) e_ij``:
  every visited view must receive one unit, which cuts every subtour that
  misses s1.
* ``y_g in [0, 1]``: group g is covered, ``y_g <= sum of x_v over the views
  that see it``.  Leaf points with identical visibility signatures form one
  group weighted by its size, which keeps the model small.
* ``sum d_ij e_ij <= B``.

The solver's time limit and the reported MIP gap say how close to optimal
the returned tour is; it bounds how far greedy and receding horizon are from
the best possible tour, which the paper cannot say.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from leafnbv.planner.policies import PlanningProblem, PlanResult
from leafnbv.planner.views import tour_cost


@dataclass(frozen=True)
class OracleInfo:
    """How the MILP went."""

    status: str
    objective: float
    """Covered leaf points of the returned tour."""
    bound: float
    """Solver's upper bound on the optimum (NaN if unknown)."""
    mip_gap: float
    """(bound - objective) / objective as HiGHS reports it; 0 = proven optimal."""
    seconds: float
    n_groups: int


def visibility_groups(problem: PlanningProblem) -> tuple[np.ndarray, np.ndarray]:
    """Leaf points grouped by the set of views that see them.

    Returns:
        signatures: (G, M) bool, view v sees group g.
        weights: (G,) int64 leaf points per group.
    Groups seen from no view are dropped.
    """
    leaf = np.flatnonzero(problem.leaf_index >= 0)
    pos = np.full(len(problem.points), -1, np.int64)
    pos[leaf] = np.arange(len(leaf))
    sig = np.zeros((len(leaf), len(problem.candidates)), bool)
    for v, vis in enumerate(problem.visible):
        p = pos[vis]
        sig[p[p >= 0], v] = True
    seen = sig.any(axis=1)
    packed = np.packbits(sig[seen], axis=1)
    uniq, inverse, counts = np.unique(packed, axis=0, return_inverse=True, return_counts=True)
    signatures = np.unpackbits(uniq, axis=1, count=sig.shape[1]).astype(bool)
    return signatures, counts.astype(np.int64)


def _order_tour(edges: np.ndarray, start: int) -> list[int]:
    seq, cur = [start], start
    m = len(edges)
    for _ in range(m):
        nxt = int(np.argmax(edges[cur]))
        if edges[cur, nxt] < 0.5 or nxt == start:
            break
        seq.append(nxt)
        cur = nxt
    return seq


def solve_oracle(problem: PlanningProblem, time_limit: float = 60.0, mip_rel_gap: float = 1e-4,
                 incumbents: tuple[tuple[int, ...], ...] = ()) -> tuple[PlanResult, OracleInfo]:
    """The best closed tour within the budget (or the best found in ``time_limit`` seconds).

    ``incumbents`` are feasible tours from other planners (each starting at
    s1).  scipy's ``milp`` takes no warm start, so when the time limit ends on
    a tour that covers less than the best of them, that incumbent is returned
    instead (status ``"time_limit_incumbent"``); the solver's bound still
    holds, so the gap is recomputed against the returned tour.
    """
    t0 = time.perf_counter()
    m, s = len(problem.candidates), problem.start
    sig, w = visibility_groups(problem)
    g = len(w)
    # variable layout: x (m) | e (m*m) | f (m*m) | y (g)
    nx, ne, nf = m, m * m, m * m
    ox, oe, of, oy = 0, nx, nx + ne, nx + ne + nf
    n = oy + g
    c = np.zeros(n)
    c[oy:] = -w  # maximise covered points
    lb, ub = np.zeros(n), np.ones(n)
    ub[of:oy] = m - 1
    lb[ox + s] = 1.0
    diag = np.arange(m) * m + np.arange(m)
    ub[oe + diag] = 0.0
    ub[oe + s * m + s] = 1.0  # self-loop: the tour that stays at s1
    integrality = np.zeros(n)
    integrality[ox:of] = 1
    rows, cols, vals, lo, hi = [], [], [], [], []
    r = 0

    def add(cs, vs, lo_, hi_):
        nonlocal r
        rows.extend([r] * len(cs))
        cols.extend(cs)
        vals.extend(vs)
        lo.append(lo_)
        hi.append(hi_)
        r += 1

    for v in range(m):
        out_e = [oe + v * m + j for j in range(m)]
        in_e = [oe + i * m + v for i in range(m)]
        add(out_e + [ox + v], [1.0] * m + [-1.0], 0.0, 0.0)
        add(in_e + [ox + v], [1.0] * m + [-1.0], 0.0, 0.0)
        out_f = [of + v * m + j for j in range(m) if j != v]
        in_f = [of + i * m + v for i in range(m) if i != v]
        if v == s:
            others = [ox + u for u in range(m) if u != s]
            add(out_f + in_f + others, [1.0] * len(out_f) + [-1.0] * len(in_f) + [-1.0] * len(others), 0.0, 0.0)
        else:
            add(in_f + out_f + [ox + v], [1.0] * len(in_f) + [-1.0] * len(out_f) + [-1.0], 0.0, 0.0)
    for i in range(m):
        for j in range(m):
            if i != j:
                add([of + i * m + j, oe + i * m + j], [1.0, -(m - 1)], -np.inf, 0.0)
    dist = problem.dist.copy()
    np.fill_diagonal(dist, 0.0)
    add(list(range(oe, oe + ne)), dist.ravel().tolist(), -np.inf, problem.budget)
    for k in range(g):
        views = np.flatnonzero(sig[k])
        add([oy + k] + [ox + v for v in views], [1.0] + [-1.0] * len(views), -np.inf, 0.0)
    a = sparse.csr_matrix((vals, (rows, cols)), shape=(r, n))
    res = milp(c, constraints=LinearConstraint(a, lo, hi), integrality=integrality, bounds=Bounds(lb, ub),
               options={"time_limit": float(time_limit), "mip_rel_gap": float(mip_rel_gap), "disp": False})
    seconds = time.perf_counter() - t0
    if res.x is None and not incumbents:
        raise RuntimeError(f"oracle MILP found no tour ({res.message})")
    seq = [s] if res.x is None else _order_tour(res.x[oe:oe + ne].reshape(m, m), s)
    state = problem.initial_state()
    for v in seq:
        state = state.add(problem.visible[v])
    objective = float(state.covered_leaf_points())
    bound = float(-res.mip_dual_bound) if getattr(res, "mip_dual_bound", None) is not None else float("nan")
    gap = float(res.mip_gap) if getattr(res, "mip_gap", None) is not None and res.x is not None else float("nan")
    status = "optimal" if res.status == 0 else ("time_limit" if res.status == 1 else f"status_{res.status}")
    for tour in incumbents:
        tour = tuple(int(v) for v in tour)
        if tour[0] != s or len(set(tour)) != len(tour) or tour_cost(problem.dist, tour) > problem.budget + 1e-9:
            raise ValueError(f"incumbent {tour} is not a feasible tour from s1 = {s}")
        alt = problem.initial_state()
        for v in tour:
            alt = alt.add(problem.visible[v])
        if alt.covered_leaf_points() > objective:
            seq, state, objective, status = list(tour), alt, float(alt.covered_leaf_points()), "time_limit_incumbent"
    if status == "time_limit_incumbent" and np.isfinite(bound) and objective > 0:
        gap = (bound - objective) / objective
    plan = PlanResult("oracle", "coverage", tuple(seq), tour_cost(problem.dist, seq), problem.budget, state,
                      tuple([0.0] * len(seq)))
    return plan, OracleInfo(status, objective, bound, gap, seconds, g)
