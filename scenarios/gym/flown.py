"""The flown fidelity: each action flies the routed legs in pybullet, captures, and is charged what was flown.

An episode is a closed-loop mission (:func:`~leafnbv.scenarios.mission.session.mission_session`, the same
set-up ``leafnbv run`` flies): at reset the world is built (or, on the plant of the last episode, its world
reused), the vehicle takes off from its pad and captures at s1; a step is :meth:`Mission.go <leafnbv.scenarios.mission.loop.Mission.go>` (Ruckig legs
flown by the geometric controller, the flown length charged) then :meth:`Mission.observe` (the depth
camera's frame matched into the planner's belief).  The chooser's costs are the mission's routed costs
inflated by ``reserve_margin``, the budget left :meth:`Mission.budget_left`.  When nothing is
affordable, or a flight fails, the vehicle flies home and lands and the episode ends with the
mission's status and the F1 of what the camera reconstructed.

The mission settings (vehicle, camera, flight, routing, views, seed) are a mission scenario's
(default ``scenarios/demo.toml``); its plant is the pool's plant and its budget the environment's.
"""

from __future__ import annotations

import dataclasses
from contextlib import ExitStack

import numpy as np

from leafnbv.planner.gains import CentroidGain
from leafnbv.planner.view_features import affordable_mask, encode, reference_leaf_points
from leafnbv.scenarios.config.mission import MissionScenario, load_scenario, parse_any
from leafnbv.scenarios.config.offline import OfflineScenario
from leafnbv.scenarios.config.plants import load_cloud
from leafnbv.scenarios.gym.pool import EnvConfigError
from leafnbv.scenarios.mission.record import MissionStatus


def mission_scenario(mission) -> MissionScenario:
    """A mission scenario from a path or preset name, a TOML-shaped dict (with ``kind = "mission"``), a
    :class:`MissionScenario`, or None (``demo``)."""
    if isinstance(mission, MissionScenario):
        return mission
    if mission is None or isinstance(mission, (str, bytes)) or hasattr(mission, "__fspath__"):
        kind, s = load_scenario("demo" if mission is None else mission)
    elif isinstance(mission, dict):
        kind, s = parse_any({"kind": "mission", **mission}, "<env mission>")
    else:
        raise EnvConfigError(f"mission: a path, a dict or a MissionScenario, not {type(mission).__name__}")
    if kind != "mission":
        raise EnvConfigError(f"mission: kind = {kind!r}; the flown fidelity flies a mission scenario")
    return s


CLOUD_CACHE = 8
"""Pool plants a runner keeps loaded (least recently loaded dropped first)."""


def _cloud_key(spec: dict) -> str:
    """What makes a pool plant's cloud: its spec, and for a file its size and modification time."""
    key = repr(sorted((k, repr(v)) for k, v in spec.items()))
    if spec.get("file"):
        from leafnbv.scenarios.config.paths import resolve_plant_file

        st = resolve_plant_file(spec["file"]).stat()
        key += f"|{st.st_size}|{st.st_mtime_ns}"
    return key


def _read_only(cloud):
    """``cloud`` with its arrays marked read-only: the runner hands the same one to every episode."""
    for a in (cloud.points, cloud.rgb, cloud.class_ids, cloud.instance_ids):
        a.flags.writeable = False
    return cloud


class FlownRunner:
    """Opens one mission per episode on the pool's plants; ``close`` ends the last one and its world.

    A pool plant is loaded (or generated) once and kept, and its world is kept while episodes stay on it: a
    flown reset spent about a third of its time regenerating the same plant and a quarter rebuilding its world.
    So is the mission's set-up on that plant at each budget (geometry, costs, the F1 reference): planning and
    rendering them again were about 0.3 s of a 0.68 s reset.
    """

    def __init__(self, mission, offline: OfflineScenario):
        self.base = mission_scenario(mission)
        m = self.base.views.n_columns * self.base.views.n_rows
        n = offline.views.n_columns * offline.views.n_rows
        if m != n:
            raise EnvConfigError(f"mission [views]: {m} candidates, the environment's scenario has {n}")
        self._stack: ExitStack | None = None
        self._clouds: dict[str, object] = {}
        self._world = None
        self._world_key: str | None = None
        self._prepared: dict = {}
        """budget -> the :class:`~leafnbv.scenarios.mission.setup.PreparedMission` of the world's plant."""

    def cloud(self, spec: dict, key: str | None = None):
        """The :class:`~leafnbv.sim.plant.cloud.PlantCloud` of pool plant ``spec`` (read-only arrays, shared
        by the episodes on it); ``key`` its :func:`_cloud_key` when the caller has it."""
        key = _cloud_key(spec) if key is None else key
        hit = self._clouds.get(key)
        if hit is None:
            if len(self._clouds) >= CLOUD_CACHE:
                self._clouds.pop(next(iter(self._clouds)))
            hit = self._clouds[key] = _read_only(load_cloud(spec))
        return hit

    def scenario_for(self, spec: dict, budget) -> MissionScenario:
        """The mission scenario flying plant ``spec`` at ``budget`` (a budget name)."""
        if not isinstance(budget, str):
            raise EnvConfigError(f"budget: the flown fidelity takes a budget name (B1, B2, B3), not {budget!r}")
        plant = dataclasses.replace(self.base.plant, file=spec.get("file", ""),
                                    cultivar=spec.get("cultivar", self.base.plant.cultivar),
                                    stage=spec.get("stage", self.base.plant.stage),
                                    seed=spec.get("seed", self.base.plant.seed),
                                    setting=spec.get("setting", self.base.plant.setting))
        return dataclasses.replace(self.base, plant=plant,
                                   planner=dataclasses.replace(self.base.planner, budget=budget))

    def world(self, spec: dict, key: str | None = None):
        """The pybullet world of pool plant ``spec``, built once while episodes stay on that plant (building it
        was a quarter of a flown reset); another plant's replaces it."""
        key = _cloud_key(spec) if key is None else key
        if self._world is None or key != self._world_key:
            from leafnbv.sim.world import SimWorld

            self._close_world()
            world = SimWorld()
            try:
                world.load_plant(self.cloud(spec, key))
            except BaseException:
                world.close()
                raise
            self._world, self._world_key = world, key
        return self._world

    def episode(self, spec: dict, budget, reward: str) -> "FlownEpisode":
        from leafnbv.scenarios.mission.session import mission_session

        self.end_episode()
        s = self.scenario_for(spec, budget)
        self._stack = ExitStack()
        key = _cloud_key(spec)  # once: a file plant's key stats the file
        world = self.world(spec, key)  # before the kept set-ups are looked at: another plant's world drops them
        session = self._stack.enter_context(mission_session(s, self.cloud(spec, key), progress=False, world=world,
                                                            prepared=self._prepared.get(budget)))
        if session.prepared is not None:
            self._prepared[budget] = session.prepared
        if session.mission is None:
            status = session.rec.outcome.status
            self.end_episode()
            raise EnvConfigError(f"flown plant {spec['name']}: the mission cannot start ({status.value}: "
                                 f"{session.rec.outcome.detail})")
        return FlownEpisode(spec, session, reward)

    def end_episode(self) -> None:
        """Ends the episode's mission (its vehicle leaves the world); the world stays for the next episode."""
        if self._stack is not None:
            stack, self._stack = self._stack, None
            stack.close()

    def _close_world(self) -> None:
        if self._world is not None:
            world, self._world, self._world_key = self._world, None, None
            self._prepared = {}
            world.close()

    def close(self) -> None:
        """Ends the episode and closes the world."""
        try:
            self.end_episode()
        finally:
            self._close_world()


