"""The one tour loop on hand-made parts: order of calls, the budget it passes, each way it ends."""

import numpy as np

from leafnbv.planner.tour import DistanceCharge, TourParts, run_tour

LINE = np.abs(np.subtract.outer(np.arange(4.0), np.arange(4.0)))  # four views 1 m apart on a line


def _parts(charge, calls, fail_at=None, stop_at=None):
    def choose(here, visited, left):
        calls.append(("choose", here, visited, left))
        ok = [v for v in range(4) if v not in visited and LINE[here, v] + LINE[v, 0] <= left + 1e-9]
        return ok[0] if ok else None

    def go(here, view):
        calls.append(("go", here, view))
        return view != fail_at and charge.go(here, view)

    def observe(view):
        calls.append(("observe", view))
        return view != stop_at

    return TourParts(choose, go, observe, charge.budget_left)


def test_observes_s1_first_then_chooses_with_what_is_left():
    calls = []
    tour = run_tour(0, _parts(DistanceCharge(LINE, 4.0), calls))
    assert tour.sequence == (0, 1, 2) and tour.ended == "nothing affordable"
    assert calls[0] == ("observe", 0)
    assert [c[3] for c in calls if c[0] == "choose"] == [4.0, 3.0, 2.0]  # 4 m, then 1 m and 1 m charged


def test_a_failed_move_ends_before_the_view_and_a_stop_after_it():
    assert run_tour(0, _parts(DistanceCharge(LINE, 6.0), [], fail_at=2)).sequence == (0, 1)
    assert run_tour(0, _parts(DistanceCharge(LINE, 6.0), [], fail_at=2)).ended == "move failed"
    stopped = run_tour(0, _parts(DistanceCharge(LINE, 6.0), [], stop_at=1))
    assert stopped.sequence == (0, 1) and stopped.ended == "stopped after observing"
    assert run_tour(0, _parts(DistanceCharge(LINE, 6.0), [], stop_at=0)).sequence == (0,)


def test_max_views_counts_s1():
    tour = run_tour(0, _parts(DistanceCharge(LINE, 6.0), []), max_views=2)
    assert tour.sequence == (0, 1) and tour.ended == "max views"
