"""The heuristics and the oracle run through the environment: the one tour loop, the environment's step as the move.

:func:`policy_tour` plugs a :class:`~leafnbv.planner.policies.Policy` into
:func:`~leafnbv.planner.tour.run_tour` with the environment as its parts:
``choose`` asks the policy on the environment's problem and state, ``go``
is ``env.step`` (which charges and observes), ``budget_left`` the
environment's.  :func:`sequence_tour` steps a fixed tour (the oracle's).

A tour that stops while views are still affordable (a fixed sequence run out, a policy that picks nothing)
ends no step, so no step reports the scores; both drivers then score the episode where the tour stopped
(``final_info``: a flown episode flies home and lands first), and the result always carries the tour's
``f1``, ``precision`` and ``recall``.
"""

from __future__ import annotations

from leafnbv.planner.policies import Policy, choose_with
from leafnbv.planner.tour import TourParts, run_tour


def _parts(env, choose, last: dict) -> TourParts:
    u = env.unwrapped

    def go(here: int, view: int) -> bool:
        _, reward, terminated, truncated, info = env.step(view)
        last.update(info, invalid=info.get("invalid_action", False), ret=last.get("ret", 0.0) + reward)
        return not info.get("invalid_action", False)

    return TourParts(choose, go, lambda v: True, u.budget_left)  # reset observed s1; step observes the rest


def _result(env, tour, last: dict, start: dict) -> dict:
    """The tour's result: the last step's info (with the episode's final scores if no step ended it), the
    sequence, ``return`` and the coverage at s1."""
    if "f1" not in last:  # stopped with views still affordable: no step ended the episode
        last.update(env.unwrapped.episode.final_info())
    return {**last, "sequence": tour.sequence, "return": last.get("ret", 0.0), "coverage_start": start["coverage"]}


def policy_tour(env, policy: Policy, seed=None, options=None) -> dict:
    """Reset ``env`` and run ``policy`` through it to the end; the last step's info (with the tour's scores)
    plus ``return``."""
    _, info = env.reset(seed=seed, options=options)
    u = env.unwrapped
    last = dict(info)
    choose = choose_with(policy, lambda: u.problem, lambda: u.state)
    return _result(env, run_tour(u.here, _parts(env, choose, last)), last, info)


def sequence_tour(env, sequence, seed=None, options=None) -> dict:
    """Reset ``env`` and step the tour ``sequence`` (s1 first) through it; the last step's info (with the tour's
    scores) plus ``return``."""
    _, info = env.reset(seed=seed, options=options)
    u = env.unwrapped
    if int(sequence[0]) != u.here:
        raise ValueError(f"the tour starts at {sequence[0]}, the environment at s1 = {u.here}")
    rest = iter(int(v) for v in sequence[1:])
    last = dict(info)
    tour = run_tour(u.here, _parts(env, lambda here, visited, left: next(rest, None), last))
    return _result(env, tour, last, info)
