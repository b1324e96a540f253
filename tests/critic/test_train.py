"""Training: losses fall, a killed run resumes to the same end, torchrun ranks agree."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from critic import batches as B
from critic import train as T
from critic.models import OutcomeConfig, ShapeNet, build_outcome


def _fit(net, loss_of, steps=12, lr=1e-3):
    opt = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], lr=lr)
    losses = []
    for _ in range(steps):
        loss = loss_of(net)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return losses


def test_shape_steps_lower_the_loss_on_a_fixed_batch(train_scenes):
    torch.manual_seed(0)
    config = T.ShapeTrainConfig(batch_scenes=3)
    pool = B.usable_scenes(train_scenes, config.elevations)
    batch = B.shape_batch(
        train_scenes, pool, np.random.default_rng(0), 3, 4, config.target_stride, config.elevations
    )
    net = ShapeNet(config.model)
    losses = _fit(net, lambda n: T.shape_loss(n, batch, config, 128, 128)[0], steps=30, lr=2e-3)
    assert losses[-1] < 0.7 * losses[0]


@pytest.mark.parametrize("kind", ["baseline", "geometry-aware"])
def test_outcome_steps_lower_the_loss_on_a_fixed_batch(train_scenes, kind):
    torch.manual_seed(0)
    config = T.OutcomeTrainConfig(batch_scenes=3, grasps_per_scene=8)
    pool = B.usable_scenes(train_scenes, config.elevations)
    batch = B.draw_outcome_batch(
        train_scenes,
        np.random.default_rng(0),
        pool,
        np.zeros(0, np.int64),
        3,
        8,
        0.5,
        config.elevations,
    )
    net = build_outcome(OutcomeConfig(kind=kind))
    losses = _fit(net, lambda n: T.outcome_loss(n, batch, None)[0], steps=30)
    assert losses[-1] < 0.7 * losses[0]


def _shape_config(data, out, **kw):
    return T.ShapeTrainConfig(
        data=str(data),
        out=str(out),
        steps=4,
        batch_scenes=2,
        checkpoint_every=2,
        log_every=1,
        **kw,
    )


def test_killed_run_resumes_to_where_an_unbroken_run_ends(critic_dataset, tmp_path, monkeypatch):
    T.train_shape(_shape_config(critic_dataset, tmp_path / "unbroken"), progress=False)
    calls = {"n": 0}
    real = T.shape_loss

    def dies_at_third_step(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt("killed")
        return real(*args, **kwargs)

    monkeypatch.setattr(T, "shape_loss", dies_at_third_step)
    with pytest.raises(KeyboardInterrupt):
        T.train_shape(_shape_config(critic_dataset, tmp_path / "killed"), progress=False)
    assert T.load_checkpoint(tmp_path / "killed" / T.CHECKPOINT_NAME)["step"] == 2
    monkeypatch.setattr(T, "shape_loss", real)
    T.train_shape(_shape_config(critic_dataset, tmp_path / "killed"), progress=False)
    a = T.load_checkpoint(tmp_path / "unbroken" / T.CHECKPOINT_NAME)
    b = T.load_checkpoint(tmp_path / "killed" / T.CHECKPOINT_NAME)
    assert a["step"] == b["step"] == 4
    for name, tensor in a["model"].items():
        assert torch.equal(tensor, b["model"][name]), name
    assert [h["loss"] for h in a["history"]] == [h["loss"] for h in b["history"]]


def test_a_collapsed_stage_one_is_told_after_its_steps_of_empty_silhouettes():
    def history(ious, every=10):
        return [{"step": every * (i + 1), "silhouette_iou": v} for i, v in enumerate(ious)]

    steps = T.COLLAPSE_STEPS // 10
    assert T.shape_collapsed(history([0.4] + [0.0] * steps), 10)
    assert not T.shape_collapsed(history([0.4] + [0.0] * (steps - 1)), 10)  # not long enough
    assert not T.shape_collapsed(history([0.0] * steps + [0.01]), 10)  # recovering
    assert not T.shape_collapsed([{"step": 10, "loss": 1.0}], 10)  # not a shape run
    assert not T.shape_collapsed([], 10)


def test_shape_training_warns_once_when_it_collapses(critic_dataset, tmp_path, monkeypatch):
    real = T.shape_loss

    def empty_silhouettes(*args, **kwargs):
        loss, values = real(*args, **kwargs)
        return loss, {**values, "silhouette_iou": 0.0}

    monkeypatch.setattr(T, "shape_loss", empty_silhouettes)
    monkeypatch.setattr(T, "COLLAPSE_STEPS", 2)
    with pytest.warns(RuntimeWarning, match="stage 1 has collapsed.*another --seed") as caught:
        T.train_shape(_shape_config(critic_dataset, tmp_path / "run"), progress=False)
    assert len([w for w in caught if "collapsed" in str(w.message)]) == 1


def test_extending_a_run_equals_an_unbroken_longer_run(critic_dataset, tmp_path):
    T.train_shape(_shape_config(critic_dataset, tmp_path / "long"), progress=False)
    short = T.ShapeTrainConfig(
        **{**_shape_config(critic_dataset, tmp_path / "ext").__dict__, "steps": 2}
    )
    T.train_shape(short, progress=False)
    T.train_shape(_shape_config(critic_dataset, tmp_path / "ext"), progress=False)
    a = T.load_checkpoint(tmp_path / "long" / T.CHECKPOINT_NAME)["model"]
    b = T.load_checkpoint(tmp_path / "ext" / T.CHECKPOINT_NAME)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="past --steps"):
        T.train_shape(short, progress=False)


def test_resume_with_another_configuration_is_refused(critic_dataset, tmp_path):
    T.train_shape(_shape_config(critic_dataset, tmp_path), progress=False)
    with pytest.raises(ValueError, match="another configuration"):
        T.train_shape(_shape_config(critic_dataset, tmp_path, lr=3e-4), progress=False)


def test_checkpoint_records_what_made_it(trained_runs):
    ckpt = T.load_checkpoint(trained_runs["ga"])
    assert ckpt["stage"] == "outcome" and ckpt["kind"] == "geometry-aware"
    assert ckpt["version"] and ckpt["torch"] == torch.__version__
    assert len(ckpt["data_digest"]) == 64
    assert ckpt["shape_source"]["step"] == 3
    assert set(ckpt["metrics"]) >= {"loss", "accuracy", "step", "elapsed_s"}


def test_geometry_aware_needs_a_shape_checkpoint(critic_dataset, tmp_path, trained_runs):
    with pytest.raises(ValueError, match="needs --shape"):
        T.train_outcome(
            T.OutcomeTrainConfig(data=str(critic_dataset), out=str(tmp_path)), progress=False
        )
    with pytest.raises(ValueError, match="not a shape checkpoint"):
        T.train_outcome(
            T.OutcomeTrainConfig(
                data=str(critic_dataset),
                out=str(tmp_path / "b"),
                shape_checkpoint=trained_runs["baseline"],
            ),
            progress=False,
        )


def test_frozen_shape_network_is_not_changed(trained_runs):
    shape = T.load_checkpoint(trained_runs["shape"])["model"]
    ga = T.load_checkpoint(trained_runs["ga"])["model"]
    for name, tensor in shape.items():
        assert torch.equal(ga[f"shape.{name}"], tensor), name


def test_torchrun_two_processes_agree(critic_dataset, tmp_path):
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "2",
        "-m",
        "vrgrasp.cli",
        "critic",
        "train-shape",
        "--data",
        str(critic_dataset),
        "--out",
        str(out),
        "--steps",
        "2",
        "--batch-scenes",
        "2",
        "--quiet",
    ]
    result = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    ckpt = T.load_checkpoint(out / T.CHECKPOINT_NAME)
    assert ckpt["world_size"] == 2 and ckpt["step"] == 2
    assert len(ckpt["rank_digests"]) == 2
    assert ckpt["rank_digests"][0] == ckpt["rank_digests"][1]
    # and training moved the parameters
    assert ckpt["rank_digests"][0] != T._state_digest(ShapeNet(T.ShapeTrainConfig().model))


def test_validation_picks_the_best_step_on_held_out_training_objects(trained_runs):
    best = T.load_checkpoint(trained_runs["ga"].replace(T.CHECKPOINT_NAME, T.BEST_NAME))
    assert best["best"]["step"] == best["step"] == 3
    assert 0.0 <= best["best"]["balanced_accuracy"] <= 100.0
    assert best["optimizer"] is None


def test_validation_objects_never_train(train_scenes):
    pool = B.usable_scenes(train_scenes, T.TRAIN_ELEVATIONS)
    train_ids, groups = T._split_validation(train_scenes, pool, {"tableware": ("mug_00",)})
    val_ids = groups["tableware"]
    names = [train_scenes.objects[int(train_scenes.scene_object[s])] for s in train_ids]
    assert "mug_00" not in names and len(val_ids) > 0
    assert len(train_ids) + len(val_ids) == len(pool)


def test_clutter_scenes_validate_one_in_n(train_scenes):
    import dataclasses

    from grasp_env.dataset.units import CLUTTER_OBJECT

    objects = list(train_scenes.objects)
    k = next(i for i, name in enumerate(objects) if name != "mug_00")
    objects[k] = CLUTTER_OBJECT  # its scenes now read as a clutter dataset's
    scenes = dataclasses.replace(train_scenes, objects=objects)
    pool = B.usable_scenes(scenes, T.TRAIN_ELEVATIONS)
    train_ids, groups = T._split_validation(
        scenes, pool, {"tableware": ("mug_00",)}, clutter_every=2
    )
    clutter = pool[scenes.scene_object.numpy()[pool] == k]
    assert len(clutter) >= 2 and np.array_equal(groups["clutter"], clutter[::2])
    assert not np.isin(groups["clutter"], train_ids).any()
    assert len(train_ids) + len(groups["tableware"]) + len(groups["clutter"]) == len(pool)
    with pytest.raises(ValueError, match="clutter_validation_every"):
        T.OutcomeTrainConfig(clutter_validation_every=1)


def test_scene_sets_merge_save_and_load(train_scenes, tmp_path):
    from critic.data import load_scenes, merge_scenes, save_scenes

    merged = merge_scenes(train_scenes, train_scenes)
    n = train_scenes.n_scenes
    assert merged.n_scenes == 2 * n and merged.objects == train_scenes.objects
    assert merged.meta["parts"] == [(0, n), (n, 2 * n)]
    assert torch.equal(
        merged.view_scene[len(train_scenes.view_scene) :], train_scenes.view_scene + n
    )
    assert merged.digest != train_scenes.digest
    digest = save_scenes(train_scenes, tmp_path / "s.pt")
    back = load_scenes(tmp_path / "s.pt", sha256=digest)
    assert (
        torch.equal(back.grasp_pose, train_scenes.grasp_pose)
        and back.objects == train_scenes.objects
    )
    with pytest.raises(ValueError, match="differs from the recorded"):
        load_scenes(tmp_path / "s.pt", sha256="0" * 64)


def test_refining_starts_from_a_critic_and_draws_extra_scenes(
    critic_dataset, train_scenes, trained_runs, tmp_path
):
    from critic.data import add_scene_part

    add_scene_part(tmp_path / "extra", "part-00000", train_scenes)
    config = T.OutcomeTrainConfig(
        data=str(critic_dataset),
        out=str(tmp_path / "refined"),
        steps=2,
        batch_scenes=4,
        grasps_per_scene=8,
        init=trained_runs["ga"],
        fine_tune=True,
        extra_data=(str(tmp_path / "extra"),),
        extra_fraction=0.5,
        validation_objects=("mug_00",),
        log_every=1,
        model=OutcomeConfig(kind="geometry-aware"),
    )
    model = build_outcome(config.model)
    source = T._init_from(model, config)
    start = T.load_checkpoint(trained_runs["ga"])["model"]
    assert all(torch.equal(model.state_dict()[k], v) for k, v in start.items())
    assert source["kind"] == "geometry-aware"
    merged, extra_pool = T._load_extra(config, train_scenes)
    assert list(extra_pool) == list(range(train_scenes.n_scenes, 2 * train_scenes.n_scenes))
    pool = np.arange(train_scenes.n_scenes)
    batch = B.draw_outcome_batch(
        merged, np.random.default_rng(0), pool, extra_pool, 4, 8, 0.5, config.elevations
    )
    assert batch["success"].shape == (4, 8)
    T.train_outcome(config, progress=False)
    ckpt = T.load_checkpoint(tmp_path / "refined" / T.CHECKPOINT_NAME)
    assert ckpt["init_source"]["path"] == trained_runs["ga"] and ckpt["step"] == 2
    assert ckpt["extra_data"]["scenes"] == train_scenes.n_scenes
    assert ckpt["data_digest"] != train_scenes.digest  # the dataset and the extra scenes
    with pytest.raises(ValueError, match="another configuration"):
        T._init_from(
            build_outcome(OutcomeConfig(kind="baseline")),
            T.OutcomeTrainConfig(init=trained_runs["ga"], model=OutcomeConfig(kind="baseline")),
        )
    with pytest.raises(ValueError, match="extra_fraction"):
        T.OutcomeTrainConfig(extra_fraction=1.0)


def test_scene_categories_beyond_tableware_have_their_own_index(train_scenes):
    import dataclasses

    from critic.data import ALL_CATEGORIES, category_index
    from grasp_env import CATEGORIES

    assert ALL_CATEGORIES[: len(CATEGORIES)] == CATEGORIES  # Tables I/II's indices unchanged
    assert ALL_CATEGORIES[category_index("box")] == "box"
    assert ALL_CATEGORIES[category_index("kuka")] == "kuka"
    assert ALL_CATEGORIES[category_index("something else")] == "custom"
    other = dataclasses.replace(train_scenes, categories=["box"] * len(train_scenes.categories))
    assert set(other.scene_category()) == {category_index("box")}
