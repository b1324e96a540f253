"""The diverse presets: diverse-train objects only, the antipodal style, resume, readers."""

import contextlib
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_env.dataset.demonstrator import ANTIPODAL_FRICTION, STYLES, style_candidates
from grasp_env.dataset.generate import run_unit
from grasp_env.dataset.presets import PRESET_NAMES, load_preset
from grasp_env.dataset.reader import build_index
from grasp_env.dataset.runner import generate_dataset
from grasp_env.dataset.stats import dataset_stats
from grasp_env.dataset.storage import load_shard, read_manifest
from grasp_env.dataset.units import expected_grasps, plan_units, split_selection, unit_rng
from grasp_env.dataset.verify import verify_dataset
from grasp_env.gripper import GripperConfig
from grasp_env.objects import category_index, list_objects, load_mesh
from grasp_env.objects.diverse import kuka_number

DIVERSE_SMALL_DIGEST = "be55b40331fb70fed212453a571d1b46bbe59dbdf63af0c0aafdbb24cf573046"
# unit 24 of `diverse-test`: blob_042 / top_down, an evaluation unit (1 scene, 40 grasps, 20 won).
DIVERSE_TEST_UNIT_24 = {
    "object": "blob_042",
    "style": "top_down",
    "split": "diverse-test",
    "content_digest": "b24633c11b657aac4c648acb164d9716ea07fd8f0b3fca5bababd7ef4c96587c",
    "n_scenes": 1,
    "n_grasps": 40,
    "n_success": 20,
    "n_views": 4,
}


def test_diverse_presets_hold_only_diverse_train_objects():
    diverse, small = load_preset("diverse"), load_preset("diverse-small")
    assert {"diverse", "diverse-small"} <= set(PRESET_NAMES)
    # Every diverse-train object (the families' and Kuka's random_urdfs not ending in 0).
    assert list(diverse.objects) == sorted(list_objects(split="diverse-train"))
    assert len(diverse.objects) == 1224
    for preset in (diverse, small):
        units = plan_units(preset)
        assert {u.split for u in units} == {"diverse-train"}
        assert not any(u.is_test for u in units)
        kuka = [kuka_number(u.object) for u in units if u.category == "kuka"]
        assert kuka and all(n % 10 != 0 for n in kuka)
        assert not set(preset.objects) & set(list_objects(split="diverse-test"))
        assert not set(preset.objects) & set(list_objects(split="eval-only"))
        assert "antipodal" in preset.styles
    assert diverse.styles == STYLES  # the five people's styles plus antipodal
    assert set(small.objects) < set(diverse.objects)
    assert len(plan_units(diverse)) == 1224 * 6
    assert sum(expected_grasps(diverse, u) for u in plan_units(diverse)) == 1224 * 6 * 30


def test_diverse_test_preset_holds_every_diverse_test_object_as_evaluation_units():
    preset = load_preset("diverse-test")
    assert "diverse-test" in PRESET_NAMES
    assert list(preset.objects) == sorted(list_objects(split="diverse-test"))
    assert len(preset.objects) == 185
    assert not set(preset.objects) & set(load_preset("diverse").objects)
    units = plan_units(preset)
    assert {u.split for u in units} == {"diverse-test"} and all(u.is_test for u in units)
    kuka = [kuka_number(u.object) for u in units if u.category == "kuka"]
    assert len(set(kuka)) == 100 and all(n % 10 == 0 for n in kuka)
    assert preset.styles == ("top_down", "side", "antipodal")
    assert len(units) == 185 * 3
    # The balanced evaluation sets: one demonstration of 40 grasps, 20 of them successes.
    assert (preset.test_demos_per_unit, preset.test_grasps_per_demo) == (1, 40)
    assert preset.test_successes_per_demo == 20 and preset.views_per_scene == 4
    assert sum(expected_grasps(preset, u) for u in units) == 185 * 3 * 40


def test_a_unit_of_the_diverse_test_preset_is_pinned(tmp_path):
    result = generate_dataset("diverse-test", tmp_path / "dt", unit_ids=[24], progress=False)
    entry = result["units"]["24"]
    assert {k: entry[k] for k in DIVERSE_TEST_UNIT_24} == DIVERSE_TEST_UNIT_24


def test_diverse_small_generates_and_verifies(diverse_small_dataset):
    report = verify_dataset(diverse_small_dataset)
    assert report["ok"], report["errors"]
    assert (
        report["complete"] and report["units"] == 9 and set(report["splits"]) == {"diverse-train"}
    )
    assert report["grasps"] == 9 * 2 * (8 + 1)  # every demonstration found
    assert report["views"] == 4 * report["scenes"]
    # Pinned: the preset's data must not change silently.
    assert report["digest"] == DIVERSE_SMALL_DIGEST
    manifest = read_manifest(diverse_small_dataset)
    cats = {e["object"]: e["category"] for e in manifest["units"].values()}
    assert cats == {"box_001": "box", "cylinder_001": "cylinder", "kuka_001": "kuka"}
    shard = load_shard(diverse_small_dataset / manifest["units"]["0"]["file"])
    assert shard["attrs"]["split"] == "diverse-train"
    assert shard["views"]["rgb"].shape[1:] == (128, 128, 3)


