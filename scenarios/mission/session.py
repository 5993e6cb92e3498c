"""One closed-loop mission as a session: set up, take off, tour, land.

:func:`mission_session` sets a mission up on a plant (geometry, world, vehicle, the planner's belief) and takes
off to s1, yielding a :class:`MissionSession` while its world is open; :func:`run_mission` is that session
with the tour flown (:func:`~leafnbv.scenarios.mission.loop.fly_tour`, the one tour loop).  The flown
Gymnasium environment steps a session itself; ``leafnbv run``, the companion and the sweeps call
:func:`run_mission`.
"""

from __future__ import annotations

import time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from typing import Callable

import numpy as np

from leafnbv.flight.fly import OK
from leafnbv.scenarios.config.mission import MissionScenario
from leafnbv.scenarios.mission.affordable import check_first_view
from leafnbv.scenarios.mission.energy import EnergyAccount
from leafnbv.scenarios.mission.loop import Mission, fly_tour, start_in_world
from leafnbv.scenarios.mission.record import MissionRecord, MissionStatus
from leafnbv.scenarios.mission.setup import PreparedMission, prepare
from leafnbv.sim.plant.cloud import PlantCloud
from leafnbv.sim.quadrotor import QuadrotorBody
from leafnbv.sim.world import SimWorld


@dataclass(eq=False)
class MissionSession:
    """A mission ready to tour: the vehicle has taken off and hovers at s1 (``mission`` None when it could
    not: an unsafe s1 or a failed take-off, the record's status says which).  ``cost`` (M, M) is what the
    chooser charges, in the budget's unit (routed metres or expected watt-hours, inflated by
    ``reserve_margin``), ``blocked`` the views not flown to, ``choose`` the scenario's policy as the tour
    loop's chooser (None without a mission)."""

    rec: MissionRecord
    mission: Mission | None
    cost: np.ndarray
    blocked: frozenset[int]
    choose: Callable | None = None
    prepared: PreparedMission | None = None
    """The set-up to hand the next :func:`mission_session` on the same plant, scenario and world (None until
    the mission has its world)."""

    def problem(self):
        """The planner's problem now (its belief's model and predictions, the mission's budget and costs)."""
        return self.mission.planner.problem(self.rec.setup.cands, self.rec.setup.budget, self.cost)


@contextmanager
def mission_session(s: MissionScenario, cloud: PlantCloud, on_step=None, progress: bool = True, on_start=None,
                    make_mission=None, world: SimWorld | None = None, prepared: PreparedMission | None = None):
    """Set up one closed-loop mission on the full labelled ``cloud`` and take off: yields a
    :class:`MissionSession` while its world is open.  ``on_start(record)`` once the record exists (so a
    caller still has it if the mission is stopped), ``on_step(record)`` after every capture;
    ``make_mission`` as :func:`start_in_world` takes it (the battery is then the vehicle's, not modelled
    here: no energy account).  ``world``: a :class:`SimWorld` already holding ``cloud``'s plant (loaded by
    :meth:`SimWorld.load_plant`) to fly in instead of building one; the session takes its vehicle out of it
    again at the end and leaves it open.  ``prepared``: an earlier session's :attr:`MissionSession.prepared`
    for this same scenario, plant and ``world``, in place of planning the geometry and the F1 reference again."""
    t0 = time.perf_counter()
    if prepared is not None and (world is None or prepared.world is not world):
        raise ValueError("mission_session: a kept set-up belongs to the world it was made in; pass that world")
    known, geo, rec, routed, takeoff_cost, landing_cost = prepare(s, cloud) if prepared is None else prepared.unpacked()
    # with take-off and landing charged, s1 itself may not be affordable
    check_first_view(s, geo, rec.setup.budget, (takeoff_cost, landing_cost), rec.setup.budget_unit)
    rec.outcome.timings.geometry = time.perf_counter() - t0
    if on_start:
        on_start(rec)
    cost = routed * (1.0 + s.planner.reserve_margin)
    blocked = frozenset(rec.setup.unsafe_views)
    if geo.cands.start in rec.setup.unsafe_views:
        rec.outcome.end(MissionStatus.UNSAFE_START, geo.s1_note)
        rec.outcome.timings.setup = time.perf_counter() - t0
        yield MissionSession(rec, None, cost, blocked)
        return
    if world is not None and (world.plant is None or world.vehicle_uid is not None):
        raise ValueError("mission_session: a given world must hold the plant and no vehicle")
    with (nullcontext(world) if world is not None else SimWorld()) as world, _vehicle_removed(world):
        if world.plant is None:
            with rec.outcome.timings.part("world"):
                world.load_plant(cloud, progress=progress)
        body = energy = None
        if make_mission is None:
            pad = geo.pad  # landed on the home pad beside the plant
            body = QuadrotorBody(world, geo.vehicle, pad.position, pad.yaw, wind=s.flight.wind(),
                                 rng=np.random.default_rng([s.seed, 1]))
            body.set_gimbal(pad.pitch)  # level on the pad; the take-off turns it to s1's pitch
            energy = EnergyAccount(s.battery.monitor(geo.vehicle), s.battery.think_factor)
        m, choose = start_in_world(s, cloud, known, geo, rec, routed, landing_cost, world, body, energy, on_step,
                                   make_mission=make_mission,
                                   reference=None if prepared is None else prepared.reference)
        kept = prepared or PreparedMission(known, geo, rec.setup, routed, takeoff_cost, landing_cost,
                                           (rec.scene.reference_points, rec.scene.leaf_points), world)
        rec.outcome.timings.setup = time.perf_counter() - t0
        log = m.transit("takeoff", geo.takeoff())  # settles at s1
        if log.status != OK:
            rec.outcome.end(MissionStatus(log.status.value), f"taking off: {log.hit}")
            yield MissionSession(rec, None, cost, blocked, prepared=kept)
            return
        m.arrived(log, 0.0, 0.0, flown=0.0)  # the take-off is reported on its own
        yield MissionSession(rec, m, cost, blocked, choose, prepared=kept)


@contextmanager
def _vehicle_removed(world: SimWorld):
    """Takes the vehicle added inside the block out of ``world`` again (a reused world starts empty)."""
    try:
        yield
    finally:
        if world.client is not None and world.vehicle_uid is not None:
            world.pb.removeBody(world.vehicle_uid, physicsClientId=world.client)
            world.vehicle_uid = None


def run_mission(s: MissionScenario, cloud: PlantCloud, on_step=None, progress: bool = True,
                on_start=None, make_mission=None, world: SimWorld | None = None) -> MissionRecord:
    """Fly one closed-loop mission on the full labelled ``cloud``; ``on_start(record)`` once the record exists
    (so a caller still has it if the mission is stopped), ``on_step(record)`` after every capture;
    ``make_mission`` and ``world`` (a world already holding ``cloud``'s plant, left open, its vehicle taken
    out again) as :func:`mission_session` takes them."""
    with mission_session(s, cloud, on_step, progress, on_start, make_mission, world=world) as session:
        if session.mission is not None:
            fly_tour(session.mission, session.choose)
    return session.rec
