"""leafnbv: plan, fly and validate UAV next-best-view scans of plants.

The repository root is this package; its folders are the subpackages, one
floor each (imports point down only):

* :mod:`leafnbv.scenarios`: the experiment layer (configs, offline grid,
  closed-loop missions, sweeps, validation, reports, Rerun, MAVLink jobs, CLI);
* :mod:`leafnbv.flight`: Ruckig legs, routing, the controller, flying a leg, MAVLink;
* :mod:`leafnbv.planner`: pure view planning (views, visibility, gains, policies, oracle);
* :mod:`leafnbv.sim`: the pybullet world, quadrotor body, depth camera, and
  :mod:`leafnbv.sim.plant`, the labelled plant clouds, their files, generator and meshes.

The names a user starts from are importable from here; each is loaded the
first time it is used, so ``import leafnbv`` stays cheap (no Open3D, no pybullet).
"""

from __future__ import annotations

import importlib
from pathlib import Path

__version__ = "0.2.0"

from leafnbv import open3d_viewer_lazy as _o3d_viewer  # noqa: E402 - before anything imports Open3D

_o3d_viewer.install()

#: The installed package's folder (in a checkout: the repository root).
PACKAGE_DIR = Path(__file__).resolve().parent
#: Package data: vehicle URDFs and the bundled plant (installed with the package).
ASSETS_DIR = PACKAGE_DIR / "assets"
#: The scenario presets (``demo.toml``, ``paper_offline.toml``, ... and ``sweeps/``).
SCENARIOS_DIR = PACKAGE_DIR / "scenarios"

_PUBLIC = {
    "LeafnbvError": "leafnbv.errors",
    "PlantCloud": "leafnbv.sim.plant.cloud",
    "read_plant": "leafnbv.sim.plant.io",
    "write_plant": "leafnbv.sim.plant.io",
    "generate_plant": "leafnbv.sim.plant.generator",
    "load_scenario": "leafnbv.scenarios.config",
    "run_mission": "leafnbv.scenarios.mission",
    "main": "leafnbv.scenarios.cli",
}
__all__ = ["__version__", "PACKAGE_DIR", "ASSETS_DIR", "SCENARIOS_DIR", *_PUBLIC]


def __getattr__(name: str):
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'leafnbv' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
