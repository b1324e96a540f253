"""VGN's network: shapes, ranges, the half-turn symmetry of its rotation loss."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from agents.vgn.network import VGNConfig, VGNNet, flip_about_approach, rotation_loss


def test_the_heads_cover_every_voxel_with_valid_values():
    torch.manual_seed(0)
    net = VGNNet()
    tsdf = torch.rand(2, 1, 40, 40, 40) * 2 - 1
    quality, rotation, width = net(tsdf)
    assert quality.shape == width.shape == (2, 1, 40, 40, 40)
    assert rotation.shape == (2, 4, 40, 40, 40)
    assert torch.all((quality >= 0) & (quality <= 1)) and torch.all(width >= 0)
    assert torch.allclose(rotation.norm(dim=1), torch.ones(2, 40, 40, 40), atol=1e-5)


def test_it_is_small_enough_to_ship():
    parameters = sum(p.numel() for p in VGNNet().parameters())
    assert parameters * 4 < 10 * 2**20  # float32 weights under the 10 MB a file


def test_other_resolutions_divisible_by_eight_and_refusals():
    quality, _, _ = VGNNet()(torch.zeros(1, 1, 16, 16, 16))
    assert quality.shape == (1, 1, 16, 16, 16)
    with pytest.raises(ValueError, match="divisible by 8"):
        VGNNet()(torch.zeros(1, 1, 20, 20, 20))
    with pytest.raises(ValueError, match=r"\(B, 1, R, R, R\)"):
        VGNNet()(torch.zeros(1, 2, 40, 40, 40))
    for bad in (
        {"channels": (16, 32)},
        {"kernels": (4, 3, 3)},
        {"head_kernel": 2},
        {"width_scale": 0.0},
    ):
        with pytest.raises(ValueError):
            VGNConfig(**bad)


def test_the_flip_is_a_half_turn_about_the_approach():
    rng = np.random.default_rng(0)
    q = Rotation.random(50, random_state=rng).as_quat()
    flipped = flip_about_approach(torch.as_tensor(q)).numpy()
    expected = (Rotation.from_quat(q) * Rotation.from_euler("z", 180, degrees=True)).as_quat()
    assert np.allclose(np.abs(np.sum(flipped * expected, axis=1)), 1.0)
    # the approach (+z) is kept, the closing axis (+y) reversed
    before, after = Rotation.from_quat(q).as_matrix(), Rotation.from_quat(flipped).as_matrix()
    assert np.allclose(after[:, :, 2], before[:, :, 2])
    assert np.allclose(after[:, :, 1], -before[:, :, 1])


def test_the_rotation_loss_forgives_the_half_turn_and_the_sign_only():
    rng = np.random.default_rng(1)
    q = torch.as_tensor(Rotation.random(20, random_state=rng).as_quat(), dtype=torch.float32)
    assert torch.allclose(rotation_loss(q, q), torch.zeros(20), atol=1e-6)
    assert torch.allclose(rotation_loss(-q, q), torch.zeros(20), atol=1e-6)
    assert torch.allclose(rotation_loss(flip_about_approach(q), q), torch.zeros(20), atol=1e-6)
    quarter = torch.as_tensor(
        (Rotation.from_quat(q.numpy()) * Rotation.from_euler("z", 90, degrees=True)).as_quat(),
        dtype=torch.float32,
    )
    assert torch.all(rotation_loss(quarter, q) > 0.25)


def test_the_heads_at_some_voxels_are_the_full_volumes_there():
    torch.manual_seed(1)
    net = VGNNet()
    tsdf = torch.rand(2, 1, 40, 40, 40) * 2 - 1
    quality, rotation, width = net(tsdf)
    index = torch.tensor([[0, 0, 0, 0], [1, 39, 39, 39], [0, 12, 30, 7], [1, 20, 0, 39]])
    q, r, w = net.heads_at(net.features(tsdf), index)
    b, i, j, k = index.unbind(1)
    assert torch.allclose(q, quality[b, 0, i, j, k], atol=1e-6)
    assert torch.allclose(r, rotation[b, :, i, j, k], atol=1e-5)
    assert torch.allclose(w, width[b, 0, i, j, k], atol=1e-7)