def _jaw_contact(mesh, centre, axis, side, reach):
    """Independent of grasp_env.grasps: every hit along the jaw's ray, the one nearest the jaw."""
    origin = centre + side * reach * axis
    hits, _, tri = mesh.ray.intersects_location(
        origin[None], -side * axis[None], multiple_hits=True
    )
    if len(hits) == 0:
        return None, None
    t = (hits - origin) @ (-side * axis)
    first = int(np.argmin(t))
    if t[first] > reach:  # past the centre: the jaw closes on air
        return None, None
    return hits[first], mesh.face_normals[tri[first]]


def _demo_candidate(cands, demo_obj: np.ndarray) -> int:
    """The candidate a demonstration was made from: same orientation, pulled back only."""
    rot = Rotation.from_quat(cands.grasps.quaternions)
    angle = (rot.inv() * Rotation.from_quat(demo_obj[3:])).magnitude()
    approach = cands.grasps.approaches
    back = np.einsum("ij,ij->i", cands.grasps.positions - demo_obj[:3], approach)
    rest = cands.grasps.positions - demo_obj[:3] - back[:, None] * approach
    ok = (angle < 1e-6) & (np.linalg.norm(rest, axis=1) < 1e-7) & (back > -1e-9) & (back < 0.05)
    assert np.count_nonzero(ok) >= 1
    return int(np.flatnonzero(ok)[0])


def test_antipodal_demonstrations_close_on_the_mesh_inside_the_friction_cone(
    diverse_small_dataset,
):
    manifest = read_manifest(diverse_small_dataset)
    preset = load_preset("diverse-small")
    gripper = GripperConfig()
    cos_cone = np.cos(np.arctan(ANTIPODAL_FRICTION))
    checked = 0
    for unit in plan_units(preset):
        if unit.style != "antipodal":
            continue
        mesh = load_mesh(unit.object)
        cands = style_candidates(
            mesh, "antipodal", unit_rng(preset.master_seed, unit.unit_id), 800, gripper=gripper
        )
        shard = load_shard(diverse_small_dataset / manifest["units"][str(unit.unit_id)]["file"])
        scenes = shard["scenes"]
        for s in range(len(scenes["object_pose"])):
            if scenes["demo_relaxed"][s]:
                continue  # the relaxed style: any candidate
            obj = scenes["object_pose"][s]
            to_obj = Rotation.from_quat(obj[3:]).inv()
            demo = scenes["demo_pose"][s]
            demo_obj = np.concatenate(
                [
                    to_obj.apply(demo[:3] - obj[:3]),
                    (to_obj * Rotation.from_quat(demo[3:])).as_quat(),
                ]
            )
            k = _demo_candidate(cands, demo_obj)
            assert cands.strict[k]
            centre = cands.grasps.positions[k]
            axis = cands.grasps.closing_axes[k]
            contacts = [_jaw_contact(mesh, centre, axis, side, gripper.stroke) for side in (-1, 1)]
            (p_minus, n_minus), (p_plus, n_plus) = contacts
            assert p_minus is not None and p_plus is not None
            assert n_minus @ -axis >= cos_cone and n_plus @ axis >= cos_cone
            assert np.linalg.norm(p_plus - p_minus) <= gripper.max_grasp_width
            checked += 1
    assert checked >= 4  # 3 objects x 2 demonstrations, few relaxed


def test_antipodal_style_keeps_only_grasps_whose_jaws_meet_the_mesh_antipodally():
    """On a mug (a handle, an inner wall) the jaws' first contacts rule some candidates out."""
    mesh = load_mesh("mug_00")
    gripper = GripperConfig()
    cands = style_candidates(mesh, "antipodal", np.random.default_rng(0), 600, gripper=gripper)
    assert not cands.fallback and 0 < cands.strict.sum() < len(cands)
    rejected = np.flatnonzero(~cands.strict)
    bad = 0
    for k in rejected[:40]:
        centre, axis = cands.grasps.positions[k], cands.grasps.closing_axes[k]
        (p_m, n_m), (p_p, n_p) = (
            _jaw_contact(mesh, centre, axis, s, gripper.stroke) for s in (-1, 1)
        )
        cos_cone = np.cos(np.arctan(ANTIPODAL_FRICTION))
        ok = p_m is not None and p_p is not None
        ok = ok and n_m @ -axis >= cos_cone and n_p @ axis >= cos_cone
        ok = ok and np.linalg.norm(p_p - p_m) <= gripper.max_grasp_width
        bad += bool(ok)
    assert bad == 0
    # Scores prefer contacts square on to the jaws.
    draw = cands.order(np.random.default_rng(1), 50)
    assert np.mean(cands.scores[draw]) > np.mean(cands.scores[cands.strict])


