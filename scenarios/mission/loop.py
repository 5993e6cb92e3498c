"""The closed loop: the planner chooses, the quadrotor flies, the camera sees, the budget pays what was flown.

1. At the current state the policy chooses the next view among those whose
   routed travel there and home, inflated by ``reserve_margin``, fits what is
   left of the budget; candidates are predicted with HPR or rendering.
2. Collision-safe Ruckig legs are planned and flown in pybullet.
3. At the pose actually reached the depth camera renders a frame (noise on).
4. Its points, labelled per leaf by segmentation, are the observation: they
   go into the reconstruction as they are, and, matched to the model cloud
   (KD-tree within a tolerance), update the planner's state.
5. The flown length is charged.  When nothing is affordable the vehicle flies
   home to s1 and descends to land.  A collision or other flight failure ends
   the mission with its status, keeping what was observed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from leafnbv.flight.control import GeometricController
from leafnbv.flight.fly import OK, FlyParams, fly
from leafnbv.flight.trajectory import Waypoint, plan_leg
from leafnbv.planner.gains import CentroidGain, CountGain
from leafnbv.planner.policies import Greedy, PlanningProblem, RecedingHorizon
from leafnbv.planner.views import budgets
from leafnbv.planner.visibility import HPRVisibility, RenderedVisibility
from leafnbv.scenarios.cli.fly_route import limits_of, plan_views
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.mission.geometry import mission_geometry
from leafnbv.sim.renderer import WorldRenderer
from leafnbv.sim.camera import Intrinsics, NoiseModel, render
from leafnbv.sim.plant.cloud import PLANT_CLASSES, TABLE, PlantCloud
from leafnbv.sim.quadrotor import QuadrotorBody, WindParams
from leafnbv.sim.world import SimWorld

BUDGET_EXCEEDED, COMPLETED, UNSAFE_START = "BUDGET_EXCEEDED", "COMPLETED", "UNSAFE_START"
RECON_VOXEL = 0.001
"""Metres: every frame's points are merged into the reconstruction on this grid (a frame holds
~50 k points and frames overlap; the merged cloud keeps the scan's 1 mm density)."""


@dataclass
class Timings:
    """Wall seconds per part of the mission."""

    planning: float = 0.0
    flying: float = 0.0
    rendering: float = 0.0
    metrics: float = 0.0
    logging: float = 0.0
    setup: float = 0.0


@dataclass
class MissionRecord:
    """What a mission produced, filled in as it runs (the loop's working record, written out by mission_outputs)."""

    scenario: MissionScenario
    plant_name: str
    model: PlantCloud
    cands: object
    budget: float
    status: str = "RUNNING"
    detail: str = ""
    steps: list = field(default_factory=list)
    recon: PlantCloud | None = None
    """Observed leaf points so far (class 1, instance = dense leaf index), merged on RECON_VOXEL voxels."""
    flown_path: list = field(default_factory=list)
    reference_path: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    flight_logs: list = field(default_factory=list)
    reference_points: np.ndarray | None = None
    timings: Timings = field(default_factory=Timings)
    flown_total: float = 0.0
    """Metres flown so far (everything, landing included once it happened)."""
    planned_total: float = 0.0
    """Metres of Ruckig reference planned so far."""
    landing_flown: float = 0.0
    """Metres flown by the final descent (not part of the closed tour the budget limits)."""
    predicted_sets: tuple = ()
    """Per candidate, the model points the planner's visibility model predicts (K_v,) int64."""
    rendered_sets: tuple = ()
    """Per candidate, the model points the noise-free camera sees there (defines G)."""
    model_observed: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Model point indices matched by observations so far."""
    leaf_meshes: tuple = ()
    sequence: list = field(default_factory=list)
    surface: dict | None = None
    unsafe_views: tuple = ()
    """Candidates excluded because the vehicle's body would touch the plant there."""

    @property
    def reconstruction(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, 3) metres world observed points and their (K,) leaf labels (-1 other surfaces)."""
        if self.recon is None:
            return np.zeros((0, 3)), np.zeros(0, np.int32)
        return self.recon.points, self.recon.instance_ids


def make_policy(s: MissionScenario):
    p = s.planner
    if p.method == "attention":
        return Greedy(CountGain(), name="attention")
    if p.method == "cig":
        return Greedy(CentroidGain(), name="cig")
    return RecedingHorizon(CentroidGain(), window=p.window, scoring=p.scoring, name="rh-cig")


def intrinsics_of(s: MissionScenario) -> Intrinsics:
    c = s.camera
    return Intrinsics.from_fov(c.width, c.height, c.hfov_deg, c.vfov_deg, c.near, c.far)


def observe(frame, tree: cKDTree, tolerance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Back-project a frame: world points (K, 3), their leaf labels (K,), and the model indices they match."""
    pts, leaf = frame.points_world()
    if len(pts) == 0:
        return pts, leaf, np.zeros(0, np.int64)
    d, idx = tree.query(pts, k=1, distance_upper_bound=tolerance)
    return pts, leaf, np.unique(idx[np.isfinite(d)]).astype(np.int64)


