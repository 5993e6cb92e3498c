"""The plants a scenario names, and the one loader of a plant's full labelled cloud.

A plant is named by a ``[plant]`` section (a mission) or, in a grid, by one
of the plain specs :func:`plant_specs` expands a ``[plants]`` section into;
a prior (:func:`~leafnbv.scenarios.model_sources.model.prior_source`) is a
spec of the same shape.  :func:`load_cloud` reads any of them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from leafnbv.scenarios.config.paths import resolve_plant_file
from leafnbv.scenarios.config.schema import ConfigError
from leafnbv.scenarios.config.sections import PlantSection, PlantsSection


def plant_specs(plants: PlantsSection) -> list[dict]:
    """The plants of a ``[plants]`` section as plain dicts: ``{"file", "name"}`` (the file's absolute path) or
    ``{"cultivar", "stage", "seed", "setting", "name"}``."""
    if plants.plants_dir:
        folder = Path(plants.plants_dir)
        try:
            files = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".xyz", ".ply"))
        except FileNotFoundError:
            raise ConfigError(f"[plants] plants_dir: {folder}: no such folder") from None
        except NotADirectoryError:
            raise ConfigError(f"[plants] plants_dir: {folder}: not a folder") from None
        if not files:
            raise ConfigError(f"[plants] plants_dir: {folder}: no .xyz or .ply plant files")
        return [{"file": str(f.resolve()), "name": f.stem} for f in files]
    from leafnbv.sim.plant.stages import stage_name

    suffix = "" if plants.setting == "pot" else f"_{plants.setting}"
    return [{"cultivar": c, "stage": k, "seed": plants.seed, "setting": plants.setting, "name": stage_name(c, k) + suffix}
            for c in plants.cultivars for k in plants.stages]


def load_cloud(plant: PlantSection | dict):
    """The full labelled :class:`~leafnbv.sim.plant.cloud.PlantCloud` (metres, world) of a ``[plant]``
    section or a plain spec: ``file`` (non-empty: read, millimetres -> metres; a relative path is looked for
    as :func:`~leafnbv.scenarios.config.paths.resolve_plant_file` says), else generated from ``cultivar``,
    ``stage``, ``seed`` and ``setting`` (default ``"pot"``)."""
    spec = dataclasses.asdict(plant) if isinstance(plant, PlantSection) else plant
    if spec.get("file"):
        from leafnbv.sim.plant.io import read_plant

        return read_plant(resolve_plant_file(spec["file"]))
    from leafnbv.sim.plant.generator import GenParams, generate_plant

    return generate_plant(spec["cultivar"], spec["stage"], spec["seed"], GenParams(setting=spec.get("setting", "pot"))).cloud
