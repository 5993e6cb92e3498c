"""The closed loop: the planner chooses, the quadrotor flies, the camera sees, the budget pays what was flown.

1. At the current state the policy chooses the next view among those whose
   routed travel there and home, inflated by ``reserve_margin``, fits what is
   left of the budget; candidates are predicted with HPR or rendering.
2. Collision-safe Ruckig legs are planned and flown in pybullet.
3. At the pose actually reached the depth camera renders a frame (the D405's
   errors on), placed with the state estimate's pose (``[state]``).
4. The flown pipeline (:mod:`~leafnbv.scenarios.mission.reconstruction`)
   labels its points (the camera's segmentation or the planner's model) and
   registers the frame; its leaf points are the observation: matched to the
   planner's model (:class:`~leafnbv.scenarios.model_sources.model.PlannerBelief`:
   the truth, a prior scan, or the prior with what was observed), they update
   the planner's state.  When the mission ends the pipeline builds the
   scored reconstruction (``[reconstruction] method``).
5. The flown length is charged.  When nothing is affordable the vehicle flies
   home to s1, closing the paper's tour, and lands on the home pad.  A
   collision or other flight failure ends the mission with its status,
   keeping what was observed.

Steps 1-5 are the one tour loop (:func:`~leafnbv.planner.tour.run_tour`) with
the :class:`Mission`'s :meth:`~Mission.go` (fly, charged by the flight),
:meth:`~Mission.observe` (capture, budget check) and
:meth:`~Mission.budget_left` as its parts.

The mission starts landed on the home pad beside the plant and takes off to
s1; take-off and landing are reported apart from the tour and charged only
if the scenario says so (``[pad] charge``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import OK, FlightLog, FlyParams, fly
from leafnbv.planner.methods import make_policy
from leafnbv.planner.policies import choose_with
from leafnbv.planner.tour import TourParts, run_tour
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.evaluation.incremental import GrowingReconstruction
from leafnbv.flight.battery import LEVEL_NAMES
from leafnbv.scenarios.mission.energy import EnergyAccount
from leafnbv.scenarios.mission.geometry import MissionGeometry
from leafnbv.scenarios.mission.planning import start_planner, truth_reference
from leafnbv.scenarios.mission.reconstruction import RECON_VOXEL, FlownReconstruction
from leafnbv.scenarios.mission.record import MissionRecord, MissionScene, MissionStatus, Step, Transit
from leafnbv.scenarios.mission.setup import flown_reconstruction
from leafnbv.sim.camera import Intrinsics, NoiseModel, render
from leafnbv.sim.plant.cloud import OTHER, TABLE, PlantCloud, planner_model_of
from leafnbv.sim.quadrotor import QuadrotorBody
from leafnbv.scenarios.model_sources.model import PlannerBelief
from leafnbv.sim.renderer import WorldRenderer
from leafnbv.sim.state_estimate import PoseEstimator
from leafnbv.sim.world import SimWorld


def intrinsics_of(s: MissionScenario) -> Intrinsics:
    return s.camera.intrinsics()


def _errors(e: dict) -> dict:
    return {k: e[k] for k in ("estimate_error_m", "estimate_error_deg", "registered_error_m", "registered_error_deg")}


def _iou(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    sa, sb = set(a[mask[a]].tolist()), set(b[mask[b]].tolist())
    return len(sa & sb) / len(sa | sb) if sa | sb else 1.0


@dataclass(eq=False)
class Mission:
    """The working parts of one mission, held together while it flies.

    ``world`` (the pybullet scene), ``body`` (the vehicle in it), ``controller``,
    ``intrinsics``, ``noise`` and ``rng`` (the camera), ``planner`` (the
    planner's model of the plant and what it has observed of it, which
    observations are matched to), ``truth`` (the true plant's full cloud:
    the camera's leaf labels index its leaves) and ``sim_t`` (simulation
    seconds so far).
    """

    scenario: MissionScenario
    geo: MissionGeometry
    rec: MissionRecord
    world: SimWorld
    body: QuadrotorBody
    controller: GeometricController
    fly_params: FlyParams
    intrinsics: Intrinsics
    noise: NoiseModel | None
    rng: np.random.Generator
    planner: PlannerBelief
    truth: PlantCloud
    on_step: Callable[[MissionRecord], None] | None = None
    estimator: PoseEstimator | None = None
    """Where the vehicle thinks each capture was taken (``[state] estimate``); set by :func:`start_in_world`."""
    pipeline: FlownReconstruction | None = None
    """Frames to reconstruction (labels, registration, fusion); set by :func:`start_in_world`."""
    energy: EnergyAccount | None = None
    """The battery and the energy per phase (:mod:`~leafnbv.scenarios.mission.energy`)."""
    cost: np.ndarray | None = None
    """(M, M) the planner's travel costs, reserve margin included (metres, or watt-hours)."""
    home_cost: np.ndarray | None = None
    """(M,) what the way back from each candidate to s1 costs, in the budget's unit (metres routed, or the
    expected watt-hours), before the reserve margin."""
    landing_cost: float = 0.0
    """What the landing costs in the budget's unit (0 when the scenario does not charge it)."""
    own_leaves: np.ndarray | None = None
    """(L,) bool over ``truth``'s leaves: the ones this mission scans (a row's plant); None: all of them."""
    sim_t: float = 0.0
    _arrival: tuple = ()
    """``(log, planned, chord, flown)`` of the move that reached the view :meth:`observe` captures next."""

    def fly(self, legs, settle_after=None, phase: str = "tour") -> FlightLog:
        """Fly ``legs`` from the current state; the flight is recorded and charged (its energy to ``phase``)."""
        with self.rec.outcome.timings.part("flying"):
            log = fly(self.world, self.body, list(legs), self.controller, self.fly_params, t0=self.sim_t,
                      settle_after=settle_after)
        if self.energy is not None:
            self.energy.fly(log, phase)
        return self.flown(log, legs)

    def flown(self, log: FlightLog, legs) -> FlightLog:
        """Record flight ``log`` of ``legs`` and charge it."""
        self.rec.flight.add(log, float(sum(leg.planned_length for leg in legs)))
        if len(log.t):
            self.sim_t = float(log.t[-1])
        return log

    def capture(self, view: int, log: FlightLog, planned: float, chord: float, flown: float | None = None) -> Step:
        """Render at the pose reached, add what was seen to the reconstruction and the state; the step's record."""
        rec = self.rec
        with rec.outcome.timings.part("rendering"):
            cam, frame = self.take_frame(view)
        if self.own_leaves is not None:  # a row: the neighbours' leaves in the frame are not this plant's
            theirs = (frame.leaf >= 0) & ~self.own_leaves[np.maximum(frame.leaf, 0)]
            frame = dataclasses.replace(frame, leaf=np.where(theirs, -1, frame.leaf))
        with rec.outcome.timings.part("reconstruction"):  # placed with the state estimate, labelled, registered
            estimated = self.estimator.estimate(cam, rec.flight.flown_total)
            pts, ids = self.pipeline.add(view, frame, estimated, rec.flight.flown_total)
            leaf = self.pipeline.frames[-1].labels
        keep = leaf >= 0
        leaf_model = rec.seen.planner_cloud.leaf_index >= 0
        iou = _iou(self.planner.predicted[view], self.planner.camera_set(view), leaf_model)  # as chosen
        with rec.outcome.timings.part("planning"):  # an "observed" model is rebuilt and predicted again here
            new_points = self.planner.observe(pts, ids, rec.seen.sequence + [view])
        rec.seen.planner_cloud = self.planner.cloud
        rec.seen.planner_idx = np.flatnonzero(self.planner.state.observed)
        with rec.outcome.timings.part("metrics"):
            rec.seen.recon.add(pts[keep], leaf[keep])
            score = rec.seen.recon.f1()
            f1 = score.f1 if score is not None else None
        step = Step(
            step=len(rec.seen.steps), view=int(view), sim_time_s=self.sim_t, chord_m=chord, planned_m=planned,
            flown_m=log.flown_length if flown is None else flown, flown_total_m=rec.flight.flown_total,
            budget_used=rec.charged / rec.setup.budget,
            pose_error_m=float(np.linalg.norm(cam[:3, 3] - rec.setup.cands.views[view].position)),
            max_tracking_error_m=float(log.tracking_error.max()) if len(log.t) else 0.0,
            frame_points=int(len(pts)), new_model_points=new_points, coverage=self.planner.coverage, f1=f1,
            hpr_render_iou=iou, **_errors(self.pipeline.pose_errors()[-1]))
        rec.seen.steps.append(step)
        rec.seen.frames.append((view, frame))
        rec.seen.sequence.append(int(view))
        return step

    def take_frame(self, view: int):
        """``(cam_to_world, frame)``: the camera's pose (4, 4) RDF -> world and its depth frame, at the pose
        reached at ``view``."""
        cam = self.body.camera_pose()
        return cam, render(self.world, cam, self.intrinsics, self.noise, self.rng, timestamp=self.sim_t)

    # ------------------------------------------------ the tour loop's parts (planner.tour.TourParts)
    def timed(self, choose):
        """``choose`` timed into the record's planning seconds, and those seconds hovered (charged)."""
        def timed_choose(here, visited, budget_left):
            with self.rec.outcome.timings.part("planning"):
                view = choose(here, visited, budget_left)
            self.think()
            if view is not None and self.energy is not None and self.rec.setup.budget_unit == "Wh" and \
                    self.rec.charged + self.cost[here, view] + self.cost[view, self.geo.cands.start] \
                    + self.landing_reserve > self.rec.setup.budget:
                return None  # the thinking just charged left too little for the view chosen before it
            return view

        return timed_choose

    def think(self) -> None:
        """Charge the planning seconds not yet charged as hover (the vehicle holds while the planner works)."""
        if self.energy is not None:
            self.energy.think(self.rec.outcome.timings.planning - self.energy.think_wall_s, self.sim_t)

    def failsafe(self) -> bool:
        """True, and the mission's status, once the battery's failsafe has acted (its action is not "none")."""
        mon = self.energy.monitor if self.energy is not None else None
        if mon is None or not mon.level or mon.failsafe.action(mon.level) == "none":
            return False
        self.rec.outcome.end(MissionStatus.BATTERY_FAILSAFE,
                             f"battery {100 * mon.soc:.1f} % ({mon.volts:.2f} V) reached the {LEVEL_NAMES[mon.level]} "
                             f"failsafe at {mon.level_time:.1f} s: {mon.failsafe.action(mon.level)}, flying home to land")
        return True

    def arrived(self, log: FlightLog, planned: float, chord: float, flown: float | None = None) -> None:
        """Note how the vehicle reached the view :meth:`observe` captures next (the take-off reaches s1)."""
        self._arrival = (log, planned, chord, flown)

    def go(self, here: int, v: int) -> bool:
        """Fly the routed legs here -> ``v`` (the flight charges the budget what it flew); False, and the
        mission's status, when the flight failed."""
        rec, geo = self.rec, self.geo
        plan = geo.route([here, v])
        log = self.fly(plan.legs, settle_after={plan.stop_leg_end[-1]})
        if log.status != OK:
            rec.outcome.end(MissionStatus(log.status.value), f"flying to view {v}: {log.hit}")
            return False
        self.arrived(log, plan.planned_length, geo.chord(here, v))
        return True

    def observe(self, v: int) -> bool:
        """Capture at ``v`` (reached as :meth:`arrived` noted); False once the flight home from there no longer
        fits the budget (the mission's status says so)."""
        rec, start = self.rec, self.geo.cands.start
        self.capture(v, *self._arrival)
        self.think()  # an "observed" model is rebuilt in the capture's planning time
        if self.failsafe():
            pass
        elif v != start and rec.charged + self._home(v) + self.landing_reserve > rec.setup.budget:
            rec.outcome.end(MissionStatus.BUDGET_EXCEEDED, f"after view {v} the flight home no longer fits the budget")
        if self.on_step:
            self.on_step(rec)
        return rec.outcome.status == MissionStatus.RUNNING

    def _home(self, v: int) -> float:
        """What the way home from ``v`` to s1 is expected to cost: metres routed, or with an energy budget the
        expected watt-hours inflated by the reserve margin, as the chooser charges them (the energy a move draws
        is an estimate before it is flown; a routed length is not)."""
        return self.cost[v, self.geo.cands.start] if self.rec.setup.budget_unit == "Wh" else self.home_cost[v]

    @cached_property
    def landing_reserve(self) -> float:
        """:meth:`reserve`, planned once (the landing's route does not change)."""
        return self.reserve()

    def budget_left(self) -> float:
        """Metres not yet charged, less the landing's when the scenario charges it."""
        return self.rec.setup.budget - self.rec.charged - self.landing_reserve

    def transit(self, phase: str, plan) -> FlightLog:
        """Fly the take-off or the landing; recorded on its own (not the tour's)."""
        log = self.fly(plan.legs, settle_after={plan.stop_leg_end[-1]}, phase=phase)
        err = float(log.tracking_error.max()) if len(log.t) else 0.0
        done = Transit(phase, plan.planned_length, log.flown_length, self.sim_t, err, str(log.status))
        setattr(self.rec.flight, phase, done)
        return log

    def reserve(self) -> float:
        """What to keep for the landing when the scenario charges it (the budget's unit)."""
        return self.landing_cost if self.rec.setup.charge_transits else 0.0

    def fly_home(self) -> None:
        """Close the tour at s1 along a safe route, then land on the home pad; ends the mission's status."""
        rec, geo = self.rec, self.geo
        s1 = geo.cands.start
        if rec.seen.sequence[-1] != s1:
            back = geo.route([rec.seen.sequence[-1], s1])
            log = self.fly(back.legs, settle_after={back.stop_leg_end[-1]})
            if log.status != OK:
                rec.outcome.end(MissionStatus(log.status.value), f"flying back to s1: {log.hit}")
                return
        log = self.transit("landing", geo.landing())
        if log.status != OK:
            rec.outcome.end(MissionStatus(log.status.value), f"landing: {log.hit}")
        elif rec.outcome.status == MissionStatus.RUNNING:
            over = rec.charged - rec.setup.budget
            rec.outcome.status = MissionStatus.COMPLETED if over <= 1e-9 else MissionStatus.BUDGET_EXCEEDED
            if over > 1e-9:
                unit = "Wh" if rec.setup.budget_unit == "Wh" else "m"
                verb = "drew" if unit == "Wh" else "flew"
                rec.outcome.detail = f"the closed tour {verb} {over:.3f} {unit} over the budget"


