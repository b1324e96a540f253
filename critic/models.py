"""The critic's networks room: shape network, baseline and geometry-aware outcome networks (torch).

Everything here is a `torch.nn.Module` plus its frozen config; data handling lives in
`critic.inputs` and `critic.data`, training in `critic.train`.

Design notes (measured on the project's 2-core CPU, PyTorch 2.13; ``benchmarks/
critic_throughput.py`` reproduces the figures):

- Inputs are 64 x 64 (the dataset's 128 x 128 halved). The encoders see RGB, depth relative to
  the placement point and the mask, plus the camera (12 numbers), because the grid is
  world-aligned and does not turn with the camera.
- Shape network: a 2D encoder to a 256-d shape code, and a 3D decoder to the 32^3 grid that
  also reads the depth image lifted into the grid (`critic.inputs.lift_depth`, learning-free):
  the view already says which voxels are seen empty, which lie on the seen surface and which are
  hidden, so the decoder only has to complete the hidden side from the code. The decoder is a
  small U-net (32^3 -> 4^3 -> 32^3) that ends in C = 8 channels at 32^3: channel 0 is the
  occupancy logit, the rest a feature volume for the outcome network. It is decoded once per
  image.
- Local shape feature: instead of a 3D conv per pose over a crop cut from the grid (0.9-4.5K
  poses/s in CRITIC_NOTES.md), the 3D convolutions run once per image in the decoder, and per
  pose one batched `grid_sample` reads the C = 8 channels at 4 x 8 x 6 jaw-aligned points
  (1,536 values), which one strided 3D conv (kernel 2) and the MLP combine. Per image: encode,
  decode; per pose: sample and combine.
- Outcome networks: per-image terms (the image code, the shape code) pass their first linear
  layer once per image and are broadcast over the poses; a pose adds its pose features and
  (geometry-aware) its local feature. Both networks get the same pose features (camera frame
  and world frame), so the measured difference between them is the shape.

Measured (2 threads, nothing else running; `benchmarks/critic_throughput.py --data data/full`):

- geometry-aware scoring, one image, 4,096 poses per call: 34,300 poses/s (119 ms a call);
  its image encoding (lift + shape network + image encoder): 12 ms;
- baseline scoring / encoding: 1.38 M poses/s / 3.5 ms;
- stage 1 step, 16 scenes x 4 views projected at 32 x 32, 32 samples per ray: 0.30 s
  (54 scenes/s); stage 2 step, 16 scenes x 30 grasps: geometry-aware (frozen) 0.11 s,
  baseline 0.036 s (fine-tuned: 0.24 s, from the run's ``elapsed_s``).

Measured once with throwaway probes while designing (no script reproduces these):

- a 3x3x3 conv at 32^3 (11 -> 8 channels, batch 16, forward + backward): about 1 s, as
  PyTorch runs `slow_conv3d`, hence none at 32^3; the kernel-2 transposed conv plus the 1x1x1
  conv used instead: about 0.05 s; 64 samples per ray instead of 32: about 3.5x slower;
- without the occupancy prior at initialization (`ShapeNet._init_occupancy_prior`) the first
  steps of stage 1 carve everything away (silhouette IoU 0.01 after 40 steps on ``small``,
  0.51 with it).

Parameters: shape network 2.5 M, geometry-aware (with its shape network) 4.5 M, baseline 1.7 M.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from critic.grid import RESOLUTION
from critic.inputs import CROP_SHAPE

__all__ = [
    "EncoderConfig",
    "GeometryAwareNet",
    "BaselineNet",
    "OutcomeConfig",
    "ShapeConfig",
    "ShapeNet",
    "build_outcome",
]

IMAGE_CHANNELS = 5
CAMERA_FEATURES = 12
POSE_FEATURES = 18
LIFT_CHANNELS = 3


@dataclass(frozen=True)
class EncoderConfig:
    """The 2D image encoder (four stride-2 convolutions, then two linear layers).

    Attributes:
        image_size: Input side, pixels.
        widths: Channels of the four convolutions.
        code_dim: Size of the output code.
    """

    image_size: int = 64
    widths: tuple[int, ...] = (32, 64, 128, 128)
    code_dim: int = 256

    def __post_init__(self) -> None:
        if self.image_size % (2 ** len(self.widths)):
            raise ValueError(
                f"image_size {self.image_size} must be divisible by 2**{len(self.widths)}"
            )


@dataclass(frozen=True)
class ShapeConfig:
    """The shape network.

    Attributes:
        encoder: The image encoder.
        widths: Channels of the 3D U-net at 16^3, 8^3 and 4^3.
        feature_channels: Channels of the output volume (occupancy logit included).
    """

    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    widths: tuple[int, int, int] = (16, 32, 64)
    feature_channels: int = 8


@dataclass(frozen=True)
class OutcomeConfig:
    """An outcome network.

    Attributes:
        kind: ``"baseline"`` (image + pose) or ``"geometry-aware"`` (+ shape code and crop).
        encoder: Its own image (state) encoder.
        hidden: Widths of the MLP's hidden layers.
        local_channels: Output channels of the strided 3D conv over the crop.
        shape: The shape network it reads (geometry-aware only).
    """

    kind: str = "geometry-aware"
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    hidden: tuple[int, ...] = (256, 128)
    local_channels: int = 32
    shape: ShapeConfig = field(default_factory=ShapeConfig)

    def __post_init__(self) -> None:
        if self.kind not in ("baseline", "geometry-aware"):
            raise ValueError(f"kind must be 'baseline' or 'geometry-aware', got {self.kind!r}")


class ImageEncoder(nn.Module):
    """(B, 5, S, S) image + (B, 12) camera -> (B, code_dim)."""

    def __init__(self, config: EncoderConfig) -> None:
        super().__init__()
        layers, channels = [], IMAGE_CHANNELS
        for width in config.widths:
            layers += [nn.Conv2d(channels, width, 4, stride=2, padding=1), nn.ReLU(inplace=True)]
            channels = width
        self.convs = nn.Sequential(*layers)
        with torch.no_grad():  # the flattened size from a dummy pass, not by hand
            size = self.convs(torch.zeros(1, IMAGE_CHANNELS, config.image_size, config.image_size))
        self.fc = nn.Sequential(
            nn.Linear(size.numel() + CAMERA_FEATURES, 2 * config.code_dim),
            nn.ReLU(inplace=True),
            nn.Linear(2 * config.code_dim, config.code_dim),
        )

    def forward(self, image: torch.Tensor, camera: torch.Tensor) -> torch.Tensor:
        """Encode; image (B, 5, S, S), camera (B, 12) -> (B, code_dim)."""
        return self.fc(torch.cat([self.convs(image).flatten(1), camera], dim=1))


def _conv3(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv3d(cin, cout, 3, stride, 1), nn.ReLU(inplace=True))


def _up3(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.ConvTranspose3d(cin, cout, 4, 2, 1), nn.ReLU(inplace=True))


class ShapeNet(nn.Module):
    """Image + camera + lifted depth -> shape code and the 32^3 feature volume.

    forward(image (B, 5, 64, 64), camera (B, 12), lifted (B, 3, 32, 32, 32)) returns
    ``code`` (B, 256) and ``volume`` (B, C, 32, 32, 32), channel 0 the occupancy logit.
    """

    def __init__(self, config: ShapeConfig) -> None:
        super().__init__()
        self.config = config
        w16, w8, w4 = config.widths
        self.encoder = ImageEncoder(config.encoder)
        self.down16 = _conv3(LIFT_CHANNELS, w16, 2)
        self.down8 = _conv3(w16, w8, 2)
        self.down4 = _conv3(w8, w8, 2)
        self.code_to_grid = nn.Linear(config.encoder.code_dim, w8 * 4**3)
        self.mid = _conv3(2 * w8, w4)
        self.up8 = _up3(w4, w8)
        self.fuse8 = _conv3(2 * w8, w8)
        self.up16 = _up3(w8, w16)
        self.fuse16 = _conv3(2 * w16, w16)
        # At 32^3 only cheap layers (a 3x3x3 conv there costs ~1 s per batch of 16 here):
        # a kernel-2 transposed conv from 16^3 plus a 1x1x1 conv of the lifted depth.
        self.up32 = nn.ConvTranspose3d(w16, config.feature_channels, 2, stride=2)
        self.skip32 = nn.Conv3d(LIFT_CHANNELS, config.feature_channels, 1)
        self._init_occupancy_prior()

    @torch.no_grad()
    def _init_occupancy_prior(self) -> None:
        """Start the occupancy logit at the lifted view's hull.

        Occupied on and behind the seen surface inside the silhouette, empty in front of it
        and outside; the decoder learns the correction (without this prior the first steps
        carve everything away).
        """
        sdf, mask, _ = range(LIFT_CHANNELS)
        self.skip32.weight[0].zero_()
        self.skip32.weight[0, sdf] = 4.0
        self.skip32.weight[0, mask] = 6.0
        self.skip32.bias[0] = -6.0
        self.up32.weight[:, 0].zero_()
        self.up32.bias[0] = 0.0

    def forward(
        self, image: torch.Tensor, camera: torch.Tensor, lifted: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """See the class doc."""
        code = self.encoder(image, camera)
        s16 = self.down16(lifted)
        s8 = self.down8(s16)
        s4 = self.down4(s8)
        g = self.code_to_grid(code).reshape(s4.shape)
        x = self.mid(torch.cat([s4, F.relu(g)], dim=1))
        x = self.fuse8(torch.cat([self.up8(x), s8], dim=1))
        x = self.fuse16(torch.cat([self.up16(x), s16], dim=1))
        x = self.up32(x) + self.skip32(lifted)
        return code, x

    @staticmethod
    def occupancy(volume: torch.Tensor) -> torch.Tensor:
        """(B, C, 32, 32, 32) volume -> (B, 1, 32, 32, 32) occupancy probabilities."""
        return torch.sigmoid(volume[:, :1])


class _OutcomeHead(nn.Module):
    """Per-image terms once, per-pose terms per pose, then an MLP to one logit."""

    def __init__(self, image_dims: int, pose_dims: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.image_in = nn.Linear(image_dims, hidden[0])
        self.pose_in = nn.Linear(pose_dims, hidden[0], bias=False)
        layers: list[nn.Module] = []
        for a, b in zip(hidden[:-1], hidden[1:], strict=True):
            layers += [nn.Linear(a, b), nn.ReLU(inplace=True)]
        self.mlp = nn.Sequential(*layers, nn.Linear(hidden[-1], 1))

    def forward(self, image_terms: torch.Tensor, pose_terms: torch.Tensor) -> torch.Tensor:
        """image_terms (B, Di), pose_terms (B, N, Dp) -> (B, N) logits."""
        h = self.image_in(image_terms)[:, None, :] + self.pose_in(pose_terms)
        return self.mlp(F.relu(h))[..., 0]


class BaselineNet(nn.Module):
    """The paper's baseline: image (state) encoder + grasp pose -> success logit.

    forward(image (B, 5, 64, 64), camera (B, 12), pose (B, N, 18)) -> (B, N) logits;
    `encode` and `score` split it into the per-image and per-pose parts.
    """

    def __init__(self, config: OutcomeConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = ImageEncoder(config.encoder)
        self.head = _OutcomeHead(config.encoder.code_dim, POSE_FEATURES, config.hidden)

    def encode(self, image: torch.Tensor, camera: torch.Tensor, **_: torch.Tensor) -> dict:
        """Per-image part: {"image_code": (B, D)}."""
        return {"image_code": self.encoder(image, camera)}

    def score(self, encoded: dict, pose: torch.Tensor, **_: torch.Tensor) -> torch.Tensor:
        """Per-pose part: encoded (from `encode`), pose (B, N, 18) -> (B, N) logits."""
        return self.head(encoded["image_code"], pose)

    def forward(self, image, camera, pose, **extra) -> torch.Tensor:
        """See the class doc."""
        return self.score(self.encode(image, camera, **extra), pose, **extra)


class GeometryAwareNet(nn.Module):
    """Image + pose + global shape code + local shape crop -> success logit.

    The shape network is a submodule (frozen or fine-tuned by the trainer). ``encode`` takes
    the image, camera and lifted depth; ``score`` takes the pose features and the crop's
    sample coordinates (`critic.grid.sample_coords` of `critic.inputs.crop_points`,
    (B, N, 4, 8, 6, 3)).
    """

    def __init__(self, config: OutcomeConfig) -> None:
        super().__init__()
        self.config = config
        self.shape = ShapeNet(config.shape)
        self.encoder = ImageEncoder(config.encoder)
        c = config.shape.feature_channels
        self.local = nn.Sequential(
            nn.Conv3d(c, config.local_channels, 2, stride=2), nn.ReLU(inplace=True)
        )
        local_dims = config.local_channels * (
            (CROP_SHAPE[0] // 2) * (CROP_SHAPE[1] // 2) * (CROP_SHAPE[2] // 2)
        )
        image_dims = config.encoder.code_dim + config.shape.encoder.code_dim
        self.head = _OutcomeHead(image_dims, POSE_FEATURES + local_dims, config.hidden)

    def encode(
        self, image: torch.Tensor, camera: torch.Tensor, lifted: torch.Tensor, **_: torch.Tensor
    ) -> dict:
        """Per-image part: image code, shape code and the feature volume."""
        shape_code, volume = self.shape(image, camera, lifted)
        features = torch.cat([torch.sigmoid(volume[:, :1]), volume[:, 1:]], dim=1)
        return {
            "image_code": self.encoder(image, camera),
            "shape_code": shape_code,
            "volume": features,
        }

    def score(
        self, encoded: dict, pose: torch.Tensor, crop: torch.Tensor, **_: torch.Tensor
    ) -> torch.Tensor:
        """Per-pose part: pose (B, N, 18), crop coords (B, N, 4, 8, 6, 3) -> (B, N) logits."""
        b, n = pose.shape[:2]
        volume = encoded["volume"]
        sampled = F.grid_sample(
            volume,
            crop.reshape(b, n * CROP_SHAPE[0], CROP_SHAPE[1], CROP_SHAPE[2], 3),
            mode="bilinear",
            padding_mode="zeros",
            align_corners=False,
        )  # (B, C, N * 4, 8, 6)
        c = volume.shape[1]
        sampled = (
            sampled.reshape(b, c, n, *CROP_SHAPE).transpose(1, 2).reshape(b * n, c, *CROP_SHAPE)
        )
        local = self.local(sampled).reshape(b, n, -1)
        image_terms = torch.cat([encoded["image_code"], encoded["shape_code"]], dim=1)
        return self.head(image_terms, torch.cat([pose, local], dim=-1))

    def forward(self, image, camera, pose, lifted, crop) -> torch.Tensor:
        """See the class doc."""
        return self.score(self.encode(image, camera, lifted), pose, crop)


def build_outcome(config: OutcomeConfig) -> nn.Module:
    """The outcome network a config describes."""
    return BaselineNet(config) if config.kind == "baseline" else GeometryAwareNet(config)


assert RESOLUTION == 32, "the decoder's U-net is built for the 32^3 grid of critic.grid"
