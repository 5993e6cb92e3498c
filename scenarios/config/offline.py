"""Scenario files: TOML read into frozen dataclasses, every key validated.

A bad scenario raises :class:`ConfigError` naming the file, the section and
the key, and saying what is allowed; unknown keys are errors, not ignored.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from leafnbv.planner.views import CylinderParams

METHODS = ("attention", "cig", "rh-cig", "oracle")
BUDGET_NAMES = ("B1", "B2", "B3")


class ConfigError(ValueError):
    """A scenario file or override that cannot be used."""


@dataclass(frozen=True)
class PlantsSection:
    cultivars: tuple[str, ...] = ("A", "B")
    """Generator presets to run ("A" like A2, "B" like B1)."""
    stages: tuple[int, ...] = tuple(range(1, 15))
    seed: int = 0
    voxel: float = 0.0015
    """Downsampling voxel before planning, metres (0 = none); 1.5 mm gives ~50-120 k points."""
    plants_dir: str = ""
    """If set, run every .xyz/.ply in this folder instead of generated plants."""


@dataclass(frozen=True)
class VisibilitySection:
    model: str = "hpr"
    """"hpr" (the paper's) or "render" (the simulated depth camera, RealSense D405-like)."""
    radius: float = 50.0
    """HPR radius, metres (the paper's 50)."""
    frustum: bool = False
    """Cull to the camera frustum before HPR (off in the paper)."""
    tolerance: float = 0.004
    """Rendered visibility: depth agreement that still counts as seen, metres."""


@dataclass(frozen=True)
class PlannerSection:
    budgets: tuple[str, ...] = BUDGET_NAMES
    methods: tuple[str, ...] = METHODS
    window: int = 3
    scoring: str = "paper"
    """"paper" (each view against O_t) or "sequential"."""
    oracle_time_limit: float = 30.0
    """Seconds per oracle solve."""


@dataclass(frozen=True)
class MetricsSection:
    f1_tolerance: float = 0.002
    """Metres; the paper gives none."""
    surface: bool = False
    """Per-leaf Poisson surface metrics (slow: seconds per leaf)."""


@dataclass(frozen=True)
class RunSection:
    workers: int = 2
    """Processes; plants are spread over them."""


@dataclass(frozen=True)
class OfflineScenario:
    plants: PlantsSection = field(default_factory=PlantsSection)
    views: CylinderParams = field(default_factory=CylinderParams)
    visibility: VisibilitySection = field(default_factory=VisibilitySection)
    planner: PlannerSection = field(default_factory=PlannerSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)
    run: RunSection = field(default_factory=RunSection)


def _coerce(where: str, key: str, value, default):
    want = type(default)
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: '{key}' must be a list, got {value!r}")
        inner = type(default[0]) if default else None
        out = tuple(value)
        if inner is not None and not all(isinstance(v, inner) and not isinstance(v, bool) or (inner is float and isinstance(v, int)) for v in out):
            raise ConfigError(f"{where}: '{key}' must be a list of {inner.__name__}, got {value!r}")
        return tuple(float(v) for v in out) if inner is float else out  # [0, 90] is [0.0, 90.0]
    if want is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: '{key}' must be true or false, got {value!r}")
        return value
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if default is None or isinstance(value, want) and not (want is int and isinstance(value, bool)):
        return value
    raise ConfigError(f"{where}: '{key}' must be {want.__name__}, got {value!r}")


def _section(cls, data: dict, where: str):
    defaults = cls()
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(names))})")
    kwargs = {k: _coerce(where, k, v, getattr(defaults, k)) for k, v in data.items()}
    try:
        return dataclasses.replace(defaults, **kwargs)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _check(s: OfflineScenario, src: str) -> OfflineScenario:
    bad = [m for m in s.planner.methods if m not in METHODS]
    if bad:
        raise ConfigError(f"{src} [planner]: unknown method '{bad[0]}' (use {', '.join(METHODS)})")
    bad = [b for b in s.planner.budgets if b not in BUDGET_NAMES]
    if bad:
        raise ConfigError(f"{src} [planner]: unknown budget '{bad[0]}' (use B1, B2, B3)")
    if s.planner.scoring not in ("paper", "sequential"):
        raise ConfigError(f"{src} [planner]: 'scoring' must be 'paper' or 'sequential', got {s.planner.scoring!r}")
    if s.planner.window < 1:
        raise ConfigError(f"{src} [planner]: 'window' must be >= 1")
    if s.visibility.model not in ("hpr", "render"):
        raise ConfigError(f"{src} [visibility]: 'model' must be 'hpr' or 'render', got {s.visibility.model!r}")
    if s.visibility.radius <= 0:
        raise ConfigError(f"{src} [visibility]: 'radius' must be > 0")
    bad = [c for c in s.plants.cultivars if c not in ("A", "B")]
    if bad:
        raise ConfigError(f"{src} [plants]: unknown cultivar '{bad[0]}' (use A, B)")
    bad = [k for k in s.plants.stages if not 1 <= k <= 14]
    if bad:
        raise ConfigError(f"{src} [plants]: stage {bad[0]} outside 1..14")
    if s.plants.voxel < 0 or s.metrics.f1_tolerance <= 0 or s.run.workers < 1:
        raise ConfigError(f"{src}: voxel must be >= 0, f1_tolerance > 0, workers >= 1")
    return s


SECTIONS = {"plants": PlantsSection, "views": CylinderParams, "visibility": VisibilitySection,
            "planner": PlannerSection, "metrics": MetricsSection, "run": RunSection}


def parse_offline(data: dict, src: str = "<scenario>") -> OfflineScenario:
    """Build a validated :class:`OfflineScenario` from a TOML-shaped dict."""
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{src}: unknown section [{unknown[0]}] (known: {', '.join(SECTIONS)})")
    parts = {}
    for name, cls in SECTIONS.items():
        sec = data.get(name, {})
        if not isinstance(sec, dict):
            raise ConfigError(f"{src}: [{name}] must be a table")
        if name == "views":
            sec = {k: tuple(v) if isinstance(v, list) else v for k, v in sec.items()}
        parts[name] = _section(cls, sec, f"{src} [{name}]")
    return _check(OfflineScenario(**parts), src)


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """``["planner.window=2", "plants.stages=[1,2]"]`` applied to a TOML dict (values parsed as TOML)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"--set {item!r}: use section.key=value")
        path, raw = item.split("=", 1)
        section, key = path.strip().split(".", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare string
        out.setdefault(section, {})[key] = value
    return out


def load_offline(path, overrides: list[str] = ()) -> OfflineScenario:
    """Read and validate an offline scenario TOML file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such scenario file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    kind = data.pop("kind", "offline")
    if kind != "offline":
        raise ConfigError(f"{p}: kind = {kind!r}; 'leafnbv offline' runs offline grids (use 'leafnbv run' for missions)")
    return parse_offline(apply_overrides(data, list(overrides)), str(p))
