"""Shared test setup: every test run builds objects into its own cache, never the user's."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """Point VRGRASP_CACHE_DIR at a session temp dir (spawned workers inherit it)."""
    previous = os.environ.get("VRGRASP_CACHE_DIR")
    os.environ["VRGRASP_CACHE_DIR"] = str(tmp_path_factory.mktemp("vrgrasp_cache"))
    yield
    if previous is None:
        os.environ.pop("VRGRASP_CACHE_DIR", None)
    else:
        os.environ["VRGRASP_CACHE_DIR"] = previous
