"""The critic's networks room: shape network, baseline and geometry-aware outcome networks (torch).

Everything here is a `torch.nn.Module` plus its frozen config; the learning-free inputs live
in `critic.inputs`, data in `critic.data`, training in `critic.train`.

Every outcome network has one interface (`OutcomeNet`), split where the work is:

- ``encode(views)``, once per image: everything that depends on the view alone (the image
  code; for the geometry-aware network also the shape code and the decoded feature volume);
- ``score(encoding, position, rotation)``, per pose: the network builds its own per-pose
  inputs from the encoding (pose features; the geometry-aware network also its local crop)
  and returns one success logit per pose.

Callers never ask which network they hold; what differs between the networks (the shape
network, its parameter group, its frozen state) is asked of the network itself.

The shape network: a 2D encoder to a 256-d shape code, and a small 3D U-net (32^3 -> 4^3 ->
32^3) that also reads the depth image lifted into the grid (`critic.inputs.lift_depth`): the
view already says which voxels are seen empty, which lie on the seen surface and which are
hidden, so the decoder only completes the hidden side from the code. It ends in C = 8
channels at 32^3: channel 0 the occupancy logit, the rest a feature volume for the outcome
network. The local shape feature is read per pose by one batched `grid_sample` at 4 x 8 x 6
jaw-aligned points (`critic.inputs.CropBox`, sized from the gripper in the config) and one
strided 3D conv. Per-image terms pass their first linear layer once per image and are
broadcast over the poses. Both outcome networks get the same pose features, so the measured
difference between them is the shape. Why these choices, and what they cost: ``docs/
critic_design.md`` (figures from ``python benchmarks/critic_throughput.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from critic.grid import RESOLUTION
from critic.inputs import CROP_SHAPE, CROP_SIDE_MARGIN_M, CropBox, crop_coords, pose_input
from grasp_env.gripper import GripperConfig

__all__ = [
    "OUTCOME_KINDS",
    "BaselineNet",
    "EncoderConfig",
    "GeometryAwareNet",
    "OutcomeConfig",
    "OutcomeNet",
    "ShapeConfig",
    "ShapeNet",
    "build_outcome",
]

if RESOLUTION != 32:  # a module-level fact of critic.grid, not user input
    raise ImportError("the shape decoder's U-net is built for the 32^3 grid of critic.grid")

IMAGE_CHANNELS = 5
CAMERA_FEATURES = 12
POSE_FEATURES = 18
LIFT_CHANNELS = 3
OUTCOME_KINDS: tuple[str, ...] = ("baseline", "geometry-aware")
"""The outcome networks `build_outcome` makes (`OutcomeConfig.kind`)."""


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
        gripper: The gripper the network scores grasps of; the local crop's box derives from
            it (`crop`), and a critic used with another gripper says so (`critic.api`).
        crop_side_margin_m: How far the local crop reaches past each side of the fingers,
            across them (`CropBox.for_gripper`), metres in [0, 0.05]. Defaults to
            `critic.inputs.CROP_SIDE_MARGIN_M`, 1 mm (the box of every shipped critic; the
            same 4 x 8 x 6 samples either way).
    """

    kind: str = "geometry-aware"
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    hidden: tuple[int, ...] = (256, 128)
    local_channels: int = 32
    shape: ShapeConfig = field(default_factory=ShapeConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    crop_side_margin_m: float = CROP_SIDE_MARGIN_M

    def __post_init__(self) -> None:
        if self.kind not in OUTCOME_KINDS:
            raise ValueError(f"kind must be one of {OUTCOME_KINDS}, got {self.kind!r}")
        margin = self.crop_side_margin_m
        if not (isinstance(margin, (int, float)) and 0.0 <= margin <= 0.05):
            raise ValueError(f"crop_side_margin_m must be metres in [0, 0.05], got {margin!r}")
        if not isinstance(self.gripper, GripperConfig):
            raise TypeError(f"gripper must be a GripperConfig, got {type(self.gripper).__name__}")

    @property
    def reads_shape(self) -> bool:
        """Whether the network reads a shape network (and so needs stage 1's weights)."""
        return _NETWORKS[self.kind].reads_shape

    @property
    def crop(self) -> CropBox:
        """The local crop's box in the gripper frame (`CropBox.for_gripper`)."""
        return CropBox.for_gripper(self.gripper, self.crop_side_margin_m)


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
        # At 32^3 only cheap layers (a 3x3x3 conv there is PyTorch's slow path on the CPU,
        # docs/critic_design.md): a kernel-2 transposed conv from 16^3 plus a 1x1x1 conv.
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


class OutcomeNet(nn.Module):
    """The one interface of the outcome networks: encode a view batch once, score poses on it.

    ``views`` is `critic.inputs.view_batch`'s dict for B views; ``position`` (B, N, 3) and
    ``rotation`` (B, N, 3, 3) are N world poses per view (`critic.inputs.pose_rotations`).
    """

    reads_shape: bool = False
    """Whether the network has a shape network (`occupancy`, `load_shape` work)."""

    def __init__(self, config: OutcomeConfig) -> None:
        super().__init__()
        self.config = config

    def encode(self, views: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Per-image part: B views -> a dict of (B, ...) tensors that `score` reads."""
        raise NotImplementedError

    def score(
        self, encoding: dict[str, torch.Tensor], position: torch.Tensor, rotation: torch.Tensor
    ) -> torch.Tensor:
        """Per-pose part: (B, N) success logits of the poses on the encoded views."""
        raise NotImplementedError

    def forward(
        self, views: dict[str, torch.Tensor], position: torch.Tensor, rotation: torch.Tensor
    ) -> torch.Tensor:
        """``score(encode(views), position, rotation)``: (B, N) logits."""
        return self.score(self.encode(views), position, rotation)

    def _view_geometry(self, views: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """What per-pose inputs need of the views: camera, placement point, grid corner."""
        return {k: views[k] for k in ("view_matrix", "placement", "lower")}

    def _pose_features(
        self, encoding: dict[str, torch.Tensor], position: torch.Tensor, rotation: torch.Tensor
    ) -> torch.Tensor:
        return pose_input(position, rotation, encoding["view_matrix"], encoding["placement"])

    # -- what the networks differ in, asked of the network ------------------------------------
    def occupancy(self, encoding: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, 32, 32, 32) predicted occupancy probabilities of the encoded views.

        Raises:
            ValueError: for a network without a shape network.
        """
        raise ValueError(
            f"the {self.config.kind!r} critic has no shape network; load 'geometry-aware'"
        )

    def load_shape(self, state: dict[str, torch.Tensor]) -> None:
        """Load a stage-1 shape network's weights.

        Raises:
            ValueError: for a network without a shape network.
        """
        raise ValueError(f"the {self.config.kind!r} network reads no shape network")

    def parameter_groups(
        self, lr: float, fine_tune: bool, shape_lr_scale: float
    ) -> list[dict[str, object]]:
        """Adam parameter groups: everything at `lr` (networks with a shape network override).

        Args:
            lr: The learning rate.
            fine_tune: Whether a shape network, if any, is trained too.
            shape_lr_scale: Its learning-rate factor when fine-tuned.
        """
        return [{"params": list(self.parameters())}]


class BaselineNet(OutcomeNet):
    """The paper's baseline: image (state) encoder + grasp pose -> success logit."""

    def __init__(self, config: OutcomeConfig) -> None:
        super().__init__(config)
        self.encoder = ImageEncoder(config.encoder)
        self.head = _OutcomeHead(config.encoder.code_dim, POSE_FEATURES, config.hidden)

    def encode(self, views: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Per-image part: the image code (B, D) and the views' geometry."""
        return {
            "image_code": self.encoder(views["image"], views["camera"]),
            **self._view_geometry(views),
        }

    def score(
        self, encoding: dict[str, torch.Tensor], position: torch.Tensor, rotation: torch.Tensor
    ) -> torch.Tensor:
        """Per-pose part: pose features (B, N, 18) -> (B, N) logits."""
        return self.head(encoding["image_code"], self._pose_features(encoding, position, rotation))


class GeometryAwareNet(OutcomeNet):
    """Image + pose + global shape code + local shape crop -> success logit.

    The shape network is a submodule, frozen or fine-tuned (`parameter_groups`); a frozen
    shape network stays in evaluation mode while the rest trains.
    """

    reads_shape = True

    def __init__(self, config: OutcomeConfig) -> None:
        super().__init__(config)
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
        self.crop = config.crop
        self._shape_frozen = False

    def encode(self, views: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Per-image part: image code, shape code, the feature volume and the views' geometry."""
        shape_code, volume = self.shape(views["image"], views["camera"], views["lifted"])
        features = torch.cat([torch.sigmoid(volume[:, :1]), volume[:, 1:]], dim=1)
        if not self.training:
            # `score` samples the volume per pose (`grid_sample`, which reads a voxel's
            # channels one after another); stored channels-last they lie side by side. The
            # same values in another memory order: the same samples, bit for bit, sooner.
            features = features.contiguous(memory_format=torch.channels_last_3d)
        return {
            "image_code": self.encoder(views["image"], views["camera"]),
            "shape_code": shape_code,
            "volume": features,
            **self._view_geometry(views),
        }

    def score(
        self, encoding: dict[str, torch.Tensor], position: torch.Tensor, rotation: torch.Tensor
    ) -> torch.Tensor:
        """Per-pose part: pose features and the local crop -> (B, N) logits."""
        b, n = position.shape[:2]
        crop = crop_coords(position, rotation, self.crop, encoding["lower"])
        volume = encoding["volume"]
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
        image_terms = torch.cat([encoding["image_code"], encoding["shape_code"]], dim=1)
        pose = self._pose_features(encoding, position, rotation)
        return self.head(image_terms, torch.cat([pose, local], dim=-1))

    def occupancy(self, encoding: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, 32, 32, 32) predicted occupancy probabilities of the encoded views."""
        return encoding["volume"][:, 0]

    def load_shape(self, state: dict[str, torch.Tensor]) -> None:
        """Load a stage-1 shape network's weights."""
        self.shape.load_state_dict(state)

    def parameter_groups(
        self, lr: float, fine_tune: bool, shape_lr_scale: float
    ) -> list[dict[str, object]]:
        """The shape network trains at ``lr * shape_lr_scale`` if fine-tuned, else not at all."""
        self._shape_frozen = not fine_tune
        self.shape.requires_grad_(fine_tune)
        rest = [p for n, p in self.named_parameters() if not n.startswith("shape.")]
        groups: list[dict[str, object]] = [{"params": rest}]
        if fine_tune:
            groups.append({"params": list(self.shape.parameters()), "lr": lr * shape_lr_scale})
        return groups

    def train(self, mode: bool = True) -> GeometryAwareNet:
        """As `nn.Module.train`, but a frozen shape network stays in evaluation mode."""
        super().train(mode)
        if self._shape_frozen:
            self.shape.eval()
        return self


_NETWORKS: dict[str, type[OutcomeNet]] = {
    "baseline": BaselineNet,
    "geometry-aware": GeometryAwareNet,
}


def build_outcome(config: OutcomeConfig) -> OutcomeNet:
    """The outcome network a config describes."""
    return _NETWORKS[config.kind](config)
