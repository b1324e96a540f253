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


def _tiny_scenes(n_grasps=2):
    """One scene, one 64 x 64 view, `n_grasps` grasps (zeros where the values do not matter)."""
    import torch

    from critic.data import SceneSet

    return SceneSet(
        rgb=torch.zeros(1, 3, 64, 64, dtype=torch.uint8),
        depth=torch.zeros(1, 64, 64, dtype=torch.float16),
        mask=torch.zeros(1, 64, 64, dtype=torch.uint8),
        view_matrix=torch.zeros(1, 16),
        projection_matrix=torch.zeros(1, 16),
        view_elevation=torch.full((1,), 30.0),
        view_scene=torch.zeros(1, dtype=torch.int64),
        scene_object=torch.zeros(1, dtype=torch.int64),
        scene_pose=torch.zeros(1, 7, dtype=torch.float64),
        grasp_pose=torch.zeros(n_grasps, 7),
        grasp_success=torch.ones(n_grasps),
        grasp_scene=torch.zeros(n_grasps, dtype=torch.int64),
        grasp_outcome=torch.zeros(n_grasps, dtype=torch.int64),
        grasp_perturb_m=torch.zeros(n_grasps),
        grasp_perturb_deg=torch.zeros(n_grasps),
        objects=["mug_00"],
        categories=["mug"],
        width=128,
        height=128,
        digest="0" * 64,
    )


@pytest.mark.parametrize("name", ["../outside", "sub/part", "/tmp/part", "..", "", "a\\b"])
def test_add_scene_part_refuses_a_name_that_leaves_the_folder(tmp_path, name):
    from critic.data import add_scene_part

    folder = tmp_path / "folder"
    with pytest.raises(ValueError, match="add_scene_part's name must be a plain file name"):
        add_scene_part(folder, name, _tiny_scenes())
    assert not (tmp_path / "outside.pt").exists() and not list(tmp_path.rglob("*.pt"))


def test_a_scene_folder_whose_manifest_points_outside_it_is_refused(tmp_path):
    import json

    from critic.data import (
        SCENE_FOLDER_MANIFEST,
        add_scene_part,
        load_scene_folder,
        save_scenes,
        scene_folder_parts,
    )

    folder = tmp_path / "folder"
    digest = add_scene_part(folder, "part-0", _tiny_scenes(2))
    loaded = load_scene_folder(folder)
    assert loaded.n_scenes == 1 and len(loaded.grasp_pose) == 2
    # A part file outside the folder, its sha256 recorded as the manifest's writer would.
    outside = save_scenes(_tiny_scenes(5), tmp_path / "outside.pt")
    path = folder / SCENE_FOLDER_MANIFEST
    manifest = json.loads(path.read_text())
    for name, file, sha in (("part-0", "../outside.pt", outside), ("../x", "part-0.pt", digest)):
        bad = json.loads(json.dumps(manifest))
        bad["parts"] = {name: {**manifest["parts"]["part-0"], "file": file, "sha256": sha}}
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError, match="must be plain file names in the folder"):
            load_scene_folder(folder)
        with pytest.raises(ValueError, match="must be plain file names in the folder"):
            scene_folder_parts(folder)
        with pytest.raises(ValueError, match="must be plain file names in the folder"):
            add_scene_part(folder, "part-1", _tiny_scenes())
    path.write_text(json.dumps({**manifest, "parts": []}))
    with pytest.raises(ValueError, match="parts and meta must be JSON objects"):
        load_scene_folder(folder)
