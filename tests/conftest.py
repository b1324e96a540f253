"""Shared test setup: an isolated object cache, and tiny datasets (seconds to generate)."""

import json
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


CRITIC_TINY = {
    "name": "critic-tiny",
    "objects": ["bottle_00", "mug_00", "bottle_06"],  # two training objects, one novel
    "styles": ["top_down", "side"],
    "demos_per_unit": 2,
    "test_demos_per_unit": 1,
    "grasps_per_demo": 8,
    "test_grasps_per_demo": 12,
    "test_successes_per_demo": 6,
    "views_per_elevation": 1,
    "candidate_samples": 800,
}


@pytest.fixture(scope="session")
def critic_dataset(tmp_path_factory):
    """The tiny preset at the critic's 128 x 128, generated once per session."""
    from grasp_env.dataset.runner import generate_dataset

    root = tmp_path_factory.mktemp("critic_data")
    preset = root / "critic_tiny.json"
    preset.write_text(json.dumps(CRITIC_TINY))
    out = root / "ds"
    generate_dataset(preset, out, workers=1, progress=False)
    return out


@pytest.fixture(scope="session")
def diverse_small_dataset(tmp_path_factory):
    """The shipped ``diverse-small`` preset (three diverse-train objects), generated once."""
    from grasp_env.dataset.runner import generate_dataset

    out = tmp_path_factory.mktemp("diverse_small") / "ds"
    generate_dataset("diverse-small", out, workers=1, progress=False)
    return out


@pytest.fixture(scope="session")
def clutter_small(tmp_path_factory):
    """The shipped clutter-small preset, generated once, uninterrupted, on one worker."""
    from grasp_env.dataset.runner import generate_dataset

    out = tmp_path_factory.mktemp("clutter_small") / "ds"
    generate_dataset("clutter-small", out, workers=1, progress=False)
    return out
