"""A mission before its world: what the planner knows, the geometry, the record and the planner's costs
(:func:`prepare`), and the scenario's frame-to-reconstruction pipeline (:func:`flown_reconstruction`).

Both are used by the one mission loop (:mod:`~leafnbv.scenarios.mission.loop`) and by a row of plants
(:mod:`~leafnbv.scenarios.mission.row`), which prepares each plant before it flies them in one world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leafnbv.planner.views import budgets
from leafnbv.scenarios.config.mission import MissionScenario, energy_budget_wh
from leafnbv.scenarios.mission.energy import move_energy_wh, plan_energy_wh
from leafnbv.scenarios.mission.geometry import MissionGeometry, mission_geometry
from leafnbv.scenarios.mission.planning import planner_cloud
from leafnbv.scenarios.mission.reconstruction import FlownReconstruction
from leafnbv.scenarios.mission.record import MissionRecord, MissionSetup, Observations
from leafnbv.sim.plant.cloud import PlantCloud


def prepare(s: MissionScenario, cloud: PlantCloud, obstacle: PlantCloud | None = None,
            budget_wh: float | None = None, own_pad: bool = True):
    """Everything a mission needs before its world: ``(known, geo, rec, routed, takeoff_cost, landing_cost)``, the
    cloud the planner knows, the geometry, the record, and the planner's costs in the budget's unit (metres, or
    with an energy budget the watt-hours expected).  ``obstacle`` the true scene when it is more than ``cloud``
    (a row of plants); ``budget_wh`` an energy budget in place of the scenario's; ``own_pad`` False when the
    mission neither starts nor ends on its plant's pad (a row's plants: the costs of take-off and landing are 0)."""
    known, provenance = planner_cloud(s, cloud)  # the planner builds everything from what it knows
    real = cloud if obstacle is None else obstacle
    geo = mission_geometry(s, known, real if s.routing.obstacle == "truth" else None)
    model, cands = geo.model, geo.cands
    wh = energy_budget_wh(s.planner.budget) if budget_wh is None else budget_wh
    # the paper's cylinder puts some views where a real vehicle's body would be inside the foliage or the pot
    setup = MissionSetup(s, cloud.name, cands, budgets(cands.radius)[s.planner.budget] if wh is None else wh,
                         budget_unit="m" if wh is None else "Wh", charge_transits=s.pad.charge,
                         provenance=provenance, unsafe_views=geo.unsafe, s1_note=geo.s1_note)
    rec = MissionRecord(setup, Observations(model))
    hover_w = s.battery.model(geo.vehicle).hover_power
    if not own_pad:
        routed = geo.routed if wh is None else move_energy_wh(geo.routed, geo.vehicle, hover_w)
        landing_cost = takeoff_cost = 0.0
    elif wh is None:
        routed, landing_cost, takeoff_cost = geo.routed, geo.landing().planned_length, geo.takeoff().planned_length
    else:  # an energy budget: the planner's costs are the watt-hours it expects each move to draw
        routed = move_energy_wh(geo.routed, geo.vehicle, hover_w)
        landing_cost, takeoff_cost = plan_energy_wh(geo.landing(), hover_w), plan_energy_wh(geo.takeoff(), hover_w)
    return known, geo, rec, routed, takeoff_cost, landing_cost


@dataclass(frozen=True, eq=False)
class PreparedMission:
    """:func:`prepare`'s results but the record, and the F1 reference that
    :func:`~leafnbv.scenarios.mission.loop.start_in_world` rendered, for a scenario on one plant in one
    ``world``: kept, they set the next mission on that plant up without planning its geometry or rendering its
    reference again (a flown Gymnasium environment's next episode)."""

    known: PlantCloud
    geo: MissionGeometry
    setup: MissionSetup
    routed: np.ndarray
    """(M, M) the planner's costs between candidates, in the budget's unit."""
    takeoff_cost: float
    landing_cost: float
    reference: tuple[np.ndarray, np.ndarray]
    """``(G, leaves)`` (K, 3) and (L, 3) metres world, as :func:`~leafnbv.scenarios.mission.planning.truth_reference`
    gave them in ``world``."""
    world: object
    """The :class:`~leafnbv.sim.world.SimWorld` they were made in (the reference is what its camera saw)."""

    def unpacked(self):
        """``prepare``'s tuple, with a fresh record."""
        rec = MissionRecord(self.setup, Observations(self.geo.model))
        return self.known, self.geo, rec, self.routed, self.takeoff_cost, self.landing_cost


def flown_reconstruction(s: MissionScenario, model: PlantCloud, cloud: PlantCloud) -> FlownReconstruction:
    """The scenario's frame-to-reconstruction pipeline; ``model`` labels points under ``labels = "model"``."""
    r = s.reconstruction
    leaf = model.leaf_index >= 0
    # a surface sampled on voxel cells lies up to half a cell's diagonal from its nearest sample
    tolerance = max(r.label_tolerance, 0.5 * np.sqrt(3) * s.plant.voxel)
    return FlownReconstruction(r.method, r.labels, tolerance, r.registration, r.fusion_agreement, r.tsdf_voxel,
                               s.state.model(), s.camera.noise_model() if s.camera.noise else None,
                               model.points[leaf], model.leaf_keys[model.leaf_index[leaf]], cloud.leaf_keys)
