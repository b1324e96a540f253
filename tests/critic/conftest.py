"""Fixtures: a tiny 128 x 128 dataset (seconds to generate) and a small trained critic."""

import json

import pytest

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
def train_scenes(critic_dataset):
    from critic.data import pack_scenes

    return pack_scenes(critic_dataset, "train", (15.0, 45.0), progress=False)


@pytest.fixture(scope="session")
def trained_runs(critic_dataset, tmp_path_factory):
    """A few steps of each stage on the tiny dataset: {"shape", "baseline", "ga"} checkpoints."""
    from critic.models import OutcomeConfig
    from critic.train import OutcomeTrainConfig, ShapeTrainConfig, train_outcome, train_shape

    runs = tmp_path_factory.mktemp("runs")
    shape = train_shape(
        ShapeTrainConfig(
            data=str(critic_dataset), out=str(runs / "shape"), steps=3, batch_scenes=2, log_every=1
        ),
        progress=False,
    )["checkpoint"]
    out = {"shape": shape}
    for kind, name in (("baseline", "baseline"), ("geometry-aware", "ga")):
        out[name] = train_outcome(
            OutcomeTrainConfig(
                data=str(critic_dataset),
                out=str(runs / name),
                steps=3,
                batch_scenes=2,
                grasps_per_scene=8,
                shape_checkpoint=shape,
                log_every=1,
                validation_objects=("mug_00",),
                val_every=3,
                model=OutcomeConfig(kind=kind),
            ),
            progress=False,
        )["checkpoint"]
    return out
