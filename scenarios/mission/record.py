"""What a mission produces: its status, one :class:`Step` per capture, the record the loop fills in.

The record is the loop's working memory and the only thing the outputs
(:mod:`~leafnbv.scenarios.mission.outputs`) and the recording
(:mod:`~leafnbv.scenarios.viz.mission_rrd`) read.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from leafnbv.sim.plant.cloud import PlantCloud


class MissionStatus(str, Enum):
    """How a mission ended (``RUNNING`` while it flies).  The flight's own failures keep their names."""

    RUNNING = "RUNNING"
    COMPLETED = "COMPLETED"
    BUDGET_EXCEEDED = "BUDGET_EXCEEDED"
    UNSAFE_START = "UNSAFE_START"
    COLLISION = "COLLISION"
    DIVERGED = "DIVERGED"
    TIMEOUT = "TIMEOUT"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Step:
    """One capture of a mission (a row of ``steps.csv``); lengths in metres, times in seconds."""

    step: int
    view: int
    """Candidate index captured."""
    sim_time_s: float
    chord_m: float
    """Straight line from the previous view's camera position (0 at s1)."""
    planned_m: float
    """Ruckig reference length of the legs that led here."""
    flown_m: float
    """Length the body flew on those legs."""
    flown_total_m: float
    budget_used: float
    """Fraction of the budget flown so far."""
    pose_error_m: float
    """Camera position reached against the candidate's."""
    max_tracking_error_m: float
    frame_points: int
    """Valid depth pixels of the capture."""
    new_model_points: int
    """Model leaf points the capture observed for the first time."""
    coverage: float
    """Fraction of the model's leaf points observed so far."""
    f1: float | None
    """F1 of the reconstruction so far against G (None without a reference)."""
    hpr_render_iou: float
    """IoU of the planner's predicted leaf points and the camera's at this view."""


@dataclass
class Timings:
    """Wall seconds per part of the mission; :meth:`part` times a block into one of them."""

    setup: float = 0.0
    planning: float = 0.0
    flying: float = 0.0
    rendering: float = 0.0
    metrics: float = 0.0
    logging: float = 0.0

    @contextmanager
    def part(self, name: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            setattr(self, name, getattr(self, name) + time.perf_counter() - t)


@dataclass
class MissionRecord:
    """What a mission produced, filled in as it runs."""

    scenario: object
    """The :class:`~leafnbv.scenarios.config.mission.MissionScenario`."""
    plant_name: str
    model: PlantCloud
    """The planner's model cloud (the truth's, the prior's, or the prior with observations in place)."""
    cands: object
    """The :class:`~leafnbv.planner.views.CandidateSet`."""
    budget: float
    """Metres."""
    status: MissionStatus = MissionStatus.RUNNING
    detail: str = ""
    steps: list[Step] = field(default_factory=list)
    recon: PlantCloud | None = None
    """Observed leaf points so far (class 1, instance = dense leaf index), merged on 1 mm voxels."""
    flown_path: list = field(default_factory=list)
    """Per flight, (K, 3) metres world of the body."""
    reference_path: list = field(default_factory=list)
    """Per flight, (K, 3) metres world of the reference."""
    frames: list = field(default_factory=list)
    """(view, DepthFrame) per capture."""
    flight_logs: list = field(default_factory=list)
    reference_points: np.ndarray | None = None
    """(G, 3) metres world: the leaf model points the noise-free camera sees from some candidate."""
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
    """Views captured, in order (s1 first)."""
    surface: dict | None = None
    unsafe_views: tuple = ()
    """Candidates excluded because the vehicle's body would touch the plant there."""
    planner_model: dict = field(default_factory=lambda: {"model": "truth"})
    """What the planner planned on (:mod:`~leafnbv.scenarios.planning_model`): ``model``, and for a prior its
    name, source, age in stages and registration (ICP fitness and residual)."""
    truth_model: PlantCloud | None = None
    """The true plant's model cloud (``model`` is the planner's, which is another cloud unless it plans on the
    truth); surface metrics score the reconstruction against it."""

    @property
    def reconstruction(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, 3) metres world observed points and their (K,) leaf labels (-1 other surfaces)."""
        if self.recon is None:
            return np.zeros((0, 3)), np.zeros(0, np.int32)
        return self.recon.points, self.recon.instance_ids

    @property
    def flown_tour(self) -> float:
        """Metres flown on the closed tour (what the budget limits)."""
        return self.flown_total - self.landing_flown
