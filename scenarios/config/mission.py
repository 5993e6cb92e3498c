"""Closed-loop schemas: one mission (``kind = "mission"``) and a grid of them (``kind = "closed_loop_grid"``).

A mission flies one plant at one budget with one method.  A closed-loop
grid is the same sections with ``[plants]`` (a set of plants, as offline)
in place of ``[plant]``, ``budgets`` and ``methods`` lists in ``[planner]``,
and ``[run]``; :meth:`ClosedLoopGrid.missions` expands it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Annotated, Literal

from leafnbv.planner.methods import POLICY_METHODS, PolicyMethod
from leafnbv.planner.views import BUDGET_NAMES, BudgetName, CylinderParams
from leafnbv.scenarios.config.offline import parse_offline
from leafnbv.scenarios.config.paths import resolve_scenario_path
from leafnbv.scenarios.config.schema import ConfigError, Range, apply_overrides, parse_scenario, positive, read_toml
from leafnbv.scenarios.config.sections import (MetricsSection, PlannerSettings, PlantSection, PlantsSection,
                                               RunSection, VisibilitySection)

@dataclass(frozen=True)
class FlownPlannerSettings(PlannerSettings):
    reserve_margin: Annotated[float, Range(ge=0, le=2)] = 0.15
    """Travel costs (routed lengths) are inflated by this fraction when checking that
    the flight home stays affordable; the flown length is what is charged."""


@dataclass(frozen=True)
class MissionPlannerSection(FlownPlannerSettings):
    method: PolicyMethod = "rh-cig"
    """"attention" (greedy count), "cig" (greedy CIG) or "rh-cig"."""
    budget: BudgetName = "B2"


@dataclass(frozen=True)
class GridPlannerSection(FlownPlannerSettings):
    budgets: tuple[BudgetName, ...] = BUDGET_NAMES
    methods: tuple[PolicyMethod, ...] = POLICY_METHODS

    def __post_init__(self):
        if not self.budgets or not self.methods:
            raise ValueError("budgets and methods must not be empty")


@dataclass(frozen=True)
class CameraSection:
    width: Annotated[int, Range(ge=8, le=4096)] = 424
    height: Annotated[int, Range(ge=8, le=4096)] = 240
    hfov_deg: Annotated[float, Range(gt=0, lt=180, why="degrees, a pinhole camera")] = 87.0
    vfov_deg: Annotated[float, Range(gt=0, lt=180, why="degrees, a pinhole camera")] = 58.0
    near: Annotated[float, positive("metres")] = 0.07
    far: Annotated[float, positive("metres", le=100)] = 0.50
    noise: bool = True
    """Sensor noise in closed loop (axial z^2 error, dropout)."""
    sigma_per_m2: Annotated[float, Range(ge=0, le=1)] = 0.004
    match_tolerance: Annotated[float, positive("metres", le=0.05)] = 0.004
    """Observed points within this of a model point mark it observed (bookkeeping), metres."""

    def __post_init__(self):
        if not self.near < self.far:
            raise ValueError(f"near ({self.near}) must be below far ({self.far})")


@dataclass(frozen=True)
class VehicleSection:
    preset: str = "crazyflie"
    max_speed: Annotated[float, positive("m/s")] = 0.5
    max_accel: Annotated[float, positive("m/s^2")] = 1.0
    max_jerk: Annotated[float, positive("m/s^3")] = 4.0
    wind_sigma: Annotated[float, Range(ge=0)] = 0.0
    """Gust force standard deviation, N (0 = calm)."""


@dataclass(frozen=True)
class RoutingSection:
    clearance: Annotated[float, Range(ge=0, le=1)] = 0.08
    """Metres between the vehicle centre and any plant point while travelling
    (the Crazyflie-class collision box is 0.11 m square: 0.078 m half-diagonal)."""
    view_clearance: Annotated[float, Range(ge=0, le=1)] = 0.08
    """Candidate views whose body position is closer than this to the plant are not flown to."""


@dataclass(frozen=True)
class OutputSection:
    rrd: bool = True
    figure: bool = True
    meshes: bool = True
    """Per-leaf meshes of the reconstruction."""


@dataclass(frozen=True)
class MavlinkSection:
    """How ``leafnbv mavlink serve`` / ``export`` / ``dry-run`` present the scan to MAVLink ground stations."""

    home_lat: Annotated[float, Range(ge=-90, le=90, why="degrees")] = 52.2385
    """Latitude of the world origin (the plant's base), degrees."""
    home_lon: Annotated[float, Range(ge=-180, le=180, why="degrees")] = -0.5683
    home_alt: Annotated[float, Range(ge=-430, le=9000, why="metres above mean sea level, Dead Sea to Everest")] = 30.0
    flavour: Literal["ardupilot", "px4"] = "ardupilot"
    """Which autopilot the simulated vehicle announces itself as (HEARTBEAT, modes, item 0 as home)."""
    system_id: Annotated[int, Range(ge=1, le=250, why="MAVLink system id; 251-255 are ground stations by custom")] = 1
    heartbeat_hz: Annotated[float, Range(gt=0, le=10)] = 1.0
    status_hz: Annotated[float, Range(gt=0, le=50)] = 2.0
    """SYS_STATUS, GPS_RAW_INT, EXTENDED_SYS_STATE, MISSION_CURRENT per second."""
    position_hz: Annotated[float, Range(gt=0, le=100)] = 10.0
    """GLOBAL_POSITION_INT and LOCAL_POSITION_NED per second."""
    attitude_hz: Annotated[float, Range(gt=0, le=100)] = 10.0
    geofence_margin: Annotated[float, Range(ge=0.05, le=10, why="metres")] = 0.3
    """The fence is the cylinder around the plant holding every candidate view, home and the RTL
    altitude, widened by this margin; targets outside it are refused."""
    rtl_clearance: Annotated[float, Range(ge=0, le=2, why="metres")] = 0.1
    """RTL climbs to this far above the plant's top (plus the routing clearance) before flying home."""


@dataclass(frozen=True)
class MissionScenario:
    seed: Annotated[int, Range(ge=0)] = 0
    """Seeds sensor noise and wind."""
    plant: PlantSection = field(default_factory=PlantSection)
    planner: MissionPlannerSection = field(default_factory=MissionPlannerSection)
    views: CylinderParams = field(default_factory=CylinderParams)
    visibility: VisibilitySection = field(default_factory=VisibilitySection)
    camera: CameraSection = field(default_factory=CameraSection)
    vehicle: VehicleSection = field(default_factory=VehicleSection)
    routing: RoutingSection = field(default_factory=RoutingSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)
    output: OutputSection = field(default_factory=OutputSection)
    mavlink: MavlinkSection = field(default_factory=MavlinkSection)

    def __post_init__(self):
        from leafnbv.sim.quadrotor import PRESETS

        if self.vehicle.preset not in PRESETS:
            raise ValueError(f"[vehicle] preset: unknown vehicle {self.vehicle.preset!r} (use {', '.join(sorted(PRESETS))})")


@dataclass(frozen=True)
class ClosedLoopGrid:
    """Missions over plants x budgets x methods; every other section is each mission's."""

    seed: Annotated[int, Range(ge=0)] = 0
    plants: PlantsSection = field(default_factory=PlantsSection)
    planner: GridPlannerSection = field(default_factory=GridPlannerSection)
    views: CylinderParams = field(default_factory=CylinderParams)
    visibility: VisibilitySection = field(default_factory=VisibilitySection)
    camera: CameraSection = field(default_factory=CameraSection)
    vehicle: VehicleSection = field(default_factory=VehicleSection)
    routing: RoutingSection = field(default_factory=RoutingSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)
    output: OutputSection = field(default_factory=OutputSection)
    run: RunSection = field(default_factory=RunSection)

    def plant_sections(self) -> list[tuple[str, PlantSection]]:
        """``(name, [plant] section)`` of every plant of the grid, in order."""
        from leafnbv.scenarios.offline.runner import plant_specs

        out = []
        for spec in plant_specs(self.plants):
            if "file" in spec:
                out.append((spec["name"], PlantSection(file=spec["file"], voxel=self.plants.voxel)))
            else:
                out.append((spec["name"], PlantSection(cultivar=spec["cultivar"], stage=spec["stage"],
                                                       seed=self.plants.seed, voxel=self.plants.voxel)))
        return out

    def missions(self) -> list[tuple[dict, MissionScenario]]:
        """``(axes, mission)`` for every plant x budget x method of the grid."""
        shared = {f.name: getattr(self, f.name) for f in dataclasses.fields(MissionScenario)
                  if f.name not in ("plant", "planner", "mavlink")}
        g = self.planner
        out = []
        for name, plant in self.plant_sections():
            for b in g.budgets:
                for m in g.methods:
                    planner = MissionPlannerSection(window=g.window, scoring=g.scoring,
                                                    reserve_margin=g.reserve_margin, method=m, budget=b)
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
    kind = data.get("kind", "offline")
    return parse_any(apply_overrides(data, list(overrides)) | {"kind": kind}, str(p))


def with_plant(s: MissionScenario, **changes) -> MissionScenario:
    return dataclasses.replace(s, plant=dataclasses.replace(s.plant, **changes))
