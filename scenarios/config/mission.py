"""Closed-loop schemas: one mission (``kind = "mission"``) and a grid of them (``kind = "closed_loop_grid"``).

A mission flies one plant at one budget with one method.  A closed-loop
grid is the same sections with ``[plants]`` (a set of plants, as offline)
in place of ``[plant]``, ``budgets`` and ``methods`` lists in ``[planner]``,
and ``[run]``; :meth:`ClosedLoopGrid.missions` expands it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Annotated

from leafnbv.planner.methods import POLICY_METHODS, PolicyMethod
from leafnbv.planner.views import BUDGET_NAMES, CylinderParams
from leafnbv.scenarios.config.offline import parse_offline
from leafnbv.scenarios.config.paths import resolve_scenario_path
from leafnbv.scenarios.config.plants import plant_specs
from leafnbv.scenarios.config.flown_sections import (
    BatterySection, CameraSection, FlightSection, MavlinkSection, OutputSection, PadSection, ReconstructionSection,
    RoutingSection, SceneSection, StateSection, VehicleSection,
)
from leafnbv.scenarios.config.schema import ConfigError, Range, apply_overrides, parse_scenario, read_toml, scenario_kind
from leafnbv.scenarios.config.sections import (MetricsSection, PlannerSettings, PlantSection, PlantsSection,
                                               RunSection, VisibilitySection, check_model_source)
from leafnbv.scenarios.model_sources.model import has_prior


@dataclass(frozen=True)
class FlownPlannerSettings(PlannerSettings):
    reserve_margin: Annotated[float, Range(ge=0, le=2)] = 0.15
    """Travel costs (routed lengths) are inflated by this fraction when checking that
    the flight home stays affordable; the flown length is what is charged."""


ENERGY_PREFIX = "energy:"
MAX_ENERGY_WH = 1000.0
"""Largest energy budget accepted, Wh: a multirotor that scans plants carries well under 1 kWh."""


def energy_budget_wh(name: str) -> float | None:
    """Watt-hours of an ``"energy:WH"`` budget, None for a length budget (B1, B2, B3); ValueError otherwise."""
    if name in BUDGET_NAMES:
        return None
    if not name.startswith(ENERGY_PREFIX):
        raise ValueError(f"budget {name!r}: use one of {', '.join(BUDGET_NAMES)} (a length) or "
                         f"'energy:WH' (watt-hours, e.g. 'energy:2.5')")
    try:
        wh = float(name[len(ENERGY_PREFIX):])
    except ValueError:
        raise ValueError(f"budget {name!r}: the energy after 'energy:' must be a number of watt-hours") from None
    if not 0 < wh <= MAX_ENERGY_WH:
        raise ValueError(f"budget {name!r}: the energy must be > 0 and <= {MAX_ENERGY_WH:g} Wh")
    return wh


@dataclass(frozen=True)
class MissionPlannerSection(FlownPlannerSettings):
    method: PolicyMethod = "rh-cig"
    """"attention" (greedy count), "cig" (greedy CIG) or "rh-cig"."""
    budget: str = "B2"
    """A length (B1, B2, B3: the paper's budgets of the cylinder's radius) or an energy, "energy:WH" watt-hours
    of the battery (the flights' drawn energy and the planning time, charged as hover, pay it)."""

    def __post_init__(self):
        energy_budget_wh(self.budget)


@dataclass(frozen=True)
class GridPlannerSection(FlownPlannerSettings):
    budgets: tuple[str, ...] = BUDGET_NAMES
    """Lengths (B1, B2, B3) or energies ("energy:WH"), as a mission's ``budget``."""
    methods: tuple[PolicyMethod, ...] = POLICY_METHODS

    def __post_init__(self):
        if not self.budgets or not self.methods:
            raise ValueError("budgets and methods must not be empty")
        for b in self.budgets:
            energy_budget_wh(b)


def check_vehicle(v: VehicleSection) -> None:
    """The preset exists and its limits are ones it can fly (the error names the ``[vehicle]`` key)."""
    from leafnbv.flight.limits import VehicleLimitError, check_limits
    from leafnbv.sim.vehicles import PRESETS

    if v.preset not in PRESETS:
        raise ValueError(f"[vehicle] preset: unknown vehicle {v.preset!r} (use {', '.join(sorted(PRESETS))})")
    try:
        check_limits(v.params())
    except VehicleLimitError as exc:
        raise ValueError(f"[vehicle] {exc}") from None


def check_flyable_views(views: CylinderParams, v: VehicleSection) -> None:
    """The lowest views leave the vehicle's body and camera off the ground (the error names both keys)."""
    p = v.params()
    need = float(p.collision_half_extent[2]) + float(p.camera_offset[2])  # box bottom below the camera, level
    if views.min_altitude < need:
        raise ValueError(f"[views] min_altitude = {views.min_altitude} m puts the {v.preset}'s body into the ground "
                         f"(its collision box reaches {need:.3f} m below its camera): raise it or change [vehicle] preset")


def check_energy_budget(budget: str, b: BatterySection, v: VehicleSection) -> None:
    """An energy budget fits in the battery's charge above the low failsafe (the error names both sections)."""
    wh = energy_budget_wh(budget)
    if wh is None:
        return
    m = b.model(v.params())
    usable = m.battery.energy_wh * max(b.initial_soc - b.low_soc, 0.0)
    if wh > usable:
        raise ValueError(f"[planner] budget = {budget!r}: the {v.preset}'s battery holds about {usable:.2f} Wh between "
                         f"[battery] initial_soc = {b.initial_soc:g} and low_soc = {b.low_soc:g} "
                         f"({m.battery.energy_wh:.2f} Wh full): use a smaller energy or a larger capacity_mah")


FLOWN_STANDOFF = 0.10
"""Metres added to the paper's cylinder radius for flown missions (``[views] standoff``'s default there).
A body flying the views needs room the paper's point camera did not: the Hummingbird's collision box with
its camera arm (0.03 m past the rotor disc) and the margin for its tilt at full acceleration.  At the
paper's radius 23 of 24 views of the stage-5 plant A are closer than that; at 0.10 m every view of the
bundled and test plants is reachable and routable (measured with scenarios/mission/geometry.py).  The
offline presets keep the paper's 0."""


def _flown_views() -> CylinderParams:
    return CylinderParams(standoff=FLOWN_STANDOFF)


@dataclass(frozen=True)
class MissionScenario:
    seed: Annotated[int, Range(ge=0)] = 0
    """Seeds sensor noise and wind."""
    plant: PlantSection = field(default_factory=PlantSection)
    planner: MissionPlannerSection = field(default_factory=MissionPlannerSection)
    views: CylinderParams = field(default_factory=_flown_views)
    visibility: VisibilitySection = field(default_factory=VisibilitySection)
    camera: CameraSection = field(default_factory=CameraSection)
    state: StateSection = field(default_factory=StateSection)
    reconstruction: ReconstructionSection = field(default_factory=ReconstructionSection)
    vehicle: VehicleSection = field(default_factory=VehicleSection)
    flight: FlightSection = field(default_factory=FlightSection)
    routing: RoutingSection = field(default_factory=RoutingSection)
    pad: PadSection = field(default_factory=PadSection)
    scene: SceneSection = field(default_factory=SceneSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)
    output: OutputSection = field(default_factory=OutputSection)
    mavlink: MavlinkSection = field(default_factory=MavlinkSection)
    battery: BatterySection = field(default_factory=BatterySection)

    def __post_init__(self):
        check_vehicle(self.vehicle)
        check_flyable_views(self.views, self.vehicle)
        check_model_source(self.planner, self.visibility)
        check_energy_budget(self.planner.budget, self.battery, self.vehicle)
        if self.scene.row:
            if self.plant.file:
                raise ValueError("[scene] row generates its plants: leave [plant] file empty")
            if energy_budget_wh(self.planner.budget) is None:
                raise ValueError(f"[scene] row = {self.scene.row} scans on one battery: [planner] budget must be an "
                                 f"energy, 'energy:WH' (got {self.planner.budget!r})")
        p = self.planner
        if p.model != "truth" and not p.prior_file and not self.plant.file and self.plant.stage - p.prior_age < 1:
            raise ValueError(f"[planner] prior_age = {p.prior_age}: the plant is stage {self.plant.stage}, so there is "
                             f"no stage {self.plant.stage - p.prior_age} to take the prior from (use a smaller "
                             "prior_age, or give prior_file)")


@dataclass(frozen=True)
class ClosedLoopGrid:
    """Missions over plants x budgets x methods; every other section is each mission's."""

    seed: Annotated[int, Range(ge=0)] = 0
    plants: PlantsSection = field(default_factory=PlantsSection)
    planner: GridPlannerSection = field(default_factory=GridPlannerSection)
    views: CylinderParams = field(default_factory=_flown_views)
    visibility: VisibilitySection = field(default_factory=VisibilitySection)
    camera: CameraSection = field(default_factory=CameraSection)
    state: StateSection = field(default_factory=StateSection)
    reconstruction: ReconstructionSection = field(default_factory=ReconstructionSection)
    vehicle: VehicleSection = field(default_factory=VehicleSection)
    flight: FlightSection = field(default_factory=FlightSection)
    routing: RoutingSection = field(default_factory=RoutingSection)
    pad: PadSection = field(default_factory=PadSection)
    scene: SceneSection = field(default_factory=SceneSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)
    output: OutputSection = field(default_factory=OutputSection)
    battery: BatterySection = field(default_factory=BatterySection)
    run: RunSection = field(default_factory=RunSection)

    def __post_init__(self):
        check_vehicle(self.vehicle)
        check_flyable_views(self.views, self.vehicle)
        check_model_source(self.planner, self.visibility)
        for b in self.planner.budgets:
            check_energy_budget(b, self.battery, self.vehicle)

    def plant_sections(self) -> list[tuple[str, PlantSection]]:
        """``(name, [plant] section)`` of every plant of the grid, in order."""
        out = []
        for spec in plant_specs(self.plants):
            if "file" in spec:
                out.append((spec["name"], PlantSection(file=spec["file"], voxel=self.plants.voxel)))
            else:
                out.append((spec["name"], PlantSection(cultivar=spec["cultivar"], stage=spec["stage"], seed=spec["seed"],
                                                       setting=spec["setting"], voxel=self.plants.voxel)))
        return out

    def missions(self) -> list[tuple[dict, MissionScenario]]:
        """``(axes, mission)`` for every plant x budget x method of the grid; planning on a prior, the plants
        with no stage ``prior_age`` earlier are left out."""
        shared = {f.name: getattr(self, f.name) for f in dataclasses.fields(MissionScenario)
                  if f.name not in ("plant", "planner", "mavlink")}
        g = self.planner
        common = {f.name: getattr(g, f.name) for f in dataclasses.fields(FlownPlannerSettings)}
        out = []
        for name, plant in self.plant_sections():
            if not has_prior(g, dataclasses.asdict(plant)):
                continue
            for b in g.budgets:
                for m in g.methods:
                    planner = MissionPlannerSection(**common, method=m, budget=b)
                    out.append(({"plant": name, "budget": b, "method": m},
                                MissionScenario(plant=plant, planner=planner, **shared)))
        return out


def parse_mission(data: dict, src: str = "<scenario>") -> MissionScenario:
    """A validated :class:`MissionScenario` from a TOML-shaped dict (without ``kind``)."""
    return parse_scenario(MissionScenario, data, src)


def parse_grid(data: dict, src: str = "<scenario>") -> ClosedLoopGrid:
    """A validated :class:`ClosedLoopGrid` from a TOML-shaped dict (without ``kind``)."""
    return parse_scenario(ClosedLoopGrid, data, src)


KINDS = {"offline": parse_offline, "mission": parse_mission, "closed_loop_grid": parse_grid}


def parse_any(data: dict, src: str):
    """``(kind, scenario)`` of a TOML dict that names its kind (``offline`` when it names none)."""
    data = dict(data)
    kind = data.pop("kind", "offline")
    if kind == "sweep":
        raise ConfigError(f"{src}: a sweep file: run it with `leafnbv sweep {src}`")
    if kind not in KINDS:
        raise ConfigError(f"{src}: 'kind' must be 'mission', 'closed_loop_grid' or 'offline', got {kind!r}")
    return kind, KINDS[kind](data, src)


def load_scenario(path, overrides=()):
    """``(kind, scenario)`` of a scenario file (or preset name), ``--set`` overrides applied."""
    p = resolve_scenario_path(path)
    data = read_toml(p)
    kind = scenario_kind(data, p)
    return parse_any(apply_overrides(data, list(overrides)) | {"kind": kind}, str(p))


def with_plant(s: MissionScenario, **changes) -> MissionScenario:
    return dataclasses.replace(s, plant=dataclasses.replace(s.plant, **changes))
