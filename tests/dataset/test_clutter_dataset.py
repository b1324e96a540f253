"""The clutter dataset: clutter-small generates, resumes byte for byte, verifies, holds training
objects only, and its labels are what a trial in the rebuilt scene gives again."""

import contextlib
import os
import shutil
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

from grasp_env.dataset.clutter import SEARCH_SCALE, clutter_scene
from grasp_env.dataset.clutter_spec import CLUTTER_SCENES, MAX_CLUTTER_OBJECTS, ClutterSpec
from grasp_env.dataset.generate import NO_SCALE, reshoot_unit
from grasp_env.dataset.presets import PRESET_NAMES, DatasetPreset, load_preset
from grasp_env.dataset.reader import build_index
from grasp_env.dataset.runner import KILL_HOOK_ENV, generate_dataset
from grasp_env.dataset.storage import load_shard, read_manifest
from grasp_env.dataset.units import (
    CLUTTER_OBJECT,
    clutter_objects,
    expected_grasps,
    plan_units,
    unit_objects,
    unit_pool,
)
from grasp_env.dataset.verify import verify_dataset
from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES, MAX_OBJECTS
from grasp_env.envs.clutter_scenes import SCENES
from grasp_env.objects import TRAINING_SPLITS, list_objects
from grasp_env.outcomes import OUTCOMES

CLUTTER_SMALL_DIGEST = "f9bc08bf8e458910f21bf73fe32ed1ca057c235e293edae58481bdf3294b127e"
TRAINING = {n for split in TRAINING_SPLITS for n in list_objects(split=split)}
NOT_TRAINING = {n for split in ("test", "diverse-test", "eval-only") for n in list_objects(split)}


def _shards(root):
    return {p.name: p.read_bytes() for p in sorted((root / "shards").glob("*.h5"))}


def _run_cli(preset, out, kill_after=None, timeout=300):
    """The CLI's generate on one worker, killed by its own hook after ``kill_after``."""
    cmd = [sys.executable, "-m", "vrgrasp.cli", "dataset", "generate", "--preset", preset]
    cmd += ["--out", str(out), "--workers", "1", "--quiet"]
    env = {k: v for k, v in os.environ.items() if k != KILL_HOOK_ENV}
    if kill_after is not None:
        env[KILL_HOOK_ENV] = kill_after
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env
    )
    try:
        return proc.wait(timeout=timeout)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


# -- the presets, planned (no simulation) ------------------------------------------------------
def test_the_clutter_presets_are_shipped_and_draw_training_objects_only():
    assert {"clutter", "clutter-small"} <= set(PRESET_NAMES)
    assert CLUTTER_SCENES == SCENES and MAX_CLUTTER_OBJECTS == MAX_OBJECTS
    assert CLUTTER_OUTCOMES[: len(OUTCOMES)] == OUTCOMES and CLUTTER_OUTCOMES[4] == "multiple"
    full = load_preset("clutter")
    pool = clutter_objects(full)
    assert set(pool) == TRAINING and len(pool) == 80 + 1224
    units = plan_units(full)
    assert len(units) == full.clutter.units == 220
    assert [u.style for u in units[:4]] == ["packed", "pile", "packed", "pile"]
    assert {(u.object, u.category, u.split) for u in units} == {
        (CLUTTER_OBJECT, "clutter", "train")
    }
    pools = [unit_pool(full, u) for u in units]
    m = full.clutter.objects_per_unit
    assert all(len(p) == m and len(set(p)) == m for p in pools)
    covered = set().union(*pools)
    assert covered == TRAINING and not covered & NOT_TRAINING  # every training object, no other
    assert unit_objects(full, units[:2]) == sorted(set(pools[0]) | set(pools[1]))
    assert expected_grasps(full, units[0]) == 8 * 5 * 31
    small = load_preset("clutter-small")
    assert set(clutter_objects(small)) <= TRAINING
    assert unit_pool(small, plan_units(small)[0]) == sorted(small.objects)  # whole pool


def test_a_clutter_preset_with_a_test_object_is_refused():
    preset = DatasetPreset(objects=("mug_00", "mug_01", "kuka_010"), clutter=ClutterSpec())
    with pytest.raises(ValueError, match=r"training objects.*'mug_01', 'kuka_010'"):
        plan_units(preset)


