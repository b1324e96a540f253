import json

import pytest

from grasp_env.camera import CameraConfig
from grasp_env.dataset.presets import DatasetPreset, load_preset
from grasp_env.dataset.runner import preset_digest
from grasp_env.dataset.units import expected_grasps, plan_units, scene_rng, unit_rng
from grasp_env.gripper import GripperConfig
from grasp_env.objects import list_objects


def _total(preset):
    return sum(expected_grasps(preset, u) for u in plan_units(preset))


def test_full_preset_has_150k_grasps_over_all_101_objects():
    full = load_preset("full")
    units = plan_units(full)
    assert {u.object for u in units} == set(list_objects())
    assert len({u.object for u in units if u.split == "test"}) == 21
    assert _total(full) >= 150_000
    assert full.test_grasps_per_demo == 100 and full.test_successes_per_demo == 50


def test_small_preset_is_a_few_thousand_grasps_on_a_few_objects():
    small = load_preset("small")
    assert 3 <= len(small.objects) <= 5
    assert 1000 <= _total(small) <= 5000
    assert {u.split for u in plan_units(small)} == {"train", "test"}


def test_units_are_in_canonical_order_with_their_own_seeds():
    preset = load_preset("small")
    units = plan_units(preset)
    assert [u.unit_id for u in units] == list(range(len(units)))
    keys = [(u.object, preset.styles.index(u.style)) for u in units]
    assert keys == sorted(keys)
    assert unit_rng(0, 3).random() == unit_rng(0, 3).random() != unit_rng(0, 4).random()
    assert scene_rng(0, 3, 0).random() != scene_rng(0, 3, 1).random()


def test_user_json_and_overrides(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"name": "mine", "objects": ["mug_00"], "styles": ["rim"]}))
    preset = load_preset(path, master_seed=7)
    assert preset.name == "mine" and preset.master_seed == 7 and preset.styles == ("rim",)
    assert load_preset(preset) == preset


@pytest.mark.parametrize(
    "change, match",
    [
        ({"bogus": 1}, "unknown preset key"),
        ({"styles": ["karate"]}, "styles"),
        ({"test_successes_per_demo": 101}, "test_successes_per_demo"),
        ({"views_per_elevation": 0}, r"views_per_elevation must be an int >= 1, got 0"),
        ({"image_width": 64.0}, r"image_width must be an int >= 1, got 64.0"),
        ({"master_seed": -1}, r"master_seed must be an int >= 0, got -1"),
        ({"gripper": {"max_opening": 0.05}}, "max_opening must be in"),
        ({"gripper": {"pad_length": 0.02}}, "unknown GripperConfig key"),
        ({"gripper": 0.11}, "gripper must be a GripperConfig"),
        ({"perturbation_scales": []}, "perturbation_scales"),
        ({"elevations_deg": [95]}, "elevations_deg"),
        ({"protocol": "slowest"}, "protocol"),
    ],
)
def test_bad_presets_raise_value_error(change, match):
    with pytest.raises(ValueError, match=match):
        DatasetPreset.from_dict({"name": "bad", **change})


def test_unknown_preset_name_and_object():
    with pytest.raises(ValueError, match="small"):
        load_preset("medium")
    with pytest.raises(ValueError, match="JSON file"):
        load_preset("x" * 5000)  # too long to be a path: still a ValueError
    with pytest.raises(ValueError, match="mug_3"):
        plan_units(DatasetPreset(objects=("mug_3",)))


def test_presets_carry_the_gripper_and_the_camera(tmp_path):
    small = load_preset("small")
    assert small.gripper == GripperConfig()  # not named in small.json: the default gripper
    assert small.camera == CameraConfig(width=128, height=128)
    path = tmp_path / "narrow.json"
    path.write_text(json.dumps({"name": "narrow", "gripper": {"max_opening": 0.06}}))
    narrow = load_preset(path)
    assert narrow.gripper == GripperConfig(max_opening=0.06)
    assert narrow.gripper.max_grasp_width == 0.045
    data = json.loads(json.dumps(narrow.to_dict()))
    assert data["gripper"]["max_opening"] == 0.06 and data["gripper"]["finger_length"] == 0.05
    assert DatasetPreset.from_dict(data) == narrow
    assert load_preset(small, gripper=GripperConfig(max_opening=0.15)).gripper.max_opening == 0.15
    wide = DatasetPreset(image_width=96, image_height=64, gripper=GripperConfig(max_opening=0.15))
    assert wide.camera.width == 96 and wide.camera.height == 64


def test_the_default_gripper_leaves_the_preset_digest_as_it_was():
    small = load_preset("small")
    # The digest every `small` dataset recorded before presets carried a gripper.
    assert preset_digest(small) == (
        "8b555f5f4a5ca51ab747f2e3a53b7a0aeaaac682244830e763c014f28a4d6ad3"
    )
    explicit = DatasetPreset.from_dict({**small.to_dict(), "gripper": GripperConfig().to_dict()})
    assert preset_digest(explicit) == preset_digest(small)
    other = load_preset(small, gripper=GripperConfig(max_opening=0.08))
    assert preset_digest(other) != preset_digest(small)
