"""GraspFeatures (layouts read from the space), CriticEncoderFeatures, OneStepReplayBuffer."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.vec_env import VecTransposeImage  # noqa: E402

import critic  # noqa: E402
from agents.rl import CriticEncoderFeatures, GraspFeatures, OneStepReplayBuffer  # noqa: E402
from agents.rl.features import features_class  # noqa: E402


def _observations(env, n=3):
    return [env.reset(seed=seed, options={"object": "mug_00"})[0] for seed in range(n)]


def _space(env_space, transpose):
    keys = {
        k: VecTransposeImage.transpose_space(spaces.Box(0, 255, s.shape, np.uint8))
        if k in transpose
        else s
        for k, s in env_space.spaces.items()
    }
    return spaces.Dict(keys)


def test_extractor_reads_each_layout_from_its_space(env):
    observations = _observations(env, 2)
    batch = {k: torch.as_tensor(np.stack([o[k] for o in observations])) for k in observations[0]}
    features, images = [], []
    for transpose in ((), ("rgb",), ("rgb", "depth", "mask")):
        space = _space(env.observation_space, transpose)
        torch.manual_seed(0)
        extractor = GraspFeatures(space, features_dim=48)
        assert all(extractor.layouts[k] == "first" for k in transpose)
        data = {
            k: v.permute(0, 3, 1, 2) if k in transpose else v for k, v in batch.items()
        }  # laid out as the space says
        with torch.no_grad():
            features.append(extractor(data))
            images.append(extractor.image(data))
    for f in features:
        assert f.shape == (2, 48)
        torch.testing.assert_close(f, features[0], rtol=0, atol=0)
    image = images[0]
    assert image.shape == (2, 5, 64, 64)
    assert 0.0 <= image[:, :3].min() and image[:, :3].max() <= 1.0
    assert image[:, 3].min() >= -2.0 and image[:, 3].max() == pytest.approx(2.0)  # background
    mask = torch.as_tensor(observations[0]["mask"][..., 0]).float()
    torch.testing.assert_close(image[0, 4].sum() * 4, mask.sum())  # 2x2 average pooling


def test_extractor_rejects_other_spaces(env):
    space = env.observation_space.spaces
    with pytest.raises(ValueError, match="lacks"):
        GraspFeatures(spaces.Dict({k: v for k, v in space.items() if k != "mask"}))
    bad = dict(space, rgb=spaces.Box(0, 255, (128, 128, 4), np.uint8))
    with pytest.raises(ValueError, match="rgb"):
        GraspFeatures(spaces.Dict(bad))
    with pytest.raises(ValueError, match="one height and width"):
        GraspFeatures(spaces.Dict(dict(space, mask=spaces.Box(0, 1, (64, 64, 1), np.uint8))))


def test_one_step_buffer_stores_observations_once(env):
    obs_space = env.observation_space
    buffer = OneStepReplayBuffer(8, obs_space, spaces.Box(-1, 1, (6,), np.float32), "cpu")
    assert buffer.next_observations == {}
    # Half of SB3's DictReplayBuffer: one copy of each observation, ~131 kB per transition.
    per_transition = sum(a.nbytes for a in buffer.observations.values()) / buffer.buffer_size
    assert per_transition == 49_152 + 65_536 + 16_384 + 128
    obs, _ = env.reset(seed=0)
    batched = {k: v[None] for k, v in obs.items()}
    action = np.full((1, 6), 0.5, np.float32)
    buffer.add(batched, batched, action, np.array([1.0]), np.array([True]), [{}])
    sample = buffer.sample(4)
    assert sample.next_observations is sample.observations
    assert torch.equal(sample.observations["rgb"][0], torch.as_tensor(obs["rgb"]))
    assert torch.all(sample.dones == 1) and torch.all(sample.rewards == 1)
    with pytest.raises(ValueError, match="one-step"):
        buffer.add(batched, batched, action, np.array([0.0]), np.array([False]), [{}])
    # A learner that never reads s' (QT-Opt) keeps the attempts of longer episodes too.
    rounds = OneStepReplayBuffer(
        8, obs_space, spaces.Box(-1, 1, (6,), np.float32), "cpu", terminal_only=False
    )
    rounds.add(batched, batched, action, np.array([0.0]), np.array([False]), [{}])
    assert rounds.size() == 1 and torch.all(rounds.sample(2).dones == 0)


def _batch(observations, transpose=()):
    """Observations as SB3 hands them to an extractor: float tensors, laid out as the space."""
    batch = {k: torch.as_tensor(np.stack([o[k] for o in observations])) for k in observations[0]}
    return {k: v.permute(0, 3, 1, 2) if k in transpose else v for k, v in batch.items()}


@pytest.fixture(scope="module")
def critic_encoder(env):
    torch.manual_seed(0)
    return CriticEncoderFeatures(_space(env.observation_space, ("rgb",)), 32, "geometry-aware")


def test_critic_encoder_reads_what_the_critic_reads(env, critic_encoder):
    observations = _observations(env, 2)
    code = critic_encoder.code(_batch(observations, ("rgb",)))  # SB3 transposes rgb only
    own = critic.load("geometry-aware").encode_many(observations)["image_code"]
    assert code.shape == own.shape == (2, 256)
    torch.testing.assert_close(code, own, rtol=0, atol=1e-5)
    assert critic_encoder(_batch(observations, ("rgb",))).shape == (2, 32)


def test_critic_encoder_is_frozen_and_its_head_learns(env, critic_encoder):
    trained = [name for name, p in critic_encoder.named_parameters() if p.requires_grad]
    assert trained == ["head.0.weight", "head.0.bias"]
    critic_encoder.train()
    assert critic_encoder.training and not critic_encoder.encoder.training
    features = critic_encoder(_batch(_observations(env, 2), ("rgb",)))
    features.sum().backward()
    assert critic_encoder.head[0].weight.grad is not None
    assert all(p.grad is None for p in critic_encoder.encoder.parameters())
    critic_encoder.zero_grad()


def test_critic_encoder_refuses_other_observations(env):
    space = env.observation_space.spaces
    with pytest.raises(ValueError, match="full observation.*lacks \\['view_matrix'\\]"):
        CriticEncoderFeatures(spaces.Dict({k: v for k, v in space.items() if k != "view_matrix"}))
    small = {k: spaces.Box(0, 255, (96, 96, space[k].shape[-1]), np.uint8) for k in ("rgb", "mask")}
    with pytest.raises(ValueError, match="128 x 128 images"):
        CriticEncoderFeatures(spaces.Dict({**space, **small}))
    with pytest.raises(ValueError, match="features must be one of"):
        features_class("resnet")
    assert features_class("critic-encoder") is CriticEncoderFeatures