def start_in_world(s: MissionScenario, cloud: PlantCloud, known: PlantCloud, geo: MissionGeometry,
                   rec: MissionRecord, routed: np.ndarray, landing_cost: float, world: SimWorld, body: QuadrotorBody,
                   energy: EnergyAccount | None, on_step=None, truth: PlantCloud | None = None,
                   own_leaves: np.ndarray | None = None, make_mission=None, reference=None):
    """The mission in a world already holding the scene: G, the planner's belief, the :class:`Mission` and its
    chooser; ``(mission, choose)``.  ``truth`` the world's labelled scene when it holds more than ``cloud`` (whose
    leaves ``own_leaves``, (L,) bool over ``truth``'s leaves, are the ones this mission scans).
    ``make_mission(s, geo, rec, world, intrinsics, planner, truth, on_step)`` builds the :class:`Mission` whose
    ``fly`` and ``take_frame`` move the vehicle and capture (the MAVLink companion's flies a vehicle over its
    link; ``body`` is then None); default: ``body`` flown by the geometric controller in ``world``.
    ``reference``: ``(G, leaves)`` as :func:`truth_reference` gives them for this scenario, plant and world,
    kept from an earlier mission (a flown environment's next episode on the same plant); None computes them."""
    model, cands = geo.model, geo.cands
    k = intrinsics_of(s)
    # the scene as each part becomes known (a failure on the way still reports what was)
    rec.scene = MissionScene(tuple(world.plant.leaf_meshes), cloud.crop_classes((OTHER, TABLE)), world.plant.ground_z)
    with rec.outcome.timings.part("visibility"):
        # G: the true leaves a fixed camera sees from the truth's cylinder, whatever the model and camera
        truth_model = model if s.planner.model == "truth" else planner_model_of(cloud, s.plant.voxel)
        renderer = WorldRenderer(world, k, truth_model.digest())
        reference_points, leaf_points = truth_reference(s, cloud, world) if reference is None else reference
        rec.scene = dataclasses.replace(rec.scene, reference_points=reference_points, leaf_points=leaf_points,
                                        truth_cloud=truth_model)
        planner = start_planner(s, known, model, cands.views, renderer, k)
    rec.seen.recon = GrowingReconstruction(reference_points, s.metrics.f1_tolerance, RECON_VOXEL)
    rec.scene = dataclasses.replace(rec.scene, predicted_sets=planner.predicted)
    cost = routed * (1.0 + s.planner.reserve_margin)
    policy = make_policy(s.planner.method, s.planner.window, s.planner.scoring)
    if make_mission is None:
        m = Mission(s, geo, rec, world, body, GeometricController(geo.vehicle, dt=world.params.timestep),
                    s.flight.fly_params(), k, s.camera.noise_model() if s.camera.noise else None,
                    np.random.default_rng(s.seed), planner, cloud if truth is None else truth, on_step)
    else:
        m = make_mission(s, geo, rec, world, k, planner, cloud if truth is None else truth, on_step)
    m.own_leaves = own_leaves
    m.estimator = PoseEstimator(s.state.model(), np.random.default_rng([s.seed, 2]), np.array(geo.pad.position, float))
    m.pipeline = rec.seen.pipeline = flown_reconstruction(s, model, cloud if truth is None else truth)
    m.energy = rec.outcome.energy = energy
    m.cost, m.home_cost, m.landing_cost = cost, routed[:, cands.start], landing_cost
    blocked = frozenset(rec.setup.unsafe_views)
    choose = choose_with(policy, lambda: planner.problem(cands, rec.setup.budget, cost), lambda: planner.state, blocked)
    return m, choose


def fly_tour(m: Mission, choose) -> None:
    """From s1 (reached, :meth:`Mission.arrived` noted): the tour loop, then home to s1 and the pad."""
    rec = m.rec
    run_tour(m.geo.cands.start, TourParts(m.timed(choose), m.go, m.observe, m.budget_left))
    if rec.outcome.status in (MissionStatus.RUNNING, MissionStatus.BUDGET_EXCEEDED, MissionStatus.BATTERY_FAILSAFE):
        m.fly_home()
    with rec.outcome.timings.part("reconstruction"):
        rec.seen.final = m.pipeline.cloud()
