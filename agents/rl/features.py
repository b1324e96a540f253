"""RL features room: the networks that read a VRGrasp-v0 observation for a policy (torch).

SB3 builds one inside every policy (``policy_kwargs["features_extractor_class"]``): `GraspFeatures`
(trained from scratch) or `CriticEncoderFeatures` (the critic's pretrained image encoder,
frozen; it loads the critic's weights through `critic.load`). They touch neither the env nor
SB3's algorithms. `GraspFeatures` reads any observation of `grasp_env.envs.designs`:
VRGrasp-v0's full one (rgb, depth, mask, matrices), the compact one (a 64 x 64 depth crop,
optionally its mask, and the camera and object vectors) or the height map (a 64 x 64 x 3 map
in the object frame, the action's scale and the camera), told apart by the space's keys.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from types import MappingProxyType

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F

from grasp_env.envs.designs import DEPTH_RANGE_M

__all__ = [
    "COMPACT_KEYS",
    "COMPACT_VECTOR_SCALE",
    "HEIGHTMAP_KEYS",
    "HEIGHTMAP_VECTOR_SCALE",
    "DEPTH_CENTER_M",
    "DEPTH_SCALE_M",
    "IMAGE_CHANNELS",
    "MATRIX_KEYS",
    "OBSERVATION_KEYS",
    "CriticEncoderFeatures",
    "GraspFeatures",
    "features_class",
    "is_compact",
    "is_heightmap",
]

DEPTH_CENTER_M = 0.5
"""Depth maps to ``(depth - 0.5 m) / 0.25 m`` clipped to [-2, 2]: 0.5 m is the default camera's
distance to its aim point, so 0 to 1 m (object and table) spans the range and the background
(``far`` = 2.5 m) saturates at +2."""
DEPTH_SCALE_M = 0.25
IMAGE_CHANNELS: Mapping[str, int] = MappingProxyType({"rgb": 3, "depth": 1, "mask": 1})
"""The image keys of a VRGrasp-v0 observation and their channel counts."""
MATRIX_KEYS: tuple[str, ...] = ("view_matrix", "projection_matrix")
OBSERVATION_KEYS: tuple[str, ...] = (*IMAGE_CHANNELS, *MATRIX_KEYS)
"""Every key a policy of the full observation reads."""
COMPACT_KEYS: tuple[str, ...] = ("depth", "camera", "object")
"""The keys a policy of the compact observation reads (``mask`` too where the space has it)."""
COMPACT_VECTOR_SCALE: Mapping[str, tuple[float, ...]] = MappingProxyType(
    {"camera": (0.5, 0.5, 0.5, 1.0, 1.0, 1.0), "object": (0.1,) * 7}
)
"""The compact vectors are divided by these (metres; the axis is unit) to be of order 1: the eye
is about 0.5 m from the object, the object's box about 0.1 m."""


HEIGHTMAP_KEYS: tuple[str, ...] = ("heightmap", "scale", "camera")
"""The keys a policy of the height-map observation reads."""
HEIGHTMAP_VECTOR_SCALE: Mapping[str, tuple[float, ...]] = MappingProxyType(
    {"scale": (0.1,) * 5, "camera": COMPACT_VECTOR_SCALE["camera"]}
)
"""The height map's vectors are divided by these (metres; the axis is unit)."""
HEIGHT_SCALE_M = 0.1
"""The height channel is divided by 0.1 m (heights up to 0.32 m)."""


def is_heightmap(observation_space: spaces.Space) -> bool:
    """Whether a Dict space is the height-map observation's (a ``heightmap`` key)."""
    return "heightmap" in getattr(observation_space, "spaces", {})


def is_compact(observation_space: spaces.Space) -> bool:
    """Whether a Dict space is the compact observation's (``camera`` and no ``rgb``)."""
    keys = getattr(observation_space, "spaces", {})
    return "camera" in keys and "rgb" not in keys and "heightmap" not in keys


def _layout(key: str, space: spaces.Space, channels: int) -> str:
    """``"first"`` for (C, H, W), ``"last"`` for (H, W, C)."""
    shape = getattr(space, "shape", None)
    if not isinstance(space, spaces.Box) or shape is None or len(shape) != 3:
        raise ValueError(f"observation space {key!r} must be a 3-D Box, got {space}")
    if shape[-1] == channels:
        return "last"
    if shape[0] == channels:
        return "first"
    raise ValueError(
        f"observation space {key!r} must have {channels} channel(s) first or last, got {shape}"
    )


