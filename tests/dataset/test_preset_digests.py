"""The shipped presets still make the data they made: pinned digests (tableware, clutter)."""

import pytest

from grasp_env.dataset.runner import generate_dataset
from grasp_env.dataset.storage import read_manifest

SMALL_DIGEST = "32a89874c461c75ff30dc39ce453ea034ac368cd2d27d828a9fb4fbddec987b7"
# unit 3 of `small`: bowl_01 / top_down, a training unit (5 scenes, 155 grasps, 111 successes).
SMALL_UNIT_3 = {
    "content_digest": "b07c9fd8944d9394a49b64b3e55342d4bdb0a4421f8bd7db893cd74c98f77096",
    "sha256": "5351d43e11d93a52bb0f114624aa65952d9f553538e8e73adbfbc85278f15670",
    "n_grasps": 155,
    "n_success": 111,
}
# `clutter-small`'s whole digest is pinned in test_clutter_dataset.py (its session dataset).
# unit 1 of `clutter-small`: a pile of 3 objects (1 scene, 2 demonstrations, 51 grasps: 41 of
# them the demonstrator's tries).
CLUTTER_SMALL_UNIT_1 = {
    "content_digest": "4ec7f1590e2b005aa17541346cb2583dfdab2e36f758e33b773112aa03a090ae",
    "sha256": "9f7d1166e9854ca2f38b1d78e5b0ec3fe3a7247d5126db22a7f2f04a54aeca3f",
    "n_grasps": 51,
    "n_success": 8,
}


def test_a_unit_of_the_small_preset_is_byte_identical(tmp_path):
    result = generate_dataset("small", tmp_path / "small", unit_ids=[3], progress=False)
    entry = result["units"]["3"]
    assert {k: entry[k] for k in SMALL_UNIT_3} == SMALL_UNIT_3


@pytest.mark.slow
def test_the_small_preset_keeps_its_digest(tmp_path):
    result = generate_dataset("small", tmp_path / "small", workers=2, progress=False)
    assert result["complete"] and result["digest"] == SMALL_DIGEST
    assert read_manifest(tmp_path / "small")["digest"] == SMALL_DIGEST


def test_a_unit_of_the_clutter_small_preset_is_byte_identical(tmp_path):
    result = generate_dataset("clutter-small", tmp_path / "cs", unit_ids=[1], progress=False)
    entry = result["units"]["1"]
    assert {k: entry[k] for k in CLUTTER_SMALL_UNIT_1} == CLUTTER_SMALL_UNIT_1