def test_jaw_contacts_on_a_box():
    from grasp_env.grasps import GraspSet, gripper_rotation, jaw_contacts

    box = trimesh.creation.box(extents=(0.04, 0.06, 0.10))
    # Closing along x, approach straight down: centred, and beside the box (the jaws close on
    # air); closing along the 10 cm side (z), approach from +x.
    closing = np.array([[1.0, 0, 0], [1, 0, 0], [0, 0, 1]])
    approach = np.array([[0.0, 0, -1], [0, 0, -1], [-1, 0, 0]])
    grasps = GraspSet(
        np.array([[0.0, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.0]]),
        gripper_rotation(closing, approach).as_quat(),
        np.zeros(3),
    )
    contacts = jaw_contacts(box, grasps, reach=0.055)
    assert contacts.hit.tolist() == [True, False, True]
    assert np.allclose(contacts.widths[[0, 2]], [0.04, 0.10])
    assert np.allclose(contacts.cos_minus[[0, 2]], 1.0) and np.allclose(
        contacts.cos_plus[[0, 2]], 1
    )
    assert contacts.antipodal(0.5, 0.095).tolist() == [True, False, False]  # 10 cm: too wide


def test_an_object_too_wide_for_the_gripper_gives_an_empty_unit():
    preset = load_preset("diverse-small", objects=["cylinder_008"], styles=["antipodal"])
    (unit,) = plan_units(preset)
    data = run_unit(preset, unit, 0)
    assert data.info["skipped"] == {"no_candidates": preset.demos_per_unit}
    assert len(data.grasps["success"]) == 0 and data.views["rgb"].shape == (0, 128, 128, 3)


def test_readers_select_the_diverse_training_units_with_their_categories(diverse_small_dataset):
    from grasp_env.dataset.reader import GraspDataset

    assert split_selection("train") == {"train", "diverse-train"}
    assert split_selection("test") == {"test"}
    with pytest.raises(ValueError, match="diverse-train"):
        split_selection("validation")
    everything = build_index(diverse_small_dataset)
    train = build_index(diverse_small_dataset, split="train")
    assert len(train.row) == len(everything.row) == 162
    assert len(build_index(diverse_small_dataset, split="test").row) == 0
    kuka = build_index(diverse_small_dataset, category="kuka")
    assert set(kuka.categories) == {"kuka"} and len(kuka.row) == 54
    ds = GraspDataset(diverse_small_dataset, split="diverse-train", views_per_sample=2)
    cats = {int(ds[i]["category"]) for i in range(0, len(ds), 18)}
    assert cats == {category_index(c) for c in ("box", "cylinder", "kuka")}
    assert min(cats) >= 7  # after the seven tableware categories
    ds.close()


def test_stats_count_the_diverse_categories(diverse_small_dataset, tmp_path):
    stats = dataset_stats(diverse_small_dataset, png=tmp_path / "s.png", montage=2)
    assert set(stats["per_category"]) == {"box", "cylinder", "kuka"}
    assert set(stats["per_split"]) == {"diverse-train"}
    assert stats["grasps"] == 162 and stats["demos"]["n"] == 18


def _cli_generate(out, workers=1, kill_after=None):
    from grasp_env.dataset.runner import KILL_HOOK_ENV

    cmd = [sys.executable, "-m", "vrgrasp.cli", "dataset", "generate", "--preset"]
    cmd += ["diverse-small", "--out", str(out), "--workers", str(workers), "--quiet"]
    env = {k: v for k, v in os.environ.items() if k != KILL_HOOK_ENV}
    if kill_after is not None:  # the generator kills itself there (KILL_HOOK_ENV)
        env[KILL_HOOK_ENV] = kill_after
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        text=True,
        env=env,
    )


def test_cli_generates_diverse_small_and_resumes_after_a_kill(diverse_small_dataset, tmp_path):
    out = tmp_path / "killed"
    proc = _cli_generate(out, kill_after="2:listed")  # killed once the manifest lists 2 units
    proc.communicate(timeout=300)
    assert proc.returncode == -signal.SIGKILL
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    assert len(read_manifest(out)["units"]) == 2
    proc = _cli_generate(out)
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0
    assert "complete, 9/9 units" in stdout and "(7 units generated now)" in stdout
    assert DIVERSE_SMALL_DIGEST in stdout
    reference = {p.name: p.read_bytes() for p in (diverse_small_dataset / "shards").glob("*.h5")}
    assert {p.name: p.read_bytes() for p in (out / "shards").glob("*.h5")} == reference
    assert json.loads((out / "manifest.json").read_text())["digest"] == DIVERSE_SMALL_DIGEST


def test_cli_help_names_every_shipped_preset(capsys):
    from vrgrasp.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["dataset", "generate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in PRESET_NAMES)