def _channels_first(x: torch.Tensor, layout: str) -> torch.Tensor:
    """A batch of one image key as (B, C, H, W) float32, from `_layout`'s layout."""
    x = x.float()
    if layout == "first":
        return x
    if x.shape[-1] == 1:  # (B, H, W, 1) -> (B, 1, H, W) is the same memory: no copy
        return x.reshape(x.shape[0], 1, *x.shape[1:3])
    return x.permute(0, 3, 1, 2)


def _image_cnn(channels: int) -> nn.Sequential:
    """Four stride-2 convolutions (16, 32, 64, 64 channels), flattened: both layouts' CNN."""
    return nn.Sequential(
        nn.Conv2d(channels, 16, 5, stride=2, padding=2),
        nn.ReLU(),
        nn.Conv2d(16, 32, 3, stride=2, padding=1),
        nn.ReLU(),
        nn.Conv2d(32, 64, 3, stride=2, padding=1),
        nn.ReLU(),
        nn.Conv2d(64, 64, 3, stride=2, padding=1),
        nn.ReLU(),
        nn.Flatten(),
    )


class GraspFeatures(BaseFeaturesExtractor):
    """A small CNN over the observation's image, concatenated with an MLP over its vectors.

    The full observation: the image is 5 channels, rgb / 255, depth as
    ``(depth - DEPTH_CENTER_M) / DEPTH_SCALE_M`` clipped to [-2, 2], and the 0/1 mask,
    average-pooled to ``image_size`` x ``image_size``, then four stride-2 convolutions; the MLP
    reads the two camera matrices (32 numbers).

    The compact observation (`grasp_env.envs.designs.CompactObservation`): the image is the
    64 x 64 depth crop divided by its range (0.25 m, so in [-1, 1]) and, where the space has it,
    the mask crop, through the same four convolutions; the MLP reads ``camera`` (6) and
    ``object`` (7) divided by `COMPACT_VECTOR_SCALE`.

    The height map (`grasp_env.envs.designs.HeightmapObservation`): the image is its three
    channels, the height divided by 0.1 m, the object and seen flags, through the same four
    convolutions; the MLP reads ``scale`` (5) and ``camera`` (6) divided by
    `HEIGHTMAP_VECTOR_SCALE`.

    Each image key may be channel-first or channel-last (SB3 transposes only ``rgb``, see
    `agents.rl`); the layout is read from the space.

    Args:
        observation_space: An observation's Dict space, possibly with transposed image keys.
        features_dim: Size of the output vector. Defaults to 256.
        image_size: Side the image is pooled to, pixels. Defaults to 64.

    Raises:
        ValueError: If a key is missing or has an unexpected shape.
    """

    def __init__(
        self, observation_space: spaces.Dict, features_dim: int = 256, image_size: int = 64
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            raise ValueError(f"GraspFeatures needs a Dict space, got {observation_space}")
        compact, heightmap = is_compact(observation_space), is_heightmap(observation_space)
        keys = COMPACT_KEYS if compact else HEIGHTMAP_KEYS if heightmap else OBSERVATION_KEYS
        missing = [k for k in keys if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"observation space lacks {missing}; expected VRGrasp-v0's")
        if features_dim < 1 or image_size < 8:
            raise ValueError(
                f"features_dim must be >= 1 and image_size >= 8, got {features_dim}, {image_size}"
            )
        super().__init__(observation_space, features_dim)
        self.compact = compact
        self.heightmap = heightmap
        if compact:
            channels = {k: 1 for k in ("depth", "mask") if k in observation_space.spaces}
            self._build_crop(observation_space, features_dim, image_size, channels)
            return
        if heightmap:
            self._build_crop(observation_space, features_dim, image_size, {"heightmap": 3})
            return
        self.layouts = {k: _layout(k, observation_space[k], c) for k, c in IMAGE_CHANNELS.items()}
        sizes = {
            k: tuple(
                observation_space[k].shape[1:] if lay == "first" else observation_space[k].shape[:2]
            )
            for k, lay in self.layouts.items()
        }
        if len(set(sizes.values())) != 1:
            raise ValueError(f"rgb, depth and mask must have one height and width, got {sizes}")
        for key in MATRIX_KEYS:
            if observation_space[key].shape != (16,):
                raise ValueError(f"{key!r} must be (16,), got {observation_space[key].shape}")
        self.image_size = int(image_size)
        self.cnn = _image_cnn(5)
        with torch.no_grad():
            n_cnn = self.cnn(torch.zeros(1, 5, self.image_size, self.image_size)).shape[1]
        self.matrices = nn.Sequential(nn.Linear(32, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(n_cnn + 64, features_dim), nn.ReLU())

    @property
    def vector_scales(self) -> Mapping[str, tuple[float, ...]]:
        """The vectors the MLP reads and what each is divided by (compact and height map)."""
        return HEIGHTMAP_VECTOR_SCALE if self.heightmap else COMPACT_VECTOR_SCALE

    def _build_crop(
        self,
        observation_space: spaces.Dict,
        features_dim: int,
        image_size: int,
        channels: Mapping[str, int],
    ) -> None:
        """The compact or height-map network: the image keys' CNN, the vectors' MLP."""
        self.layouts = {k: _layout(k, observation_space[k], c) for k, c in channels.items()}
        for key, scale in self.vector_scales.items():
            if observation_space[key].shape != (len(scale),):
                raise ValueError(
                    f"{key!r} must be ({len(scale)},), got {observation_space[key].shape}"
                )
        self.image_size = int(image_size)
        n_channels = sum(channels.values())
        self.cnn = _image_cnn(n_channels)
        with torch.no_grad():
            size = (1, n_channels, self.image_size, self.image_size)
            n_cnn = self.cnn(torch.zeros(size)).shape[1]
        scales = self.vector_scales
        scale = torch.tensor([v for k in scales for v in scales[k]])
        self.register_buffer("vector_scale", scale, persistent=False)
        self.vectors = nn.Sequential(
            nn.Linear(len(scale), 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU()
        )
        self.head = nn.Sequential(nn.Linear(n_cnn + 64, features_dim), nn.ReLU())

    def _channels_first(self, observations: Mapping[str, torch.Tensor], key: str) -> torch.Tensor:
        return _channels_first(observations[key], self.layouts[key])

    def _pool(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        size = self.image_size
        if h % size == 0 and w % size == 0:  # avg_pool2d is faster than the adaptive one
            return F.avg_pool2d(x, (h // size, w // size))
        return F.adaptive_avg_pool2d(x, size)

    def image(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The network's input image.

        Args:
            observations: Batched tensors laid out as this extractor's observation space.

        Returns:
            (B, 5, image_size, image_size) float32: rgb in [0, 1], depth in [-2, 2], mask
            in [0, 1] (the fraction of each pooled cell on the object); for the compact
            observation (B, 2 or 1, image_size, image_size): depth in [-1, 1], the mask; for
            the height map (B, 3, image_size, image_size): height / 0.1 m, object, seen.
        """
        if self.heightmap:
            maps = self._pool(self._channels_first(observations, "heightmap"))
            return torch.cat([maps[:, :1] / HEIGHT_SCALE_M, maps[:, 1:]], dim=1)
        if self.compact:
            depth = self._pool(self._channels_first(observations, "depth")) / DEPTH_RANGE_M
            crops = [depth.clamp(-1.0, 1.0)]
            if "mask" in self.layouts:
                crops.append(self._pool(self._channels_first(observations, "mask")))
            return torch.cat(crops, dim=1)
        # Pool each key before stacking: full-resolution copies cost more than the CNN.
        rgb = self._pool(self._channels_first(observations, "rgb")) / 255.0
        depth = self._channels_first(observations, "depth")
        depth = self._pool(((depth - DEPTH_CENTER_M) / DEPTH_SCALE_M).clamp(-2.0, 2.0))
        mask = self._pool(self._channels_first(observations, "mask"))
        return torch.cat([rgb, depth, mask], dim=1)

    def forward(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, features_dim) features of a batch of observations."""
        if self.compact or self.heightmap:
            vectors = torch.cat([observations[k].float() for k in self.vector_scales], dim=1)
            vectors = self.vectors(vectors / self.vector_scale)
            return self.head(torch.cat([self.cnn(self.image(observations)), vectors], 1))
        matrices = torch.cat([observations[k].float() for k in MATRIX_KEYS], dim=1)
        return self.head(
            torch.cat([self.cnn(self.image(observations)), self.matrices(matrices)], 1)
        )


class CriticEncoderFeatures(BaseFeaturesExtractor):
    """The critic's pretrained image encoder, frozen, under one trainable layer.

    Reads VRGrasp-v0's full observation at the critic's own camera (128 x 128 images and
    the camera matrices): the critic's 5-channel image and camera vector
    (`critic.inputs.encoder_input`, equal to what the critic itself reads), through the
    critic's 2D image encoder (`critic.models.ImageEncoder`, trained to predict grasp
    outcomes) to its code, then a linear layer and a ReLU, the only part that learns. The
    shape network is not run (its 3D convolutions would cost more than the policy).

    The encoder's weights are copied from ``critic`` when the policy is built and saved in the
    policy's state like any weight (a loaded policy gets the weights it was trained with);
    they never get gradients and the encoder stays in eval mode.

    Args:
        observation_space: The full observation's Dict space (``rgb``, ``depth``, ``mask``,
            ``view_matrix``, ``projection_matrix``; image keys channel-first or -last).
        features_dim: Size of the output vector. Defaults to 256.
        critic: The critic whose encoder is read (`critic.load`'s name or path). Defaults
            to ``"geometry-aware"``.

    Raises:
        ValueError: If a key is missing, the images are not 128 x 128, or ``critic`` is not a
            critic.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        features_dim: int = 256,
        critic: str = "geometry-aware",
    ) -> None:
        from critic import load as load_critic
        from critic.inputs import IMAGE_SIZE

        keys = getattr(observation_space, "spaces", {})
        missing = [k for k in OBSERVATION_KEYS if k not in keys]
        if not isinstance(observation_space, spaces.Dict) or missing:
            raise ValueError(
                "CriticEncoderFeatures reads VRGrasp-v0's full observation (observation='full'); "
                f"the space lacks {missing}: {observation_space}"
            )
        if features_dim < 1:
            raise ValueError(f"features_dim must be >= 1, got {features_dim}")
        layouts = {k: _layout(k, observation_space[k], c) for k, c in IMAGE_CHANNELS.items()}
        side = 2 * IMAGE_SIZE
        for key, layout in layouts.items():
            shape = observation_space[key].shape
            if (shape[1:] if layout == "first" else shape[:2]) != (side, side):
                raise ValueError(
                    f"CriticEncoderFeatures reads the critic's camera's {side} x {side} images; "
                    f"{key!r} is {shape}"
                )
        encoder = load_critic(critic).model.encoder
        super().__init__(observation_space, features_dim)
        self.layouts = layouts
        self.encoder = copy.deepcopy(encoder).requires_grad_(False).eval()
        self.head = nn.Sequential(nn.Linear(encoder.fc[-1].out_features, features_dim), nn.ReLU())

    def train(self, mode: bool = True) -> CriticEncoderFeatures:
        """Set the head's mode; the frozen encoder stays in eval mode."""
        super().train(mode)
        self.encoder.eval()
        return self

    def code(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, code_dim) the frozen encoder's codes of a batch of observations (no gradient)."""
        from critic.inputs import encoder_input

        rgb, depth, mask = (
            _channels_first(observations[k], self.layouts[k]) for k in IMAGE_CHANNELS
        )
        with torch.no_grad():
            image, camera = encoder_input(rgb, depth[:, 0], mask[:, 0], observations["view_matrix"])
            return self.encoder(image, camera)

    def forward(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, features_dim) features of a batch of observations."""
        return self.head(self.code(observations))


def features_class(name: str) -> type[BaseFeaturesExtractor]:
    """The extractor a run's ``features`` names (`agents.rl.config.FEATURES`).

    Raises:
        ValueError: For another name.
    """
    classes = {"grasp": GraspFeatures, "critic-encoder": CriticEncoderFeatures}
    if name not in classes:
        raise ValueError(f"features must be one of {tuple(classes)}, got {name!r}")
    return classes[name]