def run_mission(s: MissionScenario, cloud: PlantCloud, on_step=None, progress: bool = True) -> MissionRecord:
    """Fly one closed-loop mission; ``on_step(record)`` is called after every step (partial outputs)."""
    t0 = time.perf_counter()
    geo = mission_geometry(s, cloud)
    model, cands, vehicle, obstacle, rparams = geo.model, geo.cands, geo.vehicle, geo.obstacle, geo.routing
    wps, routed = list(geo.waypoints), geo.routed
    leaf_mask = model.leaf_index >= 0
    budget = budgets(cands.radius)[s.planner.budget]
    rec = MissionRecord(s, cloud.name, model, cands, budget)
    cost = routed * (1.0 + s.planner.reserve_margin)
    # the paper's cylinder puts some views where a real vehicle's body would be inside the foliage
    body_clear = obstacle.tree.query(np.array([w.position for w in wps]), k=1)[0]
    rec.unsafe_views = tuple(int(i) for i in np.flatnonzero(body_clear < s.routing.view_clearance))
    blocked = frozenset(rec.unsafe_views)
    k = intrinsics_of(s)
    rng = np.random.default_rng(s.seed)
    noise = NoiseModel(sigma_per_m2=s.camera.sigma_per_m2) if s.camera.noise else None
    tree = cKDTree(model.points)
    with SimWorld() as world:
        world.load_plant(cloud.crop_classes(PLANT_CLASSES + (TABLE,)), progress=progress)
        rec.leaf_meshes = world.plant.leaf_meshes
        key = model.digest()
        clean = WorldRenderer(world, k, key)
        if s.planner.predict == "render":
            predictor = RenderedVisibility(model.points, clean, s.camera.match_tolerance, plant_key=key)
        else:
            predictor = HPRVisibility(model.points, s.planner.hpr_radius, plant_key=key)
        predicted = tuple(predictor.visible(v) for v in cands.views)
        # G: the leaf model points the camera could see from some candidate (noise-free)
        rendered = predicted if s.planner.predict == "render" else tuple(
            RenderedVisibility(model.points, clean, s.camera.match_tolerance, plant_key=key).visible(v) for v in cands.views)
        seen = np.zeros(len(model), bool)
        for r in rendered:
            seen[r] = True
        rec.reference_points = model.points[seen & leaf_mask]
        rec.rendered_sets, rec.predicted_sets = rendered, predicted
        problem = PlanningProblem(model.points, model.leaf_index, cands, predicted, budget, dist=cost)
        policy = make_policy(s)
        wind = WindParams(sigma=s.vehicle.wind_sigma)
        start = wps[cands.start]
        body = QuadrotorBody(world, vehicle, start.position, start.yaw, wind=wind, rng=np.random.default_rng([s.seed, 1]))
        body.set_gimbal(start.pitch)
        ctl = GeometricController(vehicle)
        fparams = FlyParams()
        rec.timings.setup = time.perf_counter() - t0
        state = problem.initial_state()
        sim_t = 0.0
        if cands.start in blocked:
            rec.status = UNSAFE_START
            rec.detail = f"the start view s1 = {cands.start} is {body_clear[cands.start]:.3f} m from the plant"
            return rec
        # settle at s1 and capture there
        log = fly(world, body, [plan_leg(start, start, limits_of(vehicle))], ctl, fparams)
        sim_t = _after_flight(rec, log, sim_t)
        state = _capture(rec, world, body, k, noise, rng, tree, state, cands.start, sim_t, 0.0, 0.0, None, log)
        if on_step:
            on_step(rec)
        seq = [cands.start]
        while rec.status == "RUNNING":
            t = time.perf_counter()
            left = budget - rec.flown_total
            v = policy.next_view(problem, state, seq[-1], frozenset(seq) | blocked, left)
            rec.timings.planning += time.perf_counter() - t
            if v is None:
                break
            plan = plan_views(cands, [seq[-1], v], obstacle, vehicle, rparams)
            t = time.perf_counter()
            log = fly(world, body, list(plan.legs), ctl, fparams, t0=sim_t, settle_after={plan.view_leg_end[-1]})
            rec.timings.flying += time.perf_counter() - t
            sim_t = _after_flight(rec, log, sim_t)
            planned = float(sum(leg.planned_length for leg in plan.legs))
            rec.planned_total += planned
            if log.status != OK:
                rec.status, rec.detail = log.status, f"flying to view {v}: {log.hit}"
                break
            seq.append(int(v))
            state = _capture(rec, world, body, k, noise, rng, tree, state, int(v), sim_t, planned, log.flown_length,
                             plan.chord_lengths[0], log)
            if rec.flown_total + routed[v, cands.start] > budget:
                rec.status, rec.detail = BUDGET_EXCEEDED, f"after view {v} the flight home no longer fits the budget"
            if on_step:
                on_step(rec)
        if rec.status in ("RUNNING", BUDGET_EXCEEDED):
            _fly_home(rec, world, body, ctl, fparams, cands, seq, obstacle, vehicle, rparams, sim_t, wps, budget)
    rec.sequence = seq
    return rec


