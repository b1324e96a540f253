"""Mining beyond the tableware: diverse-train objects, never test or validation ones."""

import json

import pytest

from agents.cem import CEMConfig
from agents.mining import MiningConfig, json_ready, mine
from grasp_env.objects import DIVERSE_VALIDATION_OBJECTS, VALIDATION_OBJECTS, split_of

torch = pytest.importorskip("torch")

SMALL_CEM = CEMConfig(
    initial_samples=60,
    samples_per_iteration=30,
    iterations=1,
    robust_candidates=4,
    robust_samples=4,
)


def test_mining_both_training_splits_draws_from_both_and_holds_validation_out():
    config = MiningConfig(scenes=2000, splits=("train", "diverse-train"), seed=3)
    objects = {e.object for e in config.episodes()}
    splits = {split_of(name) for name in objects}
    assert splits == {"train", "diverse-train"}
    assert not objects & {*VALIDATION_OBJECTS, *DIVERSE_VALIDATION_OBJECTS}
    assert len(objects) > 1000  # 80 - 7 tableware and 1,224 - 67 diverse objects to draw from
    tableware = MiningConfig(scenes=50, seed=3).episodes()
    assert {split_of(e.object) for e in tableware} == {"train"}


@pytest.mark.parametrize(
    "splits", [("test",), ("diverse-test",), ("eval-only",), (), ("train",) * 2]
)
def test_only_training_splits_are_mined(splits):
    with pytest.raises(ValueError, match="only training objects"):
        MiningConfig(splits=splits)


def test_a_diverse_scene_is_mined_and_a_folder_from_before_splits_resumes(tmp_path):
    from critic.data import load_scene_folder

    config = MiningConfig(
        scenes=1,
        grasps_per_scene=4,
        part_scenes=1,
        seed=5,
        cem=SMALL_CEM,
        splits=("diverse-train",),
    )
    out = tmp_path / "diverse"
    summary = mine("baseline", out, config, progress=False)
    scenes = load_scene_folder(out)
    assert summary["scenes"] == scenes.n_scenes == 1 and len(scenes.grasp_pose) == 4
    assert split_of(scenes.objects[0]) == "diverse-train"
    # A tableware folder mined before `splits` existed records no `splits` fields: it resumes.
    old = MiningConfig(scenes=1, grasps_per_scene=4, part_scenes=1, seed=5, cem=SMALL_CEM)
    tableware = tmp_path / "tableware"
    mine("baseline", tableware, old, progress=False)
    manifest = json.loads((tableware / "scenes.json").read_text())
    for key in ("splits", "exclude_diverse_objects"):
        del manifest["meta"]["config"][key]
    (tableware / "scenes.json").write_text(json.dumps(manifest))
    assert mine("baseline", tableware, old, progress=False)["scenes"] == 1
    with pytest.raises(ValueError, match="another critic or configuration"):
        mine("baseline", tableware, config, progress=False)
    assert json_ready(("a", ("b",))) == ["a", ["b"]]
