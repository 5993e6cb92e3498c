"""Fixtures of the plant tests: generated plants memoised per worker process.

``generate_plant`` is a pure function of its arguments (tests/sim/plant/test_growth.py checks that a stage is
the same whatever was generated before) and its ``PlantCloud`` is immutable (read-only arrays), so the
tests that only read a plant share one copy instead of each building it again (~0.3 CPU-s a plant).  The
tests about generation itself (determinism, independence of what came before, the neutral morphology)
call ``generate_plant``."""

from functools import lru_cache

import pytest

from leafnbv.sim.plant.generator import GenParams, generate_plant, generate_series

_memo = lru_cache(maxsize=64)(generate_plant)  # ~3 MB a plant; a module's plants fit
_from_series: dict = {}
"""(cultivar, stage, seed, params) -> a plant that ``series_of`` built (by ``generate_series``, the same plant)."""


def _shared(p):
    p.leaf_area_m2.setflags(write=False)  # shared: read-only, as its cloud already is
    return p


@pytest.fixture(scope="session")
def generated():
    """``generated(cultivar, stage, seed=0, params=GenParams())``: :func:`generate_plant`, memoised (also
    over the plants a ``series_of`` built); the returned plant is shared and read-only."""
    def get(cultivar: str, stage: int, seed: int = 0, params: GenParams = GenParams()):
        key = (cultivar, int(stage), int(seed), params)
        return _shared(_from_series[key] if key in _from_series else _memo(*key))
    return get


@pytest.fixture(scope="session")
def series_of():
    """``series_of(cultivar, stages, seed=0)``: :func:`generate_series` itself (it is under test), its plants
    kept for ``generated``."""
    def get(cultivar: str, stages, seed: int = 0):
        stages = list(stages)
        plants = generate_series(cultivar, stages, seed=seed)
        for k, p in zip(stages, plants):
            _from_series.setdefault((cultivar, int(k), int(seed), GenParams()), _shared(p))
        return plants
    return get
