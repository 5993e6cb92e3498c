"""Shared fixtures: an isolated mesh cache and small generated plants."""

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Keep the tests' mesh cache out of the user's ~/.cache."""
    path = tmp_path_factory.mktemp("leafnbv-cache")
    old = os.environ.get("LEAFNBV_CACHE")
    os.environ["LEAFNBV_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("LEAFNBV_CACHE", None)
    else:
        os.environ["LEAFNBV_CACHE"] = old
