"""Fixtures of the scenario tests: small sweep files over the offline grid."""

from functools import partial
from pathlib import Path

import pytest

from leafnbv import SCENARIOS_DIR

SMALL = """kind = "sweep"
base = "{base}"
[set]
"plants.cultivars" = ["B"]
"plants.stages" = {stages}
"plants.voxel" = {voxel}
"planner.budgets" = ["B1", "B2"]
"planner.methods" = ["attention", "cig"]
{extra}
"""


def write_sweep_file(tmp_path, stages="[1, 2]", voxel=0.004, extra="", name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(SMALL.format(base=SCENARIOS_DIR / "paper_offline.toml", stages=stages, voxel=voxel, extra=extra))
    return p


@pytest.fixture
def sweep_file(tmp_path):
    """``sweep_file(stages="[1, 2]", voxel=0.004, extra="", name="s.toml")``: a sweep of cultivar B plants,
    budgets B1-B2, attention and CIG, written into the test's tmp_path; ``extra`` is appended TOML."""
    return partial(write_sweep_file, tmp_path)
