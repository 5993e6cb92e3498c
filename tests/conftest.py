"""Shared fixtures: one isolated mesh cache for the whole run (shared by pytest-xdist's workers)."""

import os

import pytest


def pytest_configure(config):
    """Rewrite the asserts of test files only, not of the packages that ship a pytest plugin.

    pytest marks every module of such a distribution for assertion rewriting.  Dash (which Open3D imports
    for its web viewer; its plugin is disabled in addopts) and Hypothesis are two: each worker re-parsed and
    rewrote their ~290 modules on first import, about 3 CPU-s a worker.  Their asserts are not ours."""
    hook = getattr(config.pluginmanager, "rewrite_hook", None)
    must = getattr(hook, "_must_rewrite", None)  # pytest's own set of marked names (private: absent, skip)
    if isinstance(must, set):
        must.difference_update({"dash", "hypothesis", "_hypothesis_pytestplugin", "_hypothesis_globals"})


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
