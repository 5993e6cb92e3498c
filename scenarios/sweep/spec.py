"""Sweep descriptions: a base scenario plus axes, expanded into independent run specs.

A sweep file is TOML::

    kind = "sweep"
    base = "paper_offline.toml"      # any scenario (offline, mission, closed_loop_grid); relative to this file
    [set]                            # optional: values changed for every run
    "planner.oracle_time_limit" = 10.0
    [axes]                           # optional: the sweep is the product of these lists
    "plants.seed" = [0, 1, 2]
    "visibility.radius" = [5.0, 50.0]

An offline base expands into one run per (axes combination, plant, budget,
method); a mission base into one run per axes combination; a closed-loop
grid base into one mission per (axes combination, cultivar, stage, budget,
method).  Each run's id is a hash of its full, validated configuration:
the same run described twice (or by two sweep files) gets the same id, and
any change to what would be computed gets a new one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from leafnbv.planner.views import BUDGET_NAMES
from leafnbv.scenarios.config.mission import MissionScenario, parse_grid, parse_mission
from leafnbv.scenarios.config.paths import resolve_plant_file, resolve_scenario_path
from leafnbv.scenarios.config.offline import parse_offline
from leafnbv.scenarios.config.schema import ConfigError, apply_overrides, plain, read_toml, scenario_kind
from leafnbv.scenarios.config.plants import plant_specs
from leafnbv.sim.plant.stages import stage_name

SWEEP_KEYS = ("kind", "base", "set", "axes")


@dataclass(frozen=True)
class RunSpec:
    """One independent run of a sweep."""
    id: str
    """16 hex digits of the SHA-256 of ``config`` as canonical JSON."""
    kind: str
    """"offline" (one plant x budget x method on the paper's planner) or "mission" (one closed-loop flight)."""
    axes: dict
    """What distinguishes this run inside its sweep: the explicit axes' values, plus plant/budget/method."""
    config: dict
    """Everything the run computes from (plain JSON values); ``execute_run`` needs nothing else."""
    group: str = ""
    """Runs with the same group share expensive preparation (an offline plant's model and visibility, a
    mission plant's leaf meshes); executors keep a batch of a group on one worker.  Empty: a group of its own."""


@dataclass(frozen=True)
class Sweep:
    path: Path
    base_kind: str
    """Kind of the base scenario: "offline", "mission" or "closed_loop_grid"."""
    axis_names: tuple[str, ...]
    """The explicit axes, in file order (reports are split by their values)."""
    runs: tuple[RunSpec, ...]
    duplicates: int
    """Axes combinations that described a run already in ``runs`` (merged)."""


def config_id(config: dict) -> str:
    """16 hex digits of the SHA-256 of ``config`` as canonical JSON, with plant files named by their content."""
    text = json.dumps(_identity(config), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@lru_cache(maxsize=4096)
def _file_digest(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_digest(path) -> str:
    """SHA-256 of a file's bytes (cached while its size and mtime stay the same)."""
    st = os.stat(path)
    return _file_digest(str(path), st.st_size, st.st_mtime_ns)


def _identity(config: dict) -> dict:
    """What a run's id is computed from: its config, with a plant file's path replaced by the file's
    content (the same plant under another path is the same run; an edited file is a new one), the
    generator settings a file plant does not use left out, a generated plant marked with the generator's
    version, a prior file counted by its content, and the prior's settings left out when the planner plans
    on the truth (they change nothing then)."""
    from leafnbv.scenarios.model_sources.model import PRIOR_KEYS
    from leafnbv.sim.plant.generator import GENERATOR_VERSION

    c = json.loads(json.dumps(config))
    c.get("scenario", {}).pop("mavlink", None)  # how MAVLink presents a scan changes no result of a run
    if "plant" in c and "file" in c["plant"]:  # offline
        c["plant"] = {"name": c["plant"]["name"], "sha256": file_digest(c["plant"]["file"])}
        for k in ("seed", "setting"):  # a run's config, or a prepared plant's key
            c.get("scenario", c)["plants"].pop(k, None)
    elif "plant" in c:
        c["plant"]["generator"] = GENERATOR_VERSION
    plant = c.get("scenario", {}).get("plant")
    if plant and plant.get("file"):  # mission
        c["scenario"]["plant"] = {"sha256": file_digest(plant["file"]), "voxel": plant["voxel"]}
    elif plant:
        plant["generator"] = GENERATOR_VERSION
    planner = c.get("scenario", c).get("planner")
    if planner is not None and "model" in planner:
        if planner["model"] == "truth":  # the ids runs had before there were model sources
            for k in PRIOR_KEYS:
                planner.pop(k, None)
        elif planner.get("prior_file"):
            planner["prior_file"] = {"sha256": file_digest(planner["prior_file"])}
    return c


def _flatten(table: dict, where: str, prefix: str = "") -> dict:
    """``{"plants": {"seed": 3}}`` (an unquoted dotted key) as ``{"plants.seed": 3}``."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            if prefix:
                raise ConfigError(f"{where}: '{prefix}{k}' is nested too deep (use \"section.key\")")
            out.update(_flatten(v, where, f"{k}."))
        else:
            out[prefix + k] = v
    return out


def _set_key(data: dict, key: str, value, where: str) -> dict:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    if "." not in key:
        out[key] = value
        return out
    section, name = key.split(".", 1)
    if section in out and not isinstance(out[section], dict):
        raise ConfigError(f"{where}: '{key}': [{section}] is not a table")
    out.setdefault(section, {})[name] = value
    return out


def _offline_runs(data: dict, src: str, axes: dict) -> list[RunSpec]:
    from leafnbv.scenarios.model_sources.model import has_prior

    s = parse_offline(data, src)
    out = []
    for spec in plant_specs(s.plants):
        if "file" in spec:
            spec = {**spec, "file": str(Path(spec["file"]).resolve())}  # workers may start elsewhere
        if not has_prior(s.planner, spec):
            continue  # planning on a prior: no stage prior_age earlier
        planner = _with_prior_file(s.planner, spec)
        for b in (b for b in BUDGET_NAMES if b in s.planner.budgets):
            for m in s.planner.methods:
                narrowed = dataclasses.replace(s, planner=dataclasses.replace(planner, budgets=(b,), methods=(m,)),
                                               run=dataclasses.replace(s.run, workers=1))
                scenario = plain(narrowed)
                # the plant is the spec below; the plant list the base scenario held is not part of this run
                for k in ("cultivars", "stages", "plants_dir"):
                    scenario["plants"].pop(k)
                config = {"kind": "offline", "plant": spec, "budget": b, "method": m, "scenario": scenario}
                out.append(RunSpec(config_id(config), "offline", {**axes, "plant": spec["name"], "budget": b,
                                                                  "method": m}, config, config_id(prepare_key(config))))
    return out


def prepare_key(config: dict) -> dict:
    """What an offline run's prepared plant depends on: the plant, its model, the candidates, the visibility,
    and what the planner plans on (``planner.model`` and its prior; only with a model other than the truth,
    so that truth runs keep the keys they had)."""
    from leafnbv.scenarios.model_sources.model import PRIOR_KEYS

    sc = config["scenario"]
    key = {"plant": config["plant"], **{k: sc[k] for k in ("plants", "views", "visibility")}}
    if sc["planner"].get("model", "truth") != "truth":
        key["planner"] = {k: sc["planner"][k] for k in PRIOR_KEYS}
    return key


def _with_prior_file(planner, plant: dict):
    """``planner`` with its prior file named absolutely (a plant file's dataset sibling named explicitly), so
    that the run's id counts the prior's content and workers elsewhere find it."""
    from leafnbv.scenarios.model_sources.model import prior_source

    src = prior_source(planner, plant)
    if src is None or "file" not in src:
        return planner
    return dataclasses.replace(planner, prior_file=src["file"])


def _mission_run(s: MissionScenario, axes: dict) -> RunSpec:
    if s.plant.file:
        s = dataclasses.replace(s, plant=dataclasses.replace(s.plant, file=str(resolve_plant_file(s.plant.file))))
    s = dataclasses.replace(s, planner=_with_prior_file(s.planner, dataclasses.asdict(s.plant)))
    config = {"kind": "mission", "scenario": plain(s)}
    name = Path(s.plant.file).stem if s.plant.file else (
        stage_name(s.plant.cultivar, s.plant.stage) + ("" if s.plant.setting == "pot" else f"_{s.plant.setting}"))
    # missions of one plant share its leaf meshes (cached on disk): keep them on one worker
    group = config_id({"scenario": {"plant": config["scenario"]["plant"]}})
    return RunSpec(config_id(config), "mission", {**axes, "plant": name, "budget": s.planner.budget,
                                                  "method": s.planner.method}, config, group)


def _grid_runs(data: dict, src: str, axes: dict) -> list[RunSpec]:
    return [_mission_run(s, {**axes, **ax}) for ax, s in parse_grid(data, src).missions()]


def load_sweep(path, overrides=()) -> Sweep:
    """Read a sweep file (or a plain scenario, which is a sweep without axes) and expand it into runs."""
    p = resolve_scenario_path(path)
    data = read_toml(p)
    if scenario_kind(data, p) == "sweep":
        unknown = sorted(set(data) - set(SWEEP_KEYS))
        if unknown:
            raise ConfigError(f"{p}: unknown key '{unknown[0]}' in a sweep (known: {', '.join(SWEEP_KEYS)})")
        if not isinstance(data.get("base"), str) or not data["base"]:
            raise ConfigError(f"{p}: a sweep needs base = \"scenario.toml\" (relative to the sweep file)")
        base_path = (p.parent / data["base"]).resolve()
        base = read_toml(base_path)
        if scenario_kind(base, base_path) == "sweep":
            raise ConfigError(f"{p}: base {data['base']!r} is itself a sweep")
        sets, axes = data.get("set", {}), data.get("axes", {})
        for name, t in (("set", sets), ("axes", axes)):
            if not isinstance(t, dict):
                raise ConfigError(f"{p}: [{name}] must be a table of \"section.key\" = value")
        sets, axes = _flatten(sets, f"{p} [set]"), _flatten(axes, f"{p} [axes]")
        src = f"{p} (base {base_path.name})"
    else:
        base, sets, axes, src = data, {}, {}, str(p)
    base = dict(base)
    kind = base.pop("kind", "offline")
    if kind not in ("offline", "mission", "closed_loop_grid"):
        raise ConfigError(f"{src}: kind {kind!r} cannot be swept (use offline, mission or closed_loop_grid)")
    for key, value in sets.items():
        base = _set_key(base, key, value, f"{p} [set]")
    base = apply_overrides(base, list(overrides))
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{p} [axes]: '{key}' must be a non-empty list of values, got {values!r}")
    names = tuple(axes)
    runs, seen, dup = [], set(), 0
    for combo in itertools.product(*(axes[n] for n in names)):
        d = base
        for key, value in zip(names, combo):
            d = _set_key(d, key, value, f"{p} [axes]")
        where = src + (" with " + ", ".join(f"{k}={v!r}" for k, v in zip(names, combo)) if names else "")
        ax = dict(zip(names, combo))
        if kind == "offline":
            new = _offline_runs(d, where, ax)
        elif kind == "mission":
            new = [_mission_run(parse_mission(d, where), ax)]
        else:
            new = _grid_runs(d, where, ax)
        for r in new:
            if r.id in seen:
                dup += 1
                continue
            seen.add(r.id)
            runs.append(r)
    return Sweep(p, kind, names, tuple(runs), dup)
