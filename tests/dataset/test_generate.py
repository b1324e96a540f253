import json

import numpy as np
import pytest

from grasp_env.camera import CameraConfig
from grasp_env.dataset.presets import DatasetPreset
from grasp_env.dataset.runner import generate_dataset
from grasp_env.dataset.storage import load_shard, read_manifest
from grasp_env.dataset.units import plan_units
from grasp_env.dataset.verify import verify_dataset
from grasp_env.gripper import GripperConfig
from grasp_env.outcomes import OUTCOMES

TINY = {"demos_per_unit": 2, "grasps_per_demo": 8}  # as in conftest.TINY


def test_reference_dataset_is_complete_and_verifies(reference_dataset):
    report = verify_dataset(reference_dataset)
    assert report["ok"], report["errors"]
    assert report["complete"] and report["units"] == report["units_planned"] == 4
    assert report["grasps"] == sum(s["grasps"] for s in report["splits"].values())
    assert report["views"] == 4 * report["scenes"]  # 4 elevations x 1 azimuth


def test_shard_contents(reference_dataset):
    manifest = read_manifest(reference_dataset)
    entry = manifest["units"]["0"]  # bottle_00 / top_down: training
    shard = load_shard(reference_dataset / entry["file"])
    g, s, v = shard["grasps"], shard["scenes"], shard["views"]
    n_scenes = TINY["demos_per_unit"]
    assert len(s["object_pose"]) == n_scenes
    assert len(g["pose"]) == n_scenes * (TINY["grasps_per_demo"] + 1)
    assert g["pose"].dtype == np.float64 and g["pose"].shape[1] == 7
    assert g["is_demo"].sum() == n_scenes and g["success"][g["is_demo"]].all()
    assert set(np.unique(g["outcome"])) <= set(range(len(OUTCOMES)))
    assert np.array_equal(g["success"], g["outcome"] == 0)
    assert v["rgb"].shape == (4 * n_scenes, 48, 48, 3) and v["rgb"].dtype == np.uint8
    assert v["depth"].dtype == np.float32 and v["mask"].max() == 1
    assert sorted(set(v["elevation_deg"].tolist())) == [15.0, 30.0, 45.0, 60.0]
    assert v["view_matrix"].shape == (4 * n_scenes, 16)
    # Stored projection is the nominal one (principal point centred), not the shifted render one.
    assert np.allclose(v["projection_matrix"][:, 8:10], 0.0)
    assert abs(np.linalg.norm(s["placement"][:, :2], np.inf)) <= 0.03 + 1e-9
    attrs = shard["attrs"]
    assert attrs["object"] == "bottle_00" and attrs["split"] == "train"
    assert attrs["style"] == "top_down" and attrs["category"] == "bottle"


def test_test_split_is_exactly_balanced(reference_dataset):
    manifest = read_manifest(reference_dataset)
    test_entries = [e for e in manifest["units"].values() if e["split"] == "test"]
    assert test_entries
    n_demos = 0
    for entry in test_entries:
        g = load_shard(reference_dataset / entry["file"])["grasps"]
        assert not g["is_demo"].any()
        for demo in np.unique(g["demo"]):
            sel = g["demo"] == demo
            assert sel.sum() == 100 and g["success"][sel].sum() == 50
            n_demos += 1
    assert n_demos >= 1


def test_same_seed_same_bytes_other_seed_differs(
    tiny_preset_path, reference_dataset, tmp_path, shard_bytes
):
    again = generate_dataset(tiny_preset_path, tmp_path / "again", workers=2, progress=False)
    assert again["digest"] == read_manifest(reference_dataset)["digest"]
    assert shard_bytes(tmp_path / "again") == shard_bytes(reference_dataset)
    manifest_a = (tmp_path / "again" / "manifest.json").read_bytes()
    assert manifest_a == (reference_dataset / "manifest.json").read_bytes()
    other = generate_dataset(
        tiny_preset_path, tmp_path / "other", seed=1, workers=1, progress=False, unit_ids=[0]
    )
    assert other["units"]["0"]["content_digest"] != again["units"]["0"]["content_digest"]


