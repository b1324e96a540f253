"""Training under sensor noise: noisy input depth in both stages' batches, a config that says so."""

import numpy as np
import pytest
import torch

from critic import batches as B
from critic import train as T
from critic.checkpoint import config_to_dict
from grasp_env.depth_noise import DepthNoise

ELEVATIONS = (15.0, 45.0)


def _outcome_batches(scenes, noise, seed=0):
    pool = B.usable_scenes(scenes, ELEVATIONS)
    rng = np.random.default_rng(seed)
    return B.draw_outcome_batch(scenes, rng, pool, pool[:0], 3, 5, 0.5, ELEVATIONS, noise)


def test_noise_changes_only_the_depth_the_networks_read(train_scenes):
    clean = _outcome_batches(train_scenes, None)
    noisy = _outcome_batches(train_scenes, DepthNoise())
    # The same scenes, views and grasps: the noise draws come after all of those.
    for key in ("position", "rotation", "success"):
        assert torch.equal(clean[key], noisy[key])
    for key in ("camera", "placement", "lower", "view_matrix"):
        assert torch.equal(clean["views"][key], noisy["views"][key])
    image_clean, image_noisy = clean["views"]["image"], noisy["views"]["image"]
    assert torch.equal(image_clean[:, :3], image_noisy[:, :3])  # rgb
    assert torch.equal(image_clean[:, 4], image_noisy[:, 4])  # the mask is kept
    assert not torch.equal(image_clean[:, 3], image_noisy[:, 3])  # the object's depth moved
    assert not torch.equal(clean["views"]["lifted"], noisy["views"]["lifted"])
    on_object = image_clean[:, 4] > 0
    moved = (image_noisy[:, 3] - image_clean[:, 3])[on_object].abs()
    assert 0.0 < float(moved.median()) < 0.2  # of order millimetres (units of 10 cm) at ~0.5 m


def test_noisy_batches_are_drawn_from_the_step_s_generator(train_scenes):
    a = _outcome_batches(train_scenes, DepthNoise(), seed=1)
    b = _outcome_batches(train_scenes, DepthNoise(), seed=1)
    assert all(torch.equal(a["views"][k], b["views"][k]) for k in a["views"])
    with pytest.raises(ValueError, match="needs the step's rng"):
        B.scene_views(train_scenes, np.array([0]), DepthNoise())


def test_stage_one_corrupts_its_inputs_not_its_supervision(train_scenes):
    pool = B.usable_scenes(train_scenes, ELEVATIONS)
    args = (train_scenes, pool)
    clean = B.shape_batch(*args, np.random.default_rng(2), 2, 2, 2, ELEVATIONS)
    noisy = B.shape_batch(*args, np.random.default_rng(2), 2, 2, 2, ELEVATIONS, DepthNoise())
    for key in ("target_view", "target_projection", "target_mask", "target_depth"):
        assert torch.equal(clean[key], noisy[key])
    assert not torch.equal(clean["views"]["lifted"], noisy["views"]["lifted"])


def test_configs_carry_the_noise_model():
    noise = DepthNoise.giga()
    config = T.OutcomeTrainConfig(depth_noise=noise)
    stored = config_to_dict(config)["depth_noise"]
    assert isinstance(stored, dict) and stored["correlated_sigma"] == noise.correlated_sigma
    assert T.OutcomeTrainConfig(depth_noise=stored).depth_noise == noise  # a stored config's dict
    assert T.ShapeTrainConfig().depth_noise is None
    with pytest.raises(ValueError, match="depth_noise must be a grasp_env.depth_noise.DepthNoise"):
        T.ShapeTrainConfig(depth_noise="realsense")


def test_a_noisy_run_trains_and_records_its_noise(critic_dataset, tmp_path):
    config = T.OutcomeTrainConfig(
        data=str(critic_dataset),
        out=str(tmp_path / "noisy"),
        steps=2,
        batch_scenes=2,
        grasps_per_scene=4,
        log_every=1,
        validation_objects=(),
        diverse_validation_objects=(),
        model=T.OutcomeConfig(kind="baseline"),
        depth_noise=DepthNoise(),
    )
    T.train_outcome(config, progress=False)
    ckpt = T.load_checkpoint(tmp_path / "noisy" / T.CHECKPOINT_NAME)
    assert ckpt["step"] == 2 and ckpt["train_config"]["depth_noise"]["axial_sigma"] == 0.004
    T.train_outcome(config, progress=False)  # resumes: the same config, noise included
    clean = T.OutcomeTrainConfig(**{**config.__dict__, "depth_noise": None})
    with pytest.raises(ValueError, match="another configuration"):
        T.train_outcome(clean, progress=False)
    # The noise reaches the training: the same seed on clean depth ends elsewhere.
    elsewhere = T.OutcomeTrainConfig(**{**clean.__dict__, "out": str(tmp_path / "clean")})
    T.train_outcome(elsewhere, progress=False)
    clean_model = T.load_checkpoint(tmp_path / "clean" / T.CHECKPOINT_NAME)["model"]
    assert any(not torch.equal(clean_model[k], v) for k, v in ckpt["model"].items())


def test_a_noise_share_corrupts_some_views_and_keeps_the_rest_clean(train_scenes):
    pool = B.usable_scenes(train_scenes, ELEVATIONS)
    views = np.repeat(pool[:4], 10)  # 40 views of 4 scenes
    clean = B.scene_views(train_scenes, views)["image"][:, 3]
    rng = np.random.default_rng(5)
    half = B.scene_views(train_scenes, views, DepthNoise(), rng, noise_share=0.5)["image"][:, 3]
    moved = np.array([not torch.equal(half[b], clean[b]) for b in range(len(views))])
    assert 10 <= moved.sum() <= 30  # about half of the 40, each view drawn on its own
    every = B.scene_views(train_scenes, views, DepthNoise(), np.random.default_rng(5))["image"]
    ones = B.scene_views(
        train_scenes, views, DepthNoise(), np.random.default_rng(5), noise_share=1.0
    )["image"]
    assert torch.equal(every, ones)  # a share of 1 draws exactly what no share drew
    with pytest.raises(ValueError, match="noise_share must be in"):
        B.scene_views(train_scenes, views, DepthNoise(), rng, noise_share=0.0)
    with pytest.raises(ValueError, match="depth_noise_share must be in"):
        T.OutcomeTrainConfig(depth_noise=DepthNoise(), depth_noise_share=1.5)
    config = T.OutcomeTrainConfig(depth_noise=DepthNoise(), depth_noise_share=0.5)
    assert config_to_dict(config)["depth_noise_share"] == 0.5
