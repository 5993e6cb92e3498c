"""A mission's tour planned before take-off: the scenario's planner run offline on the mission geometry.

What the MAVLink scan uploads (:mod:`~leafnbv.scenarios.mavlink.scan`): the
same candidates, vehicle, routed costs and model source as the closed loop
(``planner.model``: the geometry comes from what the planner knows, as in
:func:`~leafnbv.scenarios.mission.session.run_mission`), the same visibility
model (``visibility.model``: HPR, or rendering), and the same tour loop
(:mod:`leafnbv.planner.tour`), charged with routed lengths instead of flown
ones.  With ``truth`` or ``prior`` each view observes what the planner
predicts there; with ``observed`` it observes what that visibility model
finds of the true plant from there (the offline grid's rule), and the
prior's model is rebuilt with it.
"""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass

from leafnbv.planner.methods import make_policy
from leafnbv.planner.policies import plan
from leafnbv.planner.views import budgets
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.mission.geometry import MissionGeometry, mission_geometry
from leafnbv.scenarios.mission.planning import planner_cloud, predictor, start_planner
from leafnbv.scenarios.model_sources.model import PlannerProvenance, leaf_ids
from leafnbv.scenarios.offline.planning import plan_on_belief
from leafnbv.sim.plant.cloud import PlantCloud, planner_model_of


@dataclass(frozen=True, eq=False)
class PreplannedTour:
    """``sequence`` the views in visiting order, s1 first (the return to s1 implied), planned on ``geo``;
    ``planned_on`` what the planner planned on (as a mission's summary reports it)."""

    geo: MissionGeometry
    sequence: tuple[int, ...]
    planned_on: PlannerProvenance


def planning_budget(s: MissionScenario, geo: MissionGeometry):
    """``(budget, costs)``: a length budget's metres and the routed metres, or an energy budget's watt-hours and
    the watt-hours expected per move (:mod:`~leafnbv.scenarios.mission.energy`; planned offline, no thinking
    is charged: the whole tour is chosen before take-off)."""
    from leafnbv.scenarios.config.mission import energy_budget_wh
    from leafnbv.scenarios.mission.energy import move_energy_wh

    wh = energy_budget_wh(s.planner.budget)
    if wh is None:
        return budgets(geo.cands.radius)[s.planner.budget], geo.routed
    return wh, move_energy_wh(geo.routed, geo.vehicle, s.battery.model(geo.vehicle).hover_power)


def preplan_tour(s: MissionScenario, cloud: PlantCloud) -> PreplannedTour:
    """The closed tour scenario ``s`` plans on routed costs for the plant whose full labelled cloud is ``cloud``
    (metres, world), skipping the views the vehicle's body cannot reach."""
    known, info = planner_cloud(s, cloud)
    geo = mission_geometry(s, known, cloud if s.routing.obstacle == "truth" else None)
    model, cands = geo.model, geo.cands
    budget, costs = planning_budget(s, geo)
    policy = make_policy(s.planner.method, s.planner.window, s.planner.scoring)
    blocked = frozenset(geo.unsafe)
    k = s.camera.intrinsics()
    truth_model = model if s.planner.model == "truth" else planner_model_of(cloud, s.plant.voxel)
    with ExitStack() as stack:
        renderer = None
        if s.visibility.model == "render" and s.planner.model != "prior":  # the true scene's camera is needed
            from leafnbv.sim.renderer import WorldRenderer
            from leafnbv.sim.world import SimWorld

            world = stack.enter_context(SimWorld())
            world.load_plant(cloud, progress=False)
            renderer = WorldRenderer(world, k, truth_model.digest())
        belief = start_planner(s, known, model, cands.views, renderer, k)
        if s.planner.model != "observed":
            sequence = plan(belief.problem(cands, budget, costs), policy, blocked=blocked).sequence
        else:
            seen = predictor(s, renderer, k)(truth_model, cands.views)
            ids = leaf_ids(truth_model)
            sequence, _ = plan_on_belief(belief, cands, budget, costs, policy,
                                         lambda v: (truth_model.points[seen[v]], ids[seen[v]]), blocked)
    return PreplannedTour(geo, tuple(sequence), info)
