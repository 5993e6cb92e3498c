"""Fixtures of the plant tests: generated plants memoised per worker process.

``generate_plant`` is a pure function of its arguments (tests/sim/plant/test_growth.py checks that a stage is
the same whatever was generated before) and its ``PlantCloud`` is immutable (read-only arrays), so the
tests that only read a plant share one copy instead of each building it again (~0.4 CPU-s a plant).  The
tests about generation itself (determinism, independence of what came before) call ``generate_plant``."""

from functools import lru_cache

import pytest

from leafnbv.sim.plant.generator import GenParams, generate_plant

_memo = lru_cache(maxsize=64)(generate_plant)  # ~3 MB a plant; a module's plants fit


@pytest.fixture(scope="session")
def generated():
    """``generated(cultivar, stage, seed=0, params=GenParams())``: :func:`generate_plant`, memoised; the
    returned plant is shared, so its ``leaf_area_m2`` comes read-only (its cloud already is)."""
    def get(cultivar: str, stage: int, seed: int = 0, params: GenParams = GenParams()):
        p = _memo(cultivar, int(stage), int(seed), params)
        p.leaf_area_m2.setflags(write=False)
        return p
    return get
