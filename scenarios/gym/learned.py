"""The learned baseline: a masked PPO policy (sb3-contrib's MaskablePPO) trained on the NBV environment.

Needs the optional extra ``rl`` (stable-baselines3, sb3-contrib, torch); nothing else in leafnbv imports it.

* :func:`~leafnbv.scenarios.gym.training.train` fits a policy on an environment's plant pool;
* :class:`LearnedPolicy` is a :class:`~leafnbv.planner.policies.Policy` that asks the trained network
  for the next view, reading the same features (:func:`~leafnbv.planner.view_features.encode`) from the
  planner's problem and state, so ``leafnbv offline`` runs it through the same tour loop as the
  heuristics (``planner.methods = ["learned:PATH"]``).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from leafnbv.errors import LeafnbvError
from leafnbv.planner.policies import PlanningProblem, affordable
from leafnbv.planner.view_features import encode, reference_leaf_points


class LearnedPolicyError(LeafnbvError, ValueError):
    """A learned policy that cannot be loaded or trained: names the file or the argument."""


def _sb3():
    try:
        from sb3_contrib import MaskablePPO
    except ImportError:
        raise LearnedPolicyError("the learned baseline needs the optional extra: pip install -e .[rl] "
                                 "(stable-baselines3, sb3-contrib, torch)") from None
    return MaskablePPO


@lru_cache(maxsize=8)
def load_model(path: str):
    """The MaskablePPO model saved at ``path`` (loaded once per process, on the CPU)."""
    p = Path(path)
    if not p.is_file():
        raise LearnedPolicyError(f"learned policy {path}: no such file")
    return _sb3().load(str(p), device="cpu")


class LearnedPolicy:
    """Next view = the trained policy's most likely affordable action on the features of ``(problem, state)``."""

    def __init__(self, path: str, name: str | None = None):
        self.path = str(path)
        self.name = name or f"learned:{path}"
        self.model = load_model(self.path)
        self._n_ref: tuple[object, int] | None = None
        """(the problem's visible sets, its reference leaf points): the object itself is held, not its id(),
        which a later problem's could reuse once the first is freed."""

    def next_view(self, problem: PlanningProblem, state, current, visited, budget_left):
        ok = affordable(problem, current, visited, budget_left)
        if not ok.any():
            return None
        if self._n_ref is None or self._n_ref[0] is not problem.visible:
            self._n_ref = (problem.visible, reference_leaf_points(problem))
        obs = encode(problem, state, current, visited, budget_left, self._n_ref[1])
        if self.model.observation_space.shape != obs.shape:
            raise LearnedPolicyError(f"learned policy {self.path}: trained on {self.model.observation_space.shape} "
                                     f"features, the problem has {obs.shape} ({len(problem.candidates)} views)")
        action, _ = self.model.predict(obs, action_masks=ok, deterministic=True)
        return int(action)
