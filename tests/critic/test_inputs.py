"""critic.inputs.encoder_input: the image encoders' inputs in torch, equal to the critic's own."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import grasp_env  # noqa: F401 - registers VRGrasp-v0
from critic.inputs import encoder_input, prepare_views, view_batch


@pytest.fixture(scope="module")
def frames():
    env = gym.make("VRGrasp-v0")
    try:
        observations = [env.reset(seed=s, options={"elevation": 15 + 20 * s})[0] for s in range(3)]
    finally:
        env.close()
    return {k: np.stack([o[k] for o in observations]) for k in observations[0]}


def test_encoder_input_equals_the_view_batch_the_critic_builds(frames):
    rgb, depth, mask = frames["rgb"], frames["depth"][..., 0], frames["mask"][..., 0]
    small = prepare_views(rgb, depth, mask)
    reference = view_batch(
        *(torch.from_numpy(a.astype(np.float32) if a.dtype == np.float16 else a) for a in small),
        torch.from_numpy(frames["view_matrix"]),
        torch.from_numpy(frames["projection_matrix"]),
        128,
        128,
    )
    image, camera = encoder_input(
        torch.from_numpy(rgb).permute(0, 3, 1, 2).float(),  # as SB3 hands rgb over
        torch.from_numpy(depth),
        torch.from_numpy(mask),
        torch.from_numpy(frames["view_matrix"]),
    )
    assert image.shape == (3, 5, 64, 64) and camera.shape == (3, 12)
    assert torch.equal(image, reference["image"]) and torch.equal(camera, reference["camera"])
    assert image[:, 4].sum() > 0  # the object is in it: the comparison has teeth


def test_encoder_input_refuses_other_sizes(frames):
    rgb = torch.zeros(2, 3, 96, 96)
    with pytest.raises(ValueError, match="rgb must be \\(B, 3, 128, 128\\)"):
        encoder_input(rgb, torch.zeros(2, 96, 96), torch.zeros(2, 96, 96), torch.zeros(2, 16))
    rgb = torch.zeros(2, 3, 128, 128)
    with pytest.raises(ValueError, match="mask must be \\(2, 128, 128\\)"):
        encoder_input(rgb, torch.zeros(2, 128, 128), torch.zeros(1, 128, 128), torch.zeros(2, 16))
