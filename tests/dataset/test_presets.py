import json

import pytest

from grasp_env.dataset.presets import DatasetPreset, load_preset
from grasp_env.dataset.units import expected_grasps, plan_units, scene_rng, unit_rng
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
        ({"views_per_elevation": 0}, "views_per_elevation"),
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
    with pytest.raises(ValueError, match="mug_3"):
        plan_units(DatasetPreset(objects=("mug_3",)))
