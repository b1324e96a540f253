"""Training on several dataset folders: one folder as before (pinned), their union, validation.

The pinned digests were recorded with the code before several folders were possible (commit
81683d5) on the tiny tableware preset (`tests/conftest.py`'s ``critic_dataset``), with torch
2.13.0 on x86_64 CPUs, one torch thread: they hash every weight and every logged loss and
accuracy. Torch's CPU kernels differ in the last bits between instruction sets and between CPU
makers, so the weights' digests are pinned per `torch.backends.cpu.get_cpu_capability()`, one
set per kind of machine seen: the first was recorded with that commit on the machines of the
time (taken to be Intel AVX512 ones); an AVX2-only machine gives the AVX2 set and an AMD EPYC
with AVX512 the second AVX512 set (December 2026; that commit's own code, run on the AMD
machine, gives the same set), with the same accuracies and the same packages.
"""

import hashlib
import json

import numpy as np
import pytest
import torch

from critic import data as D
from critic import train as T
from critic.models import OutcomeConfig
from grasp_env.objects import DIVERSE_VALIDATION_OBJECTS

PINNED_TORCH = "2.13.0"
BEFORE = {  # tiny runs of both stages on one folder, before several folders were possible
    "baseline_best": {"balanced_accuracy": 52.083333333333336, "n": 36, "step": 4},
    "geometry-aware_best": {"balanced_accuracy": 62.5, "n": 36, "step": 4},
}
WEIGHTS_BEFORE = {  # the same runs' weight digests, per CPU capability: one set per machine kind
    "AVX512": (
        {  # Intel
            "shape": "4585f2b45cc70d28",
            "baseline": "1d57db82bbb6bb42",
            "geometry-aware": "5455957e50493cff",
        },
        {  # AMD EPYC
            "shape": "e0a85ca25a5e5d31",
            "baseline": "da2cbb742f3a3be5",
            "geometry-aware": "b55705d27ceeabe0",
        },
    ),
    "AVX2": (
        {
            "shape": "e0267337c504acf3",
            "baseline": "8a2dbabf33bbbfd1",
            "geometry-aware": "c300eb19d05a960a",
        },
    ),
}
CAPABILITY = torch.backends.cpu.get_cpu_capability()


def _digest(ckpt: dict) -> str:
    """sha256 over the weights and the history (without wall times), 16 hex digits."""
    h = hashlib.sha256()
    for name, tensor in sorted(ckpt["model"].items()):
        h.update(name.encode())
        h.update(tensor.contiguous().numpy().tobytes())
    history = [{k: v for k, v in e.items() if k != "elapsed_s"} for e in ckpt["history"]]
    h.update(json.dumps(history, sort_keys=True).encode())
    return h.hexdigest()[:16]


def _shape(data, out, steps=3):
    config = T.ShapeTrainConfig(data=data, out=str(out), steps=steps, batch_scenes=2, log_every=1)
    return T.train_shape(config, progress=False)


def _outcome(data, out, kind, shape=None, steps=4, **kw):
    config = T.OutcomeTrainConfig(
        data=data,
        out=str(out),
        steps=steps,
        batch_scenes=2,
        grasps_per_scene=8,
        shape_checkpoint=shape,
        log_every=1,
        checkpoint_every=2,
        val_every=2,
        fine_tune=kind != "baseline",
        model=OutcomeConfig(kind=kind),
        **{"validation_objects": ("mug_00",), **kw},
    )
    return T.train_outcome(config, progress=False)


