"""Shared fixtures: one isolated mesh cache for the whole run (shared by pytest-xdist's workers); the test
processes' garbage-collector thresholds; the readers of the shared reduced demo run first."""

import gc
import os

import pytest

GC_THRESHOLD = (10_000, 10, 10)
"""The test processes' garbage-collector thresholds (Python's default: 700, 10, 10).  A worker keeps the objects
of the tests it ran (plants, worlds, records, module fixtures), and every full collection walks them all:
9.3 CPU-s of collections in a run of the suite at the default, 2.5 at this (measured with gc.callbacks, 656
tests on 3 workers).  Only the test processes' cyclic garbage (and that of the pool workers they fork) waits
longer; leafnbv itself leaves the default alone."""


def pytest_configure(config):
    """Collect garbage less often (:data:`GC_THRESHOLD`), and rewrite the asserts of test files only, not of the
    packages that ship a pytest plugin.

    pytest marks every module of such a distribution for assertion rewriting.  Dash (which Open3D imports
    for its web viewer; its plugin is disabled in addopts) and Hypothesis are two: each worker re-parsed and
    rewrote their ~290 modules on first import, about 3 CPU-s a worker.  Their asserts are not ours."""
    gc.set_threshold(*GC_THRESHOLD)
    hook = getattr(config.pluginmanager, "rewrite_hook", None)
    must = getattr(hook, "_must_rewrite", None)  # pytest's own set of marked names (private: absent, skip)
    if isinstance(must, set):
        must.difference_update({"dash", "hypothesis", "_hypothesis_pytestplugin", "_hypothesis_globals"})


def pytest_collection_modifyitems(session, config, items):
    """The tests that read the shared reduced demo run (``reduced_demo_run``, tests/scenarios/conftest.py) first.

    The fixture is session-scoped, so once per process, and pytest-xdist's workers are processes: spread over
    the collection order, its readers landed on all three workers and the mission ran three times (14 CPU-s,
    8 of them repeats).  ``--dist worksteal`` hands each worker a contiguous range and steals from the ends of
    the ranges, so readers placed first all run on the first worker, once, as long as they fit in its range (a
    whole run: 9 readers, ~218 tests a range; a small selection may still spread them).  The order within each
    group is kept."""
    def reads_it(item) -> bool:
        return "reduced_demo_run" in getattr(item, "fixturenames", ()) or bool(item.get_closest_marker("reduced_demo"))

    items.sort(key=lambda it: not reads_it(it))  # stable: readers first, each group in its own order


def _shared_cache_root(tmp_path_factory) -> "os.PathLike":
    """A folder every worker of this run sees: xdist gives each worker its own basetemp under one parent."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Keep the tests' mesh cache out of the user's ~/.cache; the workers of one run share it.

    The cache's writes are atomic (``leafnbv.atomicio``), so two workers meshing the same leaf at once
    both end with the same complete entry."""
    path = _shared_cache_root(tmp_path_factory) / "leafnbv-cache"
    path.mkdir(parents=True, exist_ok=True)
    old = os.environ.get("LEAFNBV_CACHE")
    os.environ["LEAFNBV_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("LEAFNBV_CACHE", None)
    else:
        os.environ["LEAFNBV_CACHE"] = old
