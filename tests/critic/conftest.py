"""Fixtures: the tiny dataset packed (`tests/conftest.py` makes it) and a small trained critic."""

import pytest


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
                shape_checkpoint=shape if kind == "geometry-aware" else None,
                log_every=1,
                validation_objects=("mug_00",),
                val_every=3,
                model=OutcomeConfig(kind=kind),
            ),
            progress=False,
        )["checkpoint"]
    return out
