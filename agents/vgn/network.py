"""VGN's network: a fully convolutional 3D network from a TSDF to a grasp per voxel.

Written from the paper (Breyer et al., "Volumetric Grasping Network", CoRL 2020): an encoder
of 3D convolutions that halves the volume three times, a decoder that brings it back to the
input's resolution, and three heads of one convolution each that predict, at every voxel,

- ``quality``: the probability that a grasp centred on the voxel holds, (B, 1, R, R, R) in
  [0, 1];
- ``rotation``: the gripper's orientation there, a unit quaternion xyzw, (B, 4, R, R, R);
- ``width``: the opening it needs, (B, 1, R, R, R) metres, at least 0.

A grasp's centre is our gripper frame's origin, between the pads (`grasp_env.grasps`); its
orientation the gripper frame's, +z the approach, +y the closing axis. A parallel jaw is the
same grasp turned half a turn about its approach, so the rotation loss (`rotation_loss`) takes
the nearer of the two quaternions.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["VGNConfig", "VGNNet", "flip_about_approach", "rotation_loss"]


@dataclass(frozen=True)
class VGNConfig:
    """The network's shape.

    The decoder's and the heads' kernels are 3 (VGN's paper uses 5 on the full-resolution
    layers): on one CPU core that makes a training step and a plan about 8x cheaper, and a
    3^3 kernel at 7.5 mm still spans 2.25 cm, about a finger pad.

    Attributes:
        channels: Channels of the encoder's three stages (the decoder mirrors them).
        kernels: Kernel sizes of the encoder's three stages (odd).
        decoder_kernel: Kernel size of the decoder's three convolutions (odd).
        head_kernel: Kernel size of the three heads (odd).
        width_scale: Metres the width head's output is multiplied by (its raw output stays
            near 1 for the gripper's openings).
    """

    channels: tuple[int, int, int] = (16, 32, 64)
    kernels: tuple[int, int, int] = (5, 3, 3)
    decoder_kernel: int = 3
    head_kernel: int = 3
    width_scale: float = 0.1

    def __post_init__(self) -> None:
        if len(self.channels) != 3 or any(int(c) < 1 for c in self.channels):
            raise ValueError(f"channels must be 3 positive ints, got {self.channels}")
        odd = (*self.kernels, self.decoder_kernel, self.head_kernel)
        if len(self.kernels) != 3 or any(int(k) < 1 or int(k) % 2 == 0 for k in odd):
            raise ValueError(
                "kernels must be 3 odd positive ints and decoder_kernel, head_kernel odd "
                f"positive ints, got {self.kernels}, {self.decoder_kernel}, {self.head_kernel}"
            )
        if not self.width_scale > 0:
            raise ValueError(f"width_scale must be positive, got {self.width_scale}")


def _conv(cin: int, cout: int, kernel: int, stride: int = 1) -> nn.Conv3d:
    return nn.Conv3d(cin, cout, kernel, stride=stride, padding=kernel // 2)


class VGNNet(nn.Module):
    """TSDF (B, 1, R, R, R) -> quality, rotation, width at every voxel (module doc).

    R must be divisible by 8 (40: VGN's).
    """

    def __init__(self, config: VGNConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or VGNConfig()
        c1, c2, c3 = (int(c) for c in config.channels)
        k1, k2, k3 = (int(k) for k in config.kernels)
        kd, kh = int(config.decoder_kernel), int(config.head_kernel)
        self.encoder = nn.ModuleList(
            [_conv(1, c1, k1, 2), _conv(c1, c2, k2, 2), _conv(c2, c3, k3, 2)]
        )
        self.decoder = nn.ModuleList([_conv(c3, c3, kd), _conv(c3, c2, kd), _conv(c2, c1, kd)])
        self.quality = _conv(c1, 1, kh)
        self.rotation = _conv(c1, 4, kh)
        self.width = _conv(c1, 1, kh)

    def features(self, tsdf: torch.Tensor) -> torch.Tensor:
        """The decoder's output, (B, C, R, R, R) with C the first stage's channels.

        Args: tsdf (B, 1, R, R, R), R divisible by 8.
        """
        if tsdf.ndim != 5 or tsdf.shape[1] != 1 or any(s % 8 for s in tsdf.shape[2:]):
            raise ValueError(
                f"tsdf must be (B, 1, R, R, R) with R divisible by 8, got {tuple(tsdf.shape)}"
            )
        size = tsdf.shape[2:]
        x = tsdf
        for conv in self.encoder:
            x = F.relu(conv(x))
        for k, conv in enumerate(self.decoder):
            x = F.relu(conv(x))
            scale = [s // 2 ** (2 - k) for s in size]  # back through 1/4, 1/2, 1
            x = F.interpolate(x, size=scale, mode="trilinear", align_corners=False)
        return x

    def forward(self, tsdf: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Args: tsdf (B, 1, R, R, R). Returns: quality, rotation, width (module doc)."""
        x = self.features(tsdf)
        quality = torch.sigmoid(self.quality(x))
        rotation = F.normalize(self.rotation(x), dim=1)
        width = F.softplus(self.width(x)) * self.config.width_scale
        return quality, rotation, width

    def heads_at(
        self, features: torch.Tensor, index: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The three heads at some voxels only: what `forward` gives there, for a fraction.

        Training needs the heads where grasps are labelled (a few hundred voxels of 64,000),
        and at full resolution the heads are most of a step's cost. Each head's convolution is
        evaluated as a dot product with the voxel's zero-padded neighbourhood.

        Args:
            features: (B, C, R, R, R) from `features`.
            index: (G, 4) int64 rows of (batch, i, j, k).

        Returns:
            quality (G,), rotation (G, 4) unit xyzw, width (G,) metres.
        """
        k = int(self.config.head_kernel)
        pad = k // 2
        padded = F.pad(features, (pad,) * 6)
        steps = torch.arange(k, device=features.device)
        offsets = torch.stack(torch.meshgrid(steps, steps, steps, indexing="ij"), dim=-1)
        at = index[:, None, 1:] + offsets.reshape(1, -1, 3)  # (G, k^3, 3), padded coordinates
        patches = padded[index[:, None, 0], :, at[..., 0], at[..., 1], at[..., 2]]
        patches = patches.permute(0, 2, 1).reshape(len(index), -1)  # (G, C * k^3), conv order

        def head(conv: nn.Conv3d) -> torch.Tensor:
            return patches @ conv.weight.reshape(conv.out_channels, -1).T + conv.bias

        quality = torch.sigmoid(head(self.quality))[:, 0]
        rotation = F.normalize(head(self.rotation), dim=1)
        width = F.softplus(head(self.width))[:, 0] * self.config.width_scale
        return quality, rotation, width


def flip_about_approach(quaternions: torch.Tensor) -> torch.Tensor:
    """(N, 4) xyzw quaternions turned half a turn about their own +z (the approach).

    q * (0, 0, 1, 0) in xyzw: the same parallel-jaw grasp with its closing axis reversed.
    """
    x, y, z, w = quaternions.unbind(-1)
    return torch.stack([y, -x, w, -z], dim=-1)


def rotation_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(N,) 1 - |<q, q*>| against the nearer of the target and its flip (both (N, 4) xyzw)."""
    plain = 1.0 - torch.abs(torch.sum(predicted * target, dim=-1))
    flipped = 1.0 - torch.abs(torch.sum(predicted * flip_about_approach(target), dim=-1))
    return torch.minimum(plain, flipped)
