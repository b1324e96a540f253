"""The critic's packing reads a diverse dataset, its categories after the tableware's."""

import pytest

from critic.data import ALL_CATEGORIES, category_index, pack_scenes
from grasp_env.objects import CATEGORIES


def test_diverse_training_scenes_pack_with_their_categories(diverse_small_dataset):
    scenes = pack_scenes(diverse_small_dataset, "train", (15.0, 45.0), cache=False, progress=False)
    assert scenes.objects == ["box_001", "cylinder_001", "kuka_001"]
    assert scenes.categories == ["box", "cylinder", "kuka"]
    assert scenes.n_scenes == 18  # 3 objects x 3 styles x 2 demonstrations
    assert len(scenes.grasp_pose) == 162 and len(scenes.rgb) == 18 * 2  # 2 of 4 elevations
    assert tuple(scenes.rgb.shape[1:]) == (3, 64, 64)
    cats = scenes.scene_category()
    expected = [category_index(c) for c in ("box", "cylinder", "kuka")]
    assert sorted(set(cats.tolist())) == expected
    assert all(ALL_CATEGORIES[i] not in CATEGORIES for i in expected)
    assert ALL_CATEGORIES[: len(CATEGORIES)] == CATEGORIES  # Tables I/II keep their indices
    exact = pack_scenes(diverse_small_dataset, "diverse-train", cache=False, progress=False)
    assert exact.n_scenes == 18 and exact.digest == scenes.digest


def test_a_diverse_dataset_has_no_novel_tableware_scenes(diverse_small_dataset):
    with pytest.raises(ValueError, match="no 'test' units"):
        pack_scenes(diverse_small_dataset, "test", cache=False, progress=False)
    with pytest.raises(ValueError, match="split must be one of"):
        pack_scenes(diverse_small_dataset, "validation", cache=False, progress=False)
