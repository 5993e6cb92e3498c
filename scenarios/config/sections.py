"""Sections that several kinds of scenario share, under one name each.

``[plants]`` (a set of plants, for grids) and ``[plant]`` (one), ``[views]``
(the candidate cylinder, :class:`~leafnbv.planner.views.CylinderParams`),
``[visibility]`` (what the planner predicts each view sees), ``[metrics]``
and ``[run]``.  Offline runs, missions and closed-loop grids read the same
keys here; what differs lives in their own modules.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

from leafnbv.planner.hpr import PAPER_RADIUS
from leafnbv.planner.methods import Scoring
from leafnbv.processors import available_cpus
from leafnbv.scenarios.config.schema import Range, positive

Cultivar = Literal["A", "B"]
"""Generator presets: A like LAST-Straw plant A2 (Katrina), B like B1 (Zara)."""
Stage = Annotated[int, Range(ge=1, le=14, why="the dataset's 14 scan dates")]
Voxel = Annotated[float, Range(ge=0, le=0.05, why="metres; 0 keeps every point")]
Setting = Literal["pot", "table", "field"]
"""Where a generated plant stands: in a pot on a table (the dataset's), on a bare table, on the soil."""


@dataclass(frozen=True)
class PlantsSection:
    """A set of plants (offline and closed-loop grids): generated cultivars x stages, or every file of a folder."""

    cultivars: tuple[Cultivar, ...] = ("A", "B")
    """Generator presets to run ("A" like A2, "B" like B1)."""
    stages: tuple[Stage, ...] = tuple(range(1, 15))
    seed: Annotated[int, Range(ge=0)] = 0
    """Generator seed."""
    setting: Setting = "pot"
    """Where generated plants stand: "pot" (the dataset's), "table" or "field"."""
    voxel: Voxel = 0.0015
    """Downsampling voxel of the planner's model, metres (0 = none); 1.5 mm gives ~50-120 k points."""
    plants_dir: str = ""
    """If set, every .xyz/.ply in this folder instead of generated plants."""

    def __post_init__(self):
        if not self.plants_dir and not (self.cultivars and self.stages):
            raise ValueError("cultivars and stages must not be empty (or give plants_dir)")


@dataclass(frozen=True)
class PlantSection:
    """One plant: a file, or generated from (cultivar, stage, seed)."""

    file: str = ""
    """A plant file (.xyz/.ply); relative paths are tried from the working directory, then from the
    package root (the repository root in a checkout). Empty: generate one."""
    cultivar: Cultivar = "A"
    stage: Stage = 7
    seed: Annotated[int, Range(ge=0)] = 0
    """Generator seed (generated plants only)."""
    setting: Setting = "pot"
    """Where a generated plant stands: "pot" (the dataset's), "table" or "field"."""
    voxel: Voxel = 0.0015
    """Downsampling voxel of the planner's model, metres (0 = none)."""


ModelSource = Literal["truth", "prior", "observed"]
"""What the planner predicts from (:mod:`~leafnbv.scenarios.model_sources.model`): the current plant's ground truth
(the paper's assumption), a prior scan of the same plant, or the prior updated with what the mission observed."""

PRIOR_MATCH_RADIUS = 0.02
"""Metres.  Measured on generated plants (1.5 mm models, stages 3, 7 and 12 of both cultivars): a leaf point of
stage k lies a median 5-13 mm, at the 75th percentile 8-22 mm, from the same leaf one stage earlier."""


@dataclass(frozen=True)
class PlannerSettings:
    """What every ``[planner]`` section holds, whatever it plans for."""

    window: Annotated[int, Range(ge=1, le=6, why="the receding horizon scores up to M^w sequences")] = 3
    """Receding-horizon window w."""
    scoring: Scoring = "paper"
    """"paper" (each view against O_t) or "sequential"."""
    model: ModelSource = "truth"
    """The cloud the planner predicts visibility on and builds its candidate cylinder from: "truth" (the current
    plant, the paper's setting), "prior" (an earlier scan of the same plant, placed in the current scene's frame)
    or "observed" (the prior, with what the mission has reconstructed so far in place of the prior's leaves).
    The camera, the world and the F1 reference are always the true current plant's."""
    prior_file: str = ""
    """The prior as a plant file (any frame: it is registered with ICP unless prior_registration = "none").
    Empty: a generated plant's own earlier stage (same cultivar, seed and setting), or, for a plant file named
    like the dataset (A2_20220620_a.xyz), the file of the scan ``prior_age`` dates earlier beside it."""
    prior_age: Annotated[int, Range(ge=1, le=13, why="stages earlier; the dataset has 14 scan dates")] = 1
    """How many stages (scan dates) before the current plant the prior was taken; grids leave out the plants
    with no stage that early."""
    prior_registration: Literal["auto", "none", "icp"] = "auto"
    """Placing the prior in the current scene's frame: "none" (pre-aligned), "icp" (Open3D ICP onto the current
    scene; its residual is reported), "auto" (none for a generated plant's own stages, icp for files)."""
    prior_match_radius: Annotated[float, positive("metres", le=0.2)] = PRIOR_MATCH_RADIUS
    """An observed leaf point marks the prior's points of the same leaf (by instance id) within this as seen
    (prior) or replaces them (observed); points of a leaf the prior lacks match within camera.match_tolerance."""


@dataclass(frozen=True)
class VisibilitySection:
    """How the planner predicts what a candidate view sees."""

    model: Literal["hpr", "render"] = "hpr"
    """"hpr" (the paper's hidden point removal) or "render" (the simulated depth camera)."""
    radius: Annotated[float, positive("metres; the paper's is 50")] = PAPER_RADIUS
    """HPR radius, metres."""
    frustum: bool = False
    """Cull to the camera frustum before HPR (off in the paper)."""
    tolerance: Annotated[float, positive("metres", le=0.05)] = 0.004
    """Rendered visibility: depth agreement that still counts as seen, metres."""


@dataclass(frozen=True)
class MetricsSection:
    """How reconstructions are scored."""

    f1_tolerance: Annotated[float, positive("metres; the paper gives none", le=0.05)] = 0.002
    """Distance under which a point counts in F1, metres; F1 is also reported at 1, 2 and 5 mm."""
    surface: bool = False
    """Per-leaf Poisson surface metrics (HD, NC, RMS, area; slow: seconds per leaf)."""


@dataclass(frozen=True)
class RunSection:
    """How a grid is computed."""

    workers: Annotated[int, Range(ge=1)] = field(default_factory=lambda: min(2, available_cpus()))
    """Processes (default 2, at most the processors this machine has); runs of one plant stay on one worker."""

    def __post_init__(self):
        if self.workers > available_cpus():
            raise ValueError(f"workers = {self.workers}, but this machine has {available_cpus()} processors "
                             f"(use at most {available_cpus()}; a Dask cluster takes --scheduler)")


def check_model_source(planner, visibility, methods=()) -> None:
    """What a planner model source cannot be combined with (raises ``ValueError``)."""
    if planner.model == "observed" and visibility.model != "hpr":
        raise ValueError("[planner] model = \"observed\" is predicted again after every capture on a cloud that is "
                         "never meshed: it needs [visibility] model = \"hpr\"")
    if planner.model == "observed" and "oracle" in methods:
        raise ValueError("[planner] model = \"observed\" plans one view at a time on what it has seen; the oracle "
                         "plans the whole tour at once: drop \"oracle\" from methods (or use model = \"prior\")")
