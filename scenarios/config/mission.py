"""Closed-loop mission scenarios: the TOML schema, validated key by key.

A scenario file says what it is with a top-level ``kind``: ``"mission"``
(one closed-loop flight), ``"closed_loop_grid"`` (missions over plants x
budgets x methods) or ``"offline"`` (the paper's grid, :mod:`scenarios.config`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from leafnbv.planner.views import CylinderParams
from leafnbv.scenarios.config.offline import BUDGET_NAMES, ConfigError, _section, apply_overrides, parse_offline, tomllib

MISSION_METHODS = ("attention", "cig", "rh-cig")


@dataclass(frozen=True)
class PlantSection:
    file: str = ""
    """A plant file (.xyz/.ply); relative paths are from the repository root. Empty: generate one."""
    cultivar: str = "A"
    stage: int = 7
    seed: int = 0
    """Generator seed (plants only)."""
    voxel: float = 0.0015
    """Planner model downsampling, metres."""


@dataclass(frozen=True)
class PlannerMissionSection:
    method: str = "rh-cig"
    """"attention" (greedy count), "cig" (greedy CIG) or "rh-cig"."""
    budget: str = "B2"
    window: int = 3
    scoring: str = "paper"
    predict: str = "hpr"
    """Visibility model the planner predicts candidates with: "hpr" or "render"."""
    hpr_radius: float = 50.0
    reserve_margin: float = 0.15
    """Travel costs (routed lengths) are inflated by this fraction when checking that
    the flight home stays affordable; the flown length is what is charged."""


@dataclass(frozen=True)
class CameraSection:
    width: int = 424
    height: int = 240
    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    near: float = 0.07
    far: float = 0.50
    noise: bool = True
    """Sensor noise in closed loop (axial z^2 error, dropout)."""
    sigma_per_m2: float = 0.004
    match_tolerance: float = 0.004
    """Observed points within this of a model point mark it observed (bookkeeping), metres."""


@dataclass(frozen=True)
class VehicleSection:
    preset: str = "crazyflie"
    max_speed: float = 0.5
    max_accel: float = 1.0
    max_jerk: float = 4.0
    wind_sigma: float = 0.0
    """Gust force standard deviation, N (0 = calm)."""


@dataclass(frozen=True)
class RoutingSection:
    clearance: float = 0.08
    """Metres between the vehicle centre and any plant point while travelling
    (the Crazyflie-class collision box is 0.11 m square: 0.078 m half-diagonal)."""
    view_clearance: float = 0.08
    """Candidate views whose body position is closer than this to the plant are not flown to."""


@dataclass(frozen=True)
class MissionMetricsSection:
    f1_tolerance: float = 0.002
    surface: bool = False
    """Per-leaf surface metrics of the reconstruction (slow)."""


@dataclass(frozen=True)
class OutputSection:
    rrd: bool = True
    figure: bool = True
    meshes: bool = True
    """Per-leaf meshes of the reconstruction."""


@dataclass(frozen=True)
class MissionScenario:
    seed: int = 0
    """Seeds sensor noise and wind."""
    plant: PlantSection = field(default_factory=PlantSection)
    planner: PlannerMissionSection = field(default_factory=PlannerMissionSection)
    views: CylinderParams = field(default_factory=CylinderParams)
    camera: CameraSection = field(default_factory=CameraSection)
    vehicle: VehicleSection = field(default_factory=VehicleSection)
    routing: RoutingSection = field(default_factory=RoutingSection)
    metrics: MissionMetricsSection = field(default_factory=MissionMetricsSection)
    output: OutputSection = field(default_factory=OutputSection)


@dataclass(frozen=True)
class GridSection:
    cultivars: tuple[str, ...] = ("A", "B")
    stages: tuple[int, ...] = tuple(range(1, 15))
    budgets: tuple[str, ...] = BUDGET_NAMES
    methods: tuple[str, ...] = MISSION_METHODS


@dataclass(frozen=True)
class ClosedLoopGrid:
    grid: GridSection
    mission: MissionScenario


MISSION_SECTIONS = {"plant": PlantSection, "planner": PlannerMissionSection, "views": CylinderParams,
                    "camera": CameraSection, "vehicle": VehicleSection, "routing": RoutingSection,
                    "metrics": MissionMetricsSection, "output": OutputSection}


def parse_mission(data: dict, src: str = "<scenario>") -> MissionScenario:
    """A validated :class:`MissionScenario` from a TOML-shaped dict (without ``kind``/``grid``)."""
    unknown = sorted(set(data) - set(MISSION_SECTIONS) - {"seed"})
    if unknown:
        raise ConfigError(f"{src}: unknown section or key '{unknown[0]}' (known: seed, {', '.join(MISSION_SECTIONS)})")
    parts = {}
    for name, cls in MISSION_SECTIONS.items():
        sec = data.get(name, {})
        if not isinstance(sec, dict):
            raise ConfigError(f"{src}: [{name}] must be a table")
        if name == "views":
            sec = {k: tuple(v) if isinstance(v, list) else v for k, v in sec.items()}
        parts[name] = _section(cls, sec, f"{src} [{name}]")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"{src}: 'seed' must be an integer, got {seed!r}")
    s = MissionScenario(seed=seed, **parts)
    p = s.planner
    if p.method not in MISSION_METHODS:
        raise ConfigError(f"{src} [planner]: 'method' must be one of {', '.join(MISSION_METHODS)}, got {p.method!r}")
    if p.budget not in BUDGET_NAMES:
        raise ConfigError(f"{src} [planner]: 'budget' must be B1, B2 or B3, got {p.budget!r}")
    if p.predict not in ("hpr", "render"):
        raise ConfigError(f"{src} [planner]: 'predict' must be 'hpr' or 'render', got {p.predict!r}")
    if p.scoring not in ("paper", "sequential") or p.window < 1 or p.reserve_margin < 0:
        raise ConfigError(f"{src} [planner]: scoring 'paper'/'sequential', window >= 1, reserve_margin >= 0")
    if s.plant.cultivar not in ("A", "B") or not 1 <= s.plant.stage <= 14:
        raise ConfigError(f"{src} [plant]: cultivar A or B, stage 1..14")
    c = s.camera
    if c.width < 8 or c.height < 8 or not 0 < c.near < c.far:
        raise ConfigError(f"{src} [camera]: width, height >= 8 and 0 < near < far")
    return s


def _read(path) -> dict:
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such scenario file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


def parse_grid(data: dict, src: str) -> GridSection:
    """A validated ``[grid]`` section of a closed-loop grid."""
    grid = _section(GridSection, data, f"{src} [grid]")
    bad = [m for m in grid.methods if m not in MISSION_METHODS] + [b for b in grid.budgets if b not in BUDGET_NAMES]
    if bad:
        raise ConfigError(f"{src} [grid]: unknown method or budget '{bad[0]}'")
    return grid


def load_scenario(path, overrides=()):
    """``(kind, config)`` of a scenario file, ``--set`` overrides applied."""
    data = _read(path)
    kind = data.pop("kind", "offline")
    src = str(path)
    ov = list(overrides)
    if kind == "offline":
        return kind, parse_offline(apply_overrides(data, ov), src)
    if kind == "mission":
        return kind, parse_mission(apply_overrides(data, ov), src)
    if kind == "closed_loop_grid":
        data = apply_overrides(data, ov)
        return kind, ClosedLoopGrid(parse_grid(data.pop("grid", {}), src), parse_mission(data, src))
    if kind == "sweep":
        raise ConfigError(f"{src}: a sweep file: run it with `leafnbv sweep {src}`")
    raise ConfigError(f"{src}: 'kind' must be 'mission', 'closed_loop_grid' or 'offline', got {kind!r}")


def with_plant(s: MissionScenario, **changes) -> MissionScenario:
    return dataclasses.replace(s, plant=dataclasses.replace(s.plant, **changes))
