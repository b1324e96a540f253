"""Failure mining: labels are the simulator's, parts resume identically, damage is detected."""

import json

import numpy as np
import pytest

from agents.cem import CEMConfig, CEMPlanner
from agents.mining import MiningConfig, mine, mine_scene, summarize_mining

torch = pytest.importorskip("torch")

SMALL_CEM = CEMConfig(
    initial_samples=60,
    samples_per_iteration=30,
    iterations=1,
    robust_candidates=4,
    robust_samples=4,
)


def _config(**kw):
    return MiningConfig(scenes=2, grasps_per_scene=4, part_scenes=1, seed=5, cem=SMALL_CEM, **kw)


@pytest.fixture(scope="module")
def mined(tmp_path_factory):
    out = tmp_path_factory.mktemp("mined") / "baseline"
    summary = mine("baseline", out, _config(), progress=False)
    return out, summary


def test_mined_scenes_hold_the_searchs_best_poses_labelled_by_the_simulator(mined, env):
    from critic.data import load_scene_folder
    from grasp_env.objects import VALIDATION_OBJECTS

    out, summary = mined
    scenes = load_scene_folder(out)
    assert summary["scenes"] == scenes.n_scenes == 2 and summary["parts"] == 2
    assert len(scenes.grasp_pose) == summary["candidates"] == 8
    assert scenes.rgb.shape == (2, 3, 64, 64) and len(scenes.view_scene) == 2
    assert set(scenes.view_elevation.tolist()) <= {15.0, 45.0}
    assert not set(scenes.objects) & set(VALIDATION_OBJECTS)
    assert summary["candidate_success"] == pytest.approx(float(scenes.grasp_success.mean()))
    # The labels are the simulator's: re-run the first scene's poses from its seed.
    episode = _config().episodes()[0]
    import critic

    again = mine_scene(env, CEMPlanner(critic.load("baseline"), SMALL_CEM), episode, 4)
    first = scenes.grasps_of(0)
    np.testing.assert_allclose(scenes.grasp_pose[first].numpy(), again["poses"], atol=1e-6)
    np.testing.assert_array_equal(scenes.grasp_success[first].numpy() > 0.5, again["success"])


def test_a_killed_run_resumes_to_the_same_parts(mined, tmp_path):
    out, _ = mined
    original = json.loads((out / "scenes.json").read_text())["parts"]
    copy = tmp_path / "resumed"
    mine("baseline", copy, _config(), progress=False)
    manifest = json.loads((copy / "scenes.json").read_text())
    del manifest["parts"]["part-00001"]  # as if killed while writing the second part
    (copy / "scenes.json").write_text(json.dumps(manifest))
    (copy / "part-00001.pt").unlink()
    summary = mine("baseline", copy, _config(), progress=False)
    resumed = json.loads((copy / "scenes.json").read_text())["parts"]
    assert {k: v["sha256"] for k, v in resumed.items()} == {
        k: v["sha256"] for k, v in original.items()
    }
    assert summary == {**summarize_mining(out), "folder": str(copy)}


def test_damage_and_another_configuration_are_refused(mined, tmp_path):
    import shutil

    from critic.data import load_scene_folder

    out, _ = mined
    with pytest.raises(ValueError, match="another critic or configuration"):
        mine("baseline", out, _config(exclude_objects=()), progress=False)
    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    part = damaged / "part-00000.pt"
    data = bytearray(part.read_bytes())
    data[len(data) // 2] ^= 0xFF
    part.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="part-00000.pt is corrupt"):
        load_scene_folder(damaged)


def test_mining_config_rejects_bad_values():
    with pytest.raises(ValueError, match="scenes"):
        MiningConfig(scenes=0)
    with pytest.raises(ValueError, match="robust_candidates"):
        MiningConfig(grasps_per_scene=32)