class FlownEpisode:
    """The closed loop step by step; the same interface as :class:`~leafnbv.scenarios.gym.episode.OfflineEpisode`."""

    def __init__(self, spec: dict, session, reward: str):
        self.spec, self.session, self.reward = spec, session, reward
        self.m, self.rec = session.mission, session.rec
        self.start = self.rec.setup.cands.start
        self.budget = self.rec.setup.budget
        self.stopped = False
        self.finished = False
        self.m.observe(self.start)  # the take-off reached s1: capture there
        self.n_ref = reference_leaf_points(self.problem)
        self._last_f1 = self._f1()

    @property
    def sequence(self) -> list[int]:
        return self.rec.seen.sequence

    @property
    def here(self) -> int:
        return self.rec.seen.sequence[-1]

    def budget_left(self) -> float:
        return self.m.budget_left()

    @property
    def problem(self):
        return self.session.problem()

    @property
    def state(self):
        return self.m.planner.state

    def mask(self) -> np.ndarray:
        if self.stopped:
            return np.zeros(len(self.rec.setup.cands), bool)
        return affordable_mask(self.session.cost, self.start, self.here, set(self.sequence) | self.session.blocked,
                               self.budget_left())

    def observation(self) -> np.ndarray:
        obs = encode(self.problem, self.state, self.here, self.sequence, self.budget_left(), self.n_ref)
        if self.session.blocked:  # views the vehicle cannot reach are never affordable
            per = obs[:-3].reshape(len(self.rec.setup.cands), -1)
            per[list(self.session.blocked), 5] = 0.0
        return obs

    @property
    def coverage(self) -> float:
        """Observed model leaf points over ``n_ref`` (the leaf points some view is predicted to see); in flight
        it can pass 1: the camera also marks points the prediction (HPR) did not expect."""
        return self.state.covered_leaf_points() / max(self.n_ref, 1)

    def _f1(self) -> float:
        score = self.rec.seen.recon.f1()
        return score.f1 if score is not None else 0.0

    def step(self, view: int) -> float:
        """Fly here -> ``view`` and capture there; the step's reward (0 when the flight failed, which ends
        the episode)."""
        before_cov = self.coverage
        cig = CentroidGain().score(self.state.new_points(self.problem.visible[view]), self.state)
        if not self.m.go(self.here, int(view)):
            self.stopped = True
            return 0.0
        if not self.m.observe(int(view)):
            self.stopped = True
        if self.reward == "coverage":
            return self.coverage - before_cov
        if self.reward == "cig":
            return cig / (np.e * max(self.n_ref, 1))
        before, self._last_f1 = self._last_f1, self._f1()
        return self._last_f1 - before

    def finish(self) -> None:
        """Fly home and land (once)."""
        if not self.finished:
            self.finished = True
            if self.rec.outcome.status in (MissionStatus.RUNNING, MissionStatus.BUDGET_EXCEEDED):
                self.m.fly_home()

    def info(self) -> dict:
        return {"plant": self.spec["name"], "sequence": tuple(self.sequence), "budget_m": self.budget,
                "budget_left_m": self.budget_left(), "coverage": self.coverage, "flown_m": self.rec.flight.flown_total}

    def final_info(self) -> dict:
        self.finish()
        score = self.rec.seen.recon.f1()
        return {"f1": score.f1 if score else 0.0, "precision": score.precision if score else 0.0,
                "recall": score.recall if score else 0.0, "status": self.rec.outcome.status.value,
                "covered_leaf_points": self.state.covered_leaf_points()}