def test_clutter_spec_round_trips_and_refuses_bad_values():
    preset = load_preset("clutter-small")
    again = DatasetPreset.from_dict(preset.to_dict())
    assert again == preset and isinstance(again.clutter, ClutterSpec)
    assert load_preset("clutter-small", master_seed=3).clutter == preset.clutter
    for bad in (
        {"scenes": ["heap"]},
        {"scenes": ["pile", "pile"]},
        {"scenes": []},
        {"num_objects": 0},
        {"num_objects": 11},
        {"units": 0},
        {"objects_per_unit": -1},
        {"scene": "pile"},
    ):
        with pytest.raises(ValueError, match="lutter"):
            DatasetPreset.from_dict({"clutter": bad})


# -- clutter-small, generated -----------------------------------------------------------------
def test_clutter_small_generates_its_digest_with_the_readers_layout(clutter_small):
    manifest = read_manifest(clutter_small)
    assert manifest["complete"] and manifest["n_units"] == 4
    assert manifest["digest"] == CLUTTER_SMALL_DIGEST
    names = sorted(e["file"] for e in manifest["units"].values())
    assert names == [
        "shards/unit_00000_clutter_packed.h5",
        "shards/unit_00001_clutter_pile.h5",
        "shards/unit_00002_clutter_packed.h5",
        "shards/unit_00003_clutter_pile.h5",
    ]
    index = build_index(clutter_small)  # the single-object reader reads it
    assert len(index.row) == manifest["totals"]["n_grasps"] > 0
    assert {e["category"] for e in manifest["units"].values()} == {"clutter"}


def test_clutter_small_shards_hold_consistent_scenes_grasps_and_views(clutter_small):
    preset = load_preset("clutter-small")
    seen_names = set()
    for path in sorted((clutter_small / "shards").glob("*.h5")):
        shard = load_shard(path)
        views, scenes, grasps = shard["views"], shard["scenes"], shard["grasps"]
        s = len(scenes["attempt"])
        assert scenes["object_pose"].shape == (s, 7) and np.all(scenes["placement"] == 0)
        assert np.all(scenes["n_objects"] == np.bincount(scenes["obj_scene"], minlength=s))
        names = [n.decode() for n in scenes["obj_name"]]
        seen_names |= set(names)
        # Views: every elevation, the segmentation's ids are the scene's objects, mask = any.
        assert len(views["scene"]) == s * len(preset.elevations_deg)
        assert views["segmentation"].shape == views["mask"].shape == (len(views["scene"]), 64, 64)
        assert np.array_equal(views["mask"], (views["segmentation"] > 0).astype(np.uint8))
        for v, scene in enumerate(views["scene"]):
            ids = set(np.unique(views["segmentation"][v]).tolist()) - {0}
            assert ids and ids <= set(scenes["obj_id"][scenes["obj_scene"] == scene].tolist())
        # Grasps: one target per grasp, the object row it was made for; labels consistent.
        row = grasps["demo"]
        assert np.array_equal(grasps["target"], scenes["obj_id"][row])
        assert np.array_equal(grasps["scene"], scenes["obj_scene"][row])
        searched = grasps["searched"]
        assert np.all(scenes["obj_has_demo"][row[~searched]])
        assert np.all(grasps["outcome"] < len(CLUTTER_OUTCOMES))
        assert np.array_equal(grasps["success"], grasps["outcome"] == 0)
        counts = np.array([bin(int(m)).count("1") for m in grasps["lifted"]])
        assert np.array_equal(counts, grasps["lifted_count"])
        assert np.array_equal(grasps["success"], counts == 1)
        assert np.all((grasps["outcome"] == 4) == (counts >= 2))
        # Each demonstration lifted exactly its target; its perturbations follow it.
        demos = np.flatnonzero(grasps["is_demo"])
        assert len(demos) == int(scenes["obj_has_demo"].sum())
        assert np.all(grasps["lifted"][demos] == 1 << (grasps["target"][demos] - 1))
        assert np.all(grasps["perturb_scale"][demos] == NO_SCALE)
        assert np.allclose(grasps["pose"][demos], scenes["obj_demo_pose"][row[demos]])
        # Every try of the demonstrator is stored: those before the demonstration, labelled.
        tries = scenes["obj_demo_tries"]
        assert np.array_equal(
            np.bincount(row[searched], minlength=len(tries)), tries - scenes["obj_has_demo"]
        )
        assert np.all(grasps["perturb_scale"][searched] == SEARCH_SCALE)
        assert not np.any(grasps["is_demo"] & searched)
        assert not np.any(grasps["lifted"][searched] == 1 << (grasps["target"][searched] - 1))
        assert len(grasps["success"]) == tries.sum() + len(demos) * preset.grasps_per_demo
    assert seen_names <= set(preset.objects) <= TRAINING and not seen_names & NOT_TRAINING


