"""Fixtures: a tiny preset (seconds to generate) and one reference dataset per session."""

import json
import shutil

import pytest

TINY = {
    "name": "tiny",
    "objects": ["bottle_00", "bottle_06"],  # one training, one novel object
    "styles": ["top_down", "side"],
    "demos_per_unit": 2,
    "test_demos_per_unit": 1,
    "grasps_per_demo": 8,
    "views_per_elevation": 1,
    "image_width": 48,
    "image_height": 48,
    "candidate_samples": 800,
}


@pytest.fixture
def tiny_preset_dict():
    """The tiny preset as a dict (a copy)."""
    return json.loads(json.dumps(TINY))


@pytest.fixture(scope="session")
def tiny_preset_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("preset") / "tiny.json"
    path.write_text(json.dumps(TINY))
    return path


@pytest.fixture(scope="session")
def reference_dataset(tiny_preset_path, tmp_path_factory):
    """The tiny preset generated once, uninterrupted, on one in-process worker."""
    from grasp_env.dataset.runner import generate_dataset

    out = tmp_path_factory.mktemp("reference") / "ds"
    generate_dataset(tiny_preset_path, out, workers=1, progress=False)
    return out


@pytest.fixture
def dataset_copy(reference_dataset, tmp_path):
    """A private copy of the reference dataset, free to damage."""
    out = tmp_path / "copy"
    shutil.copytree(reference_dataset, out)
    return out


def _shard_bytes(root):
    return {p.name: p.read_bytes() for p in sorted((root / "shards").glob("*.h5"))}


@pytest.fixture
def shard_bytes():
    """{file name: bytes} of a dataset's shards."""
    return _shard_bytes