def _after_flight(rec: MissionRecord, log, sim_t: float) -> float:
    rec.flight_logs.append(log)
    rec.flown_path.append(log.position)
    rec.reference_path.append(log.reference)
    rec.flown_total += log.flown_length
    return float(log.t[-1]) if len(log.t) else sim_t


def _capture(rec, world, body, k, noise, rng, tree, state, view, sim_t, planned, flown, chord, log):
    t = time.perf_counter()
    cam = body.camera_pose()
    frame = render(world, cam, k, noise, rng, timestamp=sim_t)
    rec.timings.rendering += time.perf_counter() - t
    pts, leaf, idx = observe(frame, tree, rec.scenario.camera.match_tolerance)
    keep = leaf >= 0
    new = PlantCloud(pts[keep], np.tile([40, 170, 60], (int(keep.sum()), 1)), np.full(int(keep.sum()), 1), leaf[keep])
    if rec.recon is not None:
        new = PlantCloud(np.vstack([rec.recon.points, new.points]), np.vstack([rec.recon.rgb, new.rgb]),
                         np.r_[rec.recon.class_ids, new.class_ids], np.r_[rec.recon.instance_ids, new.instance_ids])
    rec.recon = new.voxel_downsample(RECON_VOXEL) if len(new) else new
    new_state = state.add(idx)
    rec.model_observed = np.flatnonzero(new_state.observed)
    t = time.perf_counter()
    from leafnbv.scenarios.evaluation.metrics import f1_score

    recon = rec.recon.points
    f1 = f1_score(recon, rec.reference_points, rec.scenario.metrics.f1_tolerance) if len(rec.reference_points) else None
    rec.timings.metrics += time.perf_counter() - t
    leaf_model = rec.model.leaf_index >= 0
    rec.steps.append({
        "step": len(rec.steps), "view": int(view), "sim_time_s": sim_t,
        "chord_m": chord or 0.0, "planned_m": planned, "flown_m": flown,
        "flown_total_m": rec.flown_total, "budget_used": rec.flown_total / rec.budget,
        "pose_error_m": float(np.linalg.norm(cam[:3, 3] - rec.cands.views[view].position)),
        "max_tracking_error_m": float(log.tracking_error.max()) if len(log.t) else 0.0,
        "frame_points": int(len(pts)), "new_model_points": int(np.sum(~state.observed[idx] & leaf_model[idx])),
        "coverage": float(np.sum(new_state.observed & leaf_model) / max(1, leaf_model.sum())),
        "f1": f1.f1 if f1 else None,
        "hpr_render_iou": _iou(rec.predicted_sets[view], rec.rendered_sets[view], leaf_model),
    })
    rec.frames.append((view, frame))
    return new_state


def _iou(a, b, mask) -> float:
    sa, sb = set(a[mask[a]].tolist()), set(b[mask[b]].tolist())
    return len(sa & sb) / len(sa | sb) if sa | sb else 1.0


def _fly_home(rec, world, body, ctl, fparams, cands, seq, obstacle, vehicle, rparams, sim_t, wps, budget):
    legs = []
    if seq[-1] != cands.start:
        legs.extend(plan_views(cands, [seq[-1], cands.start], obstacle, vehicle, rparams).legs)
    home = wps[cands.start]
    ground = world.plant.ground_z if world.plant is not None else 0.0
    land = Waypoint(np.array([home.position[0], home.position[1], ground + 0.05]), home.yaw, 0.0)
    legs.append(plan_leg(home, land, limits_of(vehicle)))
    t = time.perf_counter()
    log = fly(world, body, legs, ctl, fparams, t0=sim_t, settle_after={len(legs) - 1})
    rec.timings.flying += time.perf_counter() - t
    rec.landing_flown = log.legs[-1].flown_length if log.legs else 0.0
    _after_flight(rec, log, sim_t)
    rec.planned_total += float(sum(leg.planned_length for leg in legs))
    if log.status != OK:
        rec.status, rec.detail = log.status, f"flying home: {log.hit}"
    elif rec.status == "RUNNING":
        over = rec.flown_total - rec.landing_flown - budget
        rec.status = COMPLETED if over <= 1e-9 else BUDGET_EXCEEDED
        if over > 1e-9:
            rec.detail = f"the closed tour flew {over:.3f} m over the budget"