@pytest.fixture
def one_thread():
    """One torch thread, as the digests were recorded (kernels differ with the thread count)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.skipif(torch.__version__.split("+")[0] != PINNED_TORCH, reason="pinned on 2.13.0")
@pytest.mark.skipif(
    CAPABILITY not in WEIGHTS_BEFORE, reason=f"digests pinned on {list(WEIGHTS_BEFORE)} CPUs"
)
def test_one_folder_trains_exactly_as_before_several_folders_were_possible(
    critic_dataset, tmp_path, one_thread
):
    shape = _shape(str(critic_dataset), tmp_path / "shape")["checkpoint"]
    found = {"shape": _digest(T.load_checkpoint(shape))}
    for kind in ("baseline", "geometry-aware"):
        data = (str(critic_dataset),) if kind == "baseline" else str(critic_dataset)
        ckpt = T.load_checkpoint(
            _outcome(data, tmp_path / kind, kind, shape if kind != "baseline" else None)[
                "checkpoint"
            ]
        )
        assert ckpt["train_config"]["data"] == str(critic_dataset)  # recorded as before
        found[kind] = _digest(ckpt)
        found[f"{kind}_best"] = ckpt["best"]
    assert {k: found.pop(k) for k in BEFORE} == BEFORE
    assert found in WEIGHTS_BEFORE[CAPABILITY]


def test_a_run_written_before_several_folders_resumes_to_the_unbroken_end(critic_dataset, tmp_path):
    unbroken = _outcome(str(critic_dataset), tmp_path / "unbroken", "baseline")["checkpoint"]
    path = tmp_path / "old" / T.CHECKPOINT_NAME
    _outcome(str(critic_dataset), tmp_path / "old", "baseline", steps=2)
    ckpt = torch.load(path, weights_only=True)
    del ckpt["train_config"]["diverse_validation_objects"]  # as such runs recorded it
    torch.save(ckpt, path)
    _outcome((str(critic_dataset),), tmp_path / "old", "baseline")
    a, b = T.load_checkpoint(unbroken), T.load_checkpoint(path)
    assert a["step"] == b["step"] == 4
    assert _digest(a) == _digest(b)


def test_several_folders_pack_into_their_union_in_order(critic_dataset, diverse_small_dataset):
    tableware = D.pack_scenes(critic_dataset, "train", T.TRAIN_ELEVATIONS, progress=False)
    diverse = D.pack_scenes(diverse_small_dataset, "train", T.TRAIN_ELEVATIONS, progress=False)
    both = D.pack_datasets(
        [critic_dataset, diverse_small_dataset], "train", T.TRAIN_ELEVATIONS, progress=False
    )
    assert both.n_scenes == tableware.n_scenes + diverse.n_scenes
    assert both.objects == tableware.objects + diverse.objects
    assert both.meta["parts"] == [
        (0, tableware.n_scenes),
        (tableware.n_scenes, both.n_scenes),
    ]
    assert both.digest == hashlib.sha256((tableware.digest + diverse.digest).encode()).hexdigest()
    assert both.meta["camera"] == tableware.meta["camera"] and both.meta["gripper"]
    assert torch.equal(both.grasp_success[: len(tableware.grasp_success)], tableware.grasp_success)
    one = D.pack_datasets(critic_dataset, "train", T.TRAIN_ELEVATIONS, progress=False)
    assert one.digest == tableware.digest and one.n_scenes == tableware.n_scenes
    with pytest.raises(ValueError, match="named twice"):
        D.pack_datasets([critic_dataset, critic_dataset], "train", progress=False)
    with pytest.raises(ValueError, match="at least one"):
        D.pack_datasets([], "train", progress=False)


def test_datasets_of_different_grippers_are_not_trained_on_together(
    critic_dataset, diverse_small_dataset, monkeypatch
):
    real = D.pack_scenes

    def other_gripper(root, *args, **kwargs):
        scenes = real(root, *args, **kwargs)
        if root == diverse_small_dataset:
            scenes.meta = {**scenes.meta, "gripper": {**scenes.meta["gripper"], "max_width": 1}}
        return scenes

    monkeypatch.setattr(D, "pack_scenes", other_gripper)
    with pytest.raises(ValueError, match="another gripper"):
        D.pack_datasets([critic_dataset, diverse_small_dataset], "train", progress=False)


def test_training_on_tableware_and_diverse_data_validates_each_group_apart(
    critic_dataset, diverse_small_dataset, tmp_path
):
    data = (str(critic_dataset), str(diverse_small_dataset))
    shape = _shape(data, tmp_path / "shape", steps=2)
    scenes = D.pack_datasets(data, "train", T.TRAIN_ELEVATIONS, progress=False)
    assert T.load_checkpoint(shape["checkpoint"])["data_digest"] == scenes.digest
    result = _outcome(data, tmp_path / "ga", "geometry-aware", shape["checkpoint"])
    ckpt = T.load_checkpoint(result["checkpoint"])
    assert ckpt["train_config"]["data"] == list(data)
    # kuka_001 is diverse-small's validation object (the first diverse-train Kuka object).
    assert "kuka_001" in DIVERSE_VALIDATION_OBJECTS
    pool, groups = T._split_validation(
        scenes,
        np.arange(scenes.n_scenes),
        {"tableware": ("mug_00",), "diverse": DIVERSE_VALIDATION_OBJECTS},
    )
    names = np.array(scenes.objects)[scenes.scene_object.numpy()]
    assert set(names[groups["tableware"]]) == {"mug_00"}
    assert set(names[groups["diverse"]]) == {"kuka_001"}
    assert set(names[pool]) == {"bottle_00", "box_001", "cylinder_001"}
    grasps = {g: sum(len(scenes.grasps_of(int(s))) for s in ids) for g, ids in groups.items()}
    best = result["best_val"]
    assert best["tableware_n"] == grasps["tableware"] and best["diverse_n"] == grasps["diverse"]
    assert best["n"] == best["tableware_n"] + best["diverse_n"]
    assert best["balanced_accuracy"] == pytest.approx(
        (best["tableware_balanced_accuracy"] + best["diverse_balanced_accuracy"]) / 2
    )
    logged = [h for h in ckpt["history"] if "val_balanced_accuracy" in h]
    assert [h["step"] for h in logged] == [2, 4]
    assert all("val_diverse_balanced_accuracy" in h for h in logged)
    # The same folders in another order are another run.
    with pytest.raises(ValueError, match="another configuration"):
        _outcome(data[::-1], tmp_path / "ga", "geometry-aware", shape["checkpoint"])


def test_one_folder_or_a_tuple_of_it_is_one_configuration():
    a = T.OutcomeTrainConfig(data="data/full")
    assert T.OutcomeTrainConfig(data=("data/full",)) == a
    assert T.ShapeTrainConfig(data=["data/full", "data/diverse"]).data == (
        "data/full",
        "data/diverse",
    )
    assert T.data_folders(a) == ("data/full",)
    with pytest.raises(ValueError, match="twice"):
        T.ShapeTrainConfig(data=("data/full", "data/full"))
    with pytest.raises(ValueError, match="at least one"):
        T.OutcomeTrainConfig(data=())
    with pytest.raises(TypeError, match="folder"):
        T.ShapeTrainConfig(data=3)


def test_the_cli_takes_several_data_folders(critic_dataset, diverse_small_dataset, tmp_path):
    from vrgrasp.cli import main

    out = tmp_path / "cli-shape"
    argv = ["critic", "train-shape", "--data", str(critic_dataset), str(diverse_small_dataset)]
    assert main([*argv, "--out", str(out), "--steps", "1", "--batch-scenes", "2", "--quiet"]) == 0
    ckpt = T.load_checkpoint(out / T.CHECKPOINT_NAME)
    assert ckpt["train_config"]["data"] == [str(critic_dataset), str(diverse_small_dataset)]