def test_a_folder_of_another_dataset_is_refused(reference_dataset, tiny_preset_path, tmp_path):
    import shutil

    import pytest

    shutil.copytree(reference_dataset, tmp_path / "ds")
    with pytest.raises(ValueError, match="another preset or seed"):
        generate_dataset(tiny_preset_path, tmp_path / "ds", seed=5, progress=False)


def test_manifest_records_the_gripper_and_the_camera(reference_dataset, tmp_path):
    manifest = read_manifest(reference_dataset)
    assert manifest["gripper"] == GripperConfig().to_dict()
    assert manifest["camera"] == CameraConfig(width=48, height=48).to_dict()
    assert GripperConfig.from_dict(manifest["gripper"]) == GripperConfig()
    assert CameraConfig.from_dict(manifest["camera"]).width == 48
    # A manifest whose record disagrees with its preset does not verify.
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "shards").symlink_to(reference_dataset / "shards")
    manifest["gripper"]["max_opening"] = 0.08
    (copy / "manifest.json").write_text(json.dumps(manifest))
    report = verify_dataset(copy)
    assert not report["ok"] and "gripper record differs" in report["errors"][0]


def test_a_unit_with_a_6_cm_gripper(tiny_preset_dict):
    from grasp_env.dataset.generate import run_unit

    narrow = GripperConfig(max_opening=0.06)
    preset = DatasetPreset.from_dict(
        {**tiny_preset_dict, "demos_per_unit": 1, "grasps_per_demo": 4, "gripper": narrow.to_dict()}
    )
    assert preset.gripper == narrow
    unit = plan_units(preset)[0]  # bottle_00 / top_down: its neck fits between 6 cm jaws
    data = run_unit(preset, unit, preset.master_seed)
    g = data.grasps
    assert len(data.scenes["object_pose"]) == 1 and g["is_demo"].sum() == 1
    assert g["success"][g["is_demo"]].all()
    opened = g["preshape_opening_m"][g["outcome"] != OUTCOMES.index("collision")]
    assert opened.size and opened.max() <= 0.06 + 1e-6


def test_a_unit_rendered_under_camera_ranges(tiny_preset_dict):
    from grasp_env.camera import CameraRanges, intrinsic_cv
    from grasp_env.dataset.generate import run_unit
    from grasp_env.dataset.runner import preset_digest

    ranges = CameraRanges(distance=(0.4, 0.8), fov_deg=(35.0, 70.0), aim_offset=0.02)
    base = {**tiny_preset_dict, "demos_per_unit": 1, "grasps_per_demo": 2}
    preset = DatasetPreset.from_dict({**base, "camera_ranges": ranges.to_dict()})
    plain = DatasetPreset.from_dict(base)
    assert preset.camera_ranges == ranges and plain.camera_ranges is None
    assert preset_digest(preset) != preset_digest(plain)
    unit = plan_units(preset)[0]
    data = run_unit(preset, unit, preset.master_seed)
    views = data.views
    fy = np.array([intrinsic_cv(p, 128, 128)[1, 1] for p in views["projection_matrix"]])
    fov = np.degrees(2 * np.arctan(64.0 / fy))
    assert ((fov > 35.0 - 1e-3) & (fov < 70.0 + 1e-3)).all() and np.ptp(fov) > 1.0
    assert all(m.sum() > 20 for m in views["mask"])  # every view still shows the object
    np.testing.assert_allclose(sorted(set(views["elevation_deg"])), preset.elevations_deg)
    with pytest.raises(ValueError, match="camera_ranges.distance"):
        DatasetPreset(camera_ranges=CameraRanges(distance=(0.05, 0.8)))