def test_clutter_labels_agree_with_a_trial_in_the_rebuilt_scene(clutter_small):
    preset = load_preset("clutter-small")
    units = plan_units(preset)
    checked = set()
    for unit in units[:2]:  # a packed and a pile scene
        name = f"unit_{unit.unit_id:05d}_clutter_{unit.style}.h5"
        shard = load_shard(clutter_small / "shards" / name)
        grasps, scenes = shard["grasps"], shard["scenes"]
        with clutter_scene(preset, unit, 0, int(scenes["attempt"][0])) as scene:
            assert sorted(scene.names) == sorted(scenes["obj_id"][scenes["obj_scene"] == 0])
            rows = np.flatnonzero(grasps["scene"] == 0)
            # the first demonstration, and the first grasp of another outcome than its own
            other = next(r for r in rows if grasps["outcome"][r] != grasps["outcome"][rows[0]])
            pick = [rows[0], other]
            for r in pick:
                trial = scene.trial(grasps["pose"][r])
                mask = sum(1 << (sid - 1) for sid in trial.lifted)
                assert CLUTTER_OUTCOMES.index(trial.outcome) == grasps["outcome"][r]
                assert mask == grasps["lifted"][r]
                checked.add(trial.outcome)
    assert "success" in checked and len(checked) >= 2


def test_a_clutter_dataset_resumed_after_kills_is_byte_identical(clutter_small, tmp_path):
    out = tmp_path / "killed"
    # Killed right after the first shard is in place, before the manifest lists it ...
    assert _run_cli("clutter-small", out, kill_after="1") == -signal.SIGKILL
    assert read_manifest(out)["units"] == {}
    assert len(list((out / "shards").glob("unit_*.h5"))) == 1
    # ... then after the manifest lists the second unit of the next run ...
    assert _run_cli("clutter-small", out, kill_after="1:listed") == -signal.SIGKILL
    assert len(read_manifest(out)["units"]) == 2
    # ... then resumed to the end.
    assert _run_cli("clutter-small", out) == 0
    assert read_manifest(out)["digest"] == CLUTTER_SMALL_DIGEST
    assert _shards(out) == _shards(clutter_small)
    assert verify_dataset(out)["ok"]


def test_verify_passes_and_names_a_corrupted_clutter_shard(clutter_small, tmp_path):
    report = verify_dataset(clutter_small)
    assert report["ok"] and report["errors"] == [] and report["digest"] == CLUTTER_SMALL_DIGEST
    assert report["units"] == 4 and report["splits"]["train"]["units"] == 4
    copy = tmp_path / "copy"
    shutil.copytree(clutter_small, copy)
    shard = copy / "shards" / "unit_00001_clutter_pile.h5"
    with h5py.File(shard, "r") as f:
        chunk = f["views/segmentation"].id.get_chunk_info(0)
    data = bytearray(shard.read_bytes())
    data[chunk.byte_offset + 100] ^= 0xFF  # one pixel of the segmentation
    shard.write_bytes(bytes(data))
    report = verify_dataset(copy)
    assert not report["ok"] and any(shard.name in e for e in report["errors"])


def test_a_clutter_dataset_is_not_reshot(clutter_small):
    preset = load_preset("clutter-small")
    unit = plan_units(preset)[0]
    source = load_shard(clutter_small / "shards" / "unit_00000_clutter_packed.h5")
    with pytest.raises(ValueError, match="clutter"):
        reshoot_unit(preset, unit, source, views_seed=0)


def test_the_ray_backend_makes_the_same_clutter_shards(clutter_small, tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        result = generate_dataset(
            "clutter-small", tmp_path / "ray", workers=2, backend="ray", progress=False
        )
    finally:
        ray.shutdown()
    assert result["complete"] and result["digest"] == CLUTTER_SMALL_DIGEST
    assert _shards(tmp_path / "ray") == _shards(clutter_small)
