"""Policy invariants (property tests), receding-horizon behaviour, and the oracle against brute force."""

from itertools import combinations, permutations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafnbv.planner.gains import CentroidGain, CountGain
from leafnbv.planner.oracle import solve_oracle, visibility_groups
from leafnbv.planner.policies import Greedy, PlanningProblem, RecedingHorizon, plan
from leafnbv.planner.views import CandidateSet, CylinderParams, View, tour_cost


def toy_problem(seed: int, m: int, n: int = 60, budget_factor: float = 1.0) -> PlanningProblem:
    rng = np.random.default_rng(seed)
    pos = rng.random((m, 3))
    views = tuple(View(i, pos[i], np.array([0, 0, 0, 1.0]), 0.0, 0, i) for i in range(m))
    cs = CandidateSet(views, np.zeros(3), 1.0, int(rng.integers(m)), CylinderParams(n_columns=1, n_rows=m))
    pts = rng.random((n, 3))
    leaf = rng.integers(-1, 3, n)
    visible = tuple(np.flatnonzero(rng.random(n) < 0.3) for _ in range(m))
    return PlanningProblem(pts, leaf, cs, visible, budget_factor * rng.uniform(0.5, 3.0))


POLICIES = [
    Greedy(CountGain()), Greedy(CentroidGain()),
    RecedingHorizon(CentroidGain()), RecedingHorizon(CountGain(), window=2),
    RecedingHorizon(CentroidGain(), scoring="sequential"),
]


def check_tour(problem, result):
    seq = result.sequence
    assert seq[0] == problem.start
    assert len(set(seq)) == len(seq)
    assert tour_cost(problem.dist, seq) <= problem.budget + 1e-9
    assert result.tour_length == pytest.approx(tour_cost(problem.dist, seq))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 7))
def test_no_policy_breaks_budget_repeats_or_strands(seed, m):
    problem = toy_problem(seed, m)
    for policy in POLICIES:
        r = plan(problem, policy)
        check_tour(problem, r)
        # it stops only when no unvisited view could still be visited and left for s1
        left = problem.budget - sum(problem.dist[a, b] for a, b in zip(r.sequence[:-1], r.sequence[1:]))
        cur = r.sequence[-1]
        for v in set(range(m)) - set(r.sequence):
            assert problem.dist[cur, v] + problem.dist[v, problem.start] > left - 1e-9


def all_orders(views, start):
    """Every visiting order of ``views`` starting at ``start``."""
    rest = [v for v in views if v != start]
    for p in permutations(rest):
        yield (start, *p)


def brute_force_best(problem):
    """Max covered leaf points over all view subsets whose best closed tour fits."""
    m, s = len(problem.candidates), problem.start
    leaf = problem.leaf_index >= 0
    best = 0
    others = [v for v in range(m) if v != s]
    for k in range(len(others) + 1):
        for sub in combinations(others, k):
            cost = min(tour_cost(problem.dist, o) for o in all_orders((s, *sub), s))
            if cost <= problem.budget + 1e-9:
                seen = np.zeros(len(problem.points), bool)
                for v in (s, *sub):
                    seen[problem.visible[v]] = True
                best = max(best, int(np.sum(seen & leaf)))
    return best


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 6))
def test_oracle_is_optimal_and_bounds_the_heuristics(seed, m):
    problem = toy_problem(seed, m)
    r, info = solve_oracle(problem, time_limit=20)
    check_tour(problem, r)
    assert info.status == "optimal"
    assert info.objective == brute_force_best(problem)
    for policy in POLICIES[:3]:
        assert plan(problem, policy).state.covered_leaf_points() <= info.objective


def test_visibility_groups_weights_sum_to_seen_leaf_points():
    problem = toy_problem(3, 5, n=200)
    sig, w = visibility_groups(problem)
    seen = np.zeros(200, bool)
    for v in problem.visible:
        seen[v] = True
    assert w.sum() == np.sum(seen & (problem.leaf_index >= 0))
    assert len(np.unique(sig, axis=0)) == len(sig)


def line_problem(budget):
    """Views on a line at x = 0, 1, 2, 3 (s1 = 0); view 1 sees little, view 3 sees a lot."""
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    views = tuple(View(i, pos[i], np.array([0, 0, 0, 1.0]), 0.0, 0, i) for i in range(4))
    cs = CandidateSet(views, np.zeros(3), 1.0, 0, CylinderParams(n_columns=1, n_rows=4))
    pts = np.random.default_rng(0).random((100, 3))
    leaf = np.zeros(100, int)
    visible = (np.arange(0, 5), np.arange(5, 15), np.arange(15, 20), np.arange(20, 100))
    return PlanningProblem(pts, leaf, cs, visible, budget)


def test_receding_horizon_looks_past_the_best_single_view():
    # budget 4: greedy takes view 1 (10 new points) ... but RH sees 1 -> 3 is unaffordable
    # only via the longer loop; with budget 6 both reach 3 (cost 0->3->0 = 6)
    p = line_problem(6.0)
    assert 3 in plan(p, Greedy(CountGain())).sequence
    r = plan(p, RecedingHorizon(CountGain(), window=3))
    assert r.state.covered_leaf_points() == 100
    assert r.tour_length <= 6.0 + 1e-9


def test_sequential_scoring_does_not_double_count():
    pos = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0.01, 0], [0, 0.1, 0]])
    views = tuple(View(i, pos[i], np.array([0, 0, 0, 1.0]), 0.0, 0, i) for i in range(4))
    cs = CandidateSet(views, np.zeros(3), 1.0, 0, CylinderParams(n_columns=1, n_rows=4))
    pts = np.random.default_rng(1).random((60, 3))
    # views 1 and 2 see the same 30 points, view 3 sees 20 other ones
    vis = (np.arange(0, 1), np.arange(10, 40), np.arange(10, 40), np.arange(40, 60))
    p = PlanningProblem(pts, np.zeros(60, int), cs, vis, budget=0.343)  # (1, 2, 3) is just unaffordable
    state = p.initial_state().add(vis[0])
    seqs = [(1, 2), (1, 3)]
    paper = RecedingHorizon(CountGain(), window=2, scoring="paper")
    seq = RecedingHorizon(CountGain(), window=2, scoring="sequential")
    assert paper._score_paper(p, state, seqs) == [60, 50]  # the shared 30 points counted twice
    assert seq._score_sequential(p, state, seqs) == [30, 50]
    assert set(paper._sequences(p, 0, frozenset({0}), 0.343)) >= {(1, 2), (1, 3)}
    assert (1, 2, 3) not in RecedingHorizon(CountGain())._sequences(p, 0, frozenset({0}), 0.343)
    for policy in (paper, seq):
        r = plan(p, policy)
        assert set(r.sequence) == {0, 1, 3} and r.state.covered_leaf_points() == 51


def test_oracle_never_returns_less_than_an_incumbent():
    problem = toy_problem(7, 8, n=300)
    greedy = plan(problem, Greedy(CountGain()))
    # a time limit too short to find anything better than the start view alone
    r, info = solve_oracle(problem, time_limit=1e-3, incumbents=(greedy.sequence,))
    check_tour(problem, r)
    assert r.state.covered_leaf_points() >= greedy.state.covered_leaf_points()
    assert info.objective == r.state.covered_leaf_points()
    with pytest.raises(ValueError, match="not a feasible tour"):
        solve_oracle(problem, time_limit=5, incumbents=((problem.start, problem.start),))
