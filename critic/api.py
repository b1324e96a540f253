"""The public critic room: `load` a trained critic and `score` grasp poses on an observation.

    import critic
    c = critic.load("geometry-aware")            # shipped weights, or "baseline", or a path
    p = c.score(obs, poses)                      # obs from VRGrasp-v0; poses (N, 7) -> (N,)
    occupancy, lower = c.predict_shape(obs)      # (32, 32, 32) and the grid's lower corner

`score` encodes the image once (and remembers the last observation it encoded, so a planner
that scores the same observation many times pays for it once), then scores the poses in
batches. Inputs are checked: an observation must be VRGrasp-v0's (128 x 128 RGBD with its
camera matrices), poses (N, 7) finite with unit quaternions (xyzw). Shipped weights live in
``critic/weights/`` beside a JSON of the recipe and the metrics they reached.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib
import typing
from collections.abc import Mapping

import numpy as np
import torch

from critic.data import IMAGE_SIZE, prepare_views, read_torch_dict
from critic.inputs import pose_batch, pose_rotations, view_batch
from critic.models import EncoderConfig, GeometryAwareNet, OutcomeConfig, ShapeConfig, build_outcome
from grasp_env.poses import validate_poses

__all__ = [
    "SHIPPED",
    "GraspCritic",
    "export_weights",
    "load",
    "read_card",
    "record_metrics",
    "weights_dir",
]

SHIPPED: tuple[str, ...] = ("geometry-aware", "baseline", "geometry-aware-refined")
"""Names of the critics shipped with the package."""
WEIGHTS_FORMAT = "vrgrasp-critic-weights"
UNIT_TOLERANCE = 1e-3
_CONFIGS = {
    "OutcomeConfig": OutcomeConfig,
    "ShapeConfig": ShapeConfig,
    "EncoderConfig": EncoderConfig,
}


def weights_dir() -> pathlib.Path:
    """The folder of the shipped weights (``critic/weights``)."""
    return pathlib.Path(__file__).resolve().parent / "weights"


def _config_from_dict(cls: type, data: Mapping) -> typing.Any:
    """Rebuild a (nested) frozen config; unknown or missing keys raise ValueError."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    if set(data) != names:
        raise ValueError(
            f"{cls.__name__} fields differ: expected {sorted(names)}, got {sorted(data)}"
        )
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        target = _CONFIGS.get(getattr(hint, "__name__", ""))
        if target is not None:
            kwargs[name] = _config_from_dict(target, value)
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def _check_observation(observation: Mapping) -> dict[str, np.ndarray]:
    if not isinstance(observation, Mapping):
        raise TypeError(
            f"observation must be a dict (VRGrasp-v0's), got {type(observation).__name__}"
        )
    missing = [
        k
        for k in ("rgb", "depth", "mask", "view_matrix", "projection_matrix")
        if k not in observation
    ]
    if missing:
        raise ValueError(f"observation lacks {missing}; pass VRGrasp-v0's observation dict")
    side = 2 * IMAGE_SIZE
    rgb = np.asarray(observation["rgb"])
    if rgb.shape != (side, side, 3) or rgb.dtype != np.uint8:
        raise ValueError(
            f"observation['rgb'] must be ({side}, {side}, 3) uint8, got {rgb.shape} {rgb.dtype}"
        )
    depth = np.asarray(observation["depth"])
    if depth.shape not in ((side, side), (side, side, 1)) or not np.issubdtype(
        depth.dtype, np.floating
    ):
        raise ValueError(
            f"observation['depth'] must be ({side}, {side}, 1) float metres, got "
            f"{depth.shape} {depth.dtype}"
        )
    if not np.isfinite(depth).all():
        raise ValueError("observation['depth'] holds non-finite values")
    mask = np.asarray(observation["mask"])
    if mask.shape not in ((side, side), (side, side, 1)):
        raise ValueError(f"observation['mask'] must be ({side}, {side}, 1), got {mask.shape}")
    out = {
        "rgb": rgb,
        "depth": depth.reshape(side, side).astype(np.float32),
        "mask": mask.reshape(side, side),
    }
    for key in ("view_matrix", "projection_matrix"):
        m = np.asarray(observation[key], dtype=np.float64)
        if m.shape != (16,) or not np.isfinite(m).all():
            raise ValueError(f"observation[{key!r}] must be 16 finite numbers, got {m.shape}")
        out[key] = m.astype(np.float32)
    return out


def _check_poses(poses) -> np.ndarray:
    return validate_poses(poses, unit_tolerance=UNIT_TOLERANCE)


class GraspCritic:
    """A trained grasp-outcome predictor.

    Args:
        model: A `BaselineNet` or `GeometryAwareNet`.
        meta: What the weights carry: kind, model config, recipe, metrics, version, digest.
        device: ``"cpu"`` (default) or a CUDA device.
    """

    def __init__(self, model: torch.nn.Module, meta: dict, device: str | torch.device = "cpu"):
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.meta = meta
        self.kind: str = meta["kind"]
        self._cache_key: bytes | None = None
        self._cache: dict | None = None
        self._needs_crop = isinstance(model, GeometryAwareNet)

    def __repr__(self) -> str:
        return f"GraspCritic(kind={self.kind!r}, device={str(self.device)!r})"

    @property
    def metrics(self) -> dict:
        """The metrics recorded with the weights (evaluation figures)."""
        return dict(self.meta.get("metrics", {}))

    # -- per observation --------------------------------------------------------------------
    def _views(self, obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        rgb, depth, mask = prepare_views(obs["rgb"][None], obs["depth"][None], obs["mask"][None])
        side = 2 * IMAGE_SIZE
        return view_batch(
            torch.from_numpy(rgb),
            torch.from_numpy(depth.astype(np.float32)),
            torch.from_numpy(mask),
            torch.from_numpy(obs["view_matrix"][None]),
            torch.from_numpy(obs["projection_matrix"][None]),
            side,
            side,
        )

    def _encode(self, observation: Mapping) -> tuple[dict, dict]:
        obs = _check_observation(observation)
        h = hashlib.blake2b(digest_size=16)
        for key in ("rgb", "depth", "mask", "view_matrix", "projection_matrix"):
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        key = h.digest()
        if key != self._cache_key:
            views = self._views(obs)
            with torch.inference_mode():
                encoded = self.model.encode(**self._to_device(views))
            self._cache_key, self._cache = key, (views, encoded)
        return self._cache

    def _to_device(self, batch: dict) -> dict:
        return {k: v.to(self.device) for k, v in batch.items()}

    def score(self, observation: Mapping, poses, batch_size: int = 8192) -> np.ndarray:
        """Success probabilities of grasp poses on one observation.

        Args:
            observation: VRGrasp-v0's observation dict (rgb (128, 128, 3) uint8, depth
                (128, 128, 1) float32 metres, mask, view_matrix (16,), projection_matrix (16,)).
            poses: (N, 7) world-frame gripper poses, xyz metres + quaternion xyzw.
            batch_size: Poses per network call.

        Returns:
            (N,) float64 probabilities in [0, 1]; independent of the order of the poses and
            of `batch_size`.

        Raises:
            ValueError: for a malformed observation or poses (shape, dtype, non-finite values,
                non-unit quaternions).
            TypeError: for inputs of the wrong type.
        """
        arr = _check_poses(poses)
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
        views, encoded = self._encode(observation)
        out = np.empty(len(arr))
        rotation_all = pose_rotations(arr[:, 3:])
        with torch.inference_mode():
            for start in range(0, len(arr), batch_size):
                chunk = slice(start, start + batch_size)
                position = torch.from_numpy(arr[chunk, :3].astype(np.float32))[None]
                rotation = torch.from_numpy(rotation_all[chunk])[None]
                per_pose = self._to_device(
                    pose_batch(position, rotation, views, with_crop=self._needs_crop)
                )
                logits = self.model.score(encoded, **per_pose)
                out[chunk] = torch.sigmoid(logits[0].double()).cpu().numpy()
        return out

    def predict_shape(self, observation: Mapping) -> tuple[np.ndarray, np.ndarray]:
        """The predicted occupancy of the object in the observation.

        Args:
            observation: VRGrasp-v0's observation dict.

        Returns:
            occupancy: (32, 32, 32) float32 probabilities, ``[i, j, k]`` the voxel at world
            ``lower + (i + 0.5, j + 0.5, k + 0.5) * 0.01`` m (see `critic.grid`).
            lower: (3,) float64, the grid's lower corner, world, metres.

        Raises:
            ValueError: for the baseline critic (it has no shape network) or a bad observation.
        """
        if not isinstance(self.model, GeometryAwareNet):
            raise ValueError(
                f"the {self.kind!r} critic has no shape network; load 'geometry-aware'"
            )
        views, encoded = self._encode(observation)
        occupancy = encoded["volume"][0, 0].float().cpu().numpy()
        return occupancy, views["lower"][0].double().numpy()


def _read_weights(path: pathlib.Path) -> dict:
    data = read_torch_dict(path, "critic weights")
    if data.get("format") not in (WEIGHTS_FORMAT, "vrgrasp-critic"):
        raise ValueError(f"{path} is not a VRGrasp critic checkpoint or weights file")
    if data.get("format") == "vrgrasp-critic" and data.get("stage") != "outcome":
        raise ValueError(f"{path} is a {data.get('stage')!r} checkpoint, not an outcome critic")
    return data


def resolve_weights(name_or_path: str | os.PathLike) -> tuple[pathlib.Path, dict]:
    """Find and read an outcome critic: a shipped name, a stage-2 checkpoint or weights file.

    A file with a card beside it is checked against the card's sha256.

    Returns:
        The path and the file's dict (``model``, ``model_config``, ``kind``, ...).

    Raises:
        FileNotFoundError: if the file does not exist.
        ValueError: naming the file, if it is corrupt or not an outcome critic.
    """
    if str(name_or_path) in SHIPPED:
        path = weights_dir() / f"{name_or_path}.pt"
    else:
        path = pathlib.Path(name_or_path)
    card = read_card(path)
    if card is not None and "sha256" in card:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if digest != card["sha256"]:
            raise ValueError(
                f"critic weights {path} are corrupt: their sha256 {digest[:12]}... differs from "
                f"the one recorded in {_card_path(path)} ({card['sha256'][:12]}...)"
            )
    return path, _read_weights(path)


def load(name_or_path: str | os.PathLike = "geometry-aware", device: str = "cpu") -> GraspCritic:
    """Load a shipped critic by name or a checkpoint / weights file by path.

    Args:
        name_or_path: ``"geometry-aware"``, ``"baseline"``, or a path to a file written by
            `critic.train` or `export_weights`.
        device: ``"cpu"`` (default) or e.g. ``"cuda"``.

    Returns:
        The critic, in evaluation mode.

    Raises:
        FileNotFoundError: if the file does not exist.
        ValueError: naming the file, if it is corrupt, of another configuration, or written
            by an incompatible version.
    """
    import critic

    path, data = resolve_weights(name_or_path)
    card = read_card(path)
    major = str(data.get("version", "")).split(".")[:2]
    if major != critic.__version__.split(".")[:2]:
        raise ValueError(
            f"{path} was written by vrgrasp {data.get('version')!r}; this is "
            f"{critic.__version__} (retrain, or use the matching version)"
        )
    try:
        config = _config_from_dict(OutcomeConfig, data["model_config"])
        model = build_outcome(config)
        state = {k: v.float() for k, v in data["model"].items()}
        model.load_state_dict(state, strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path} holds a critic of another configuration: {err}") from err
    meta = {k: v for k, v in data.items() if k not in ("model", "optimizer", "history")}
    meta["path"] = str(path)
    if card is not None:
        meta["metrics"] = card.get("metrics", {})
    return GraspCritic(model, meta, device)


def export_weights(
    checkpoint: str | os.PathLike, out: str | os.PathLike, recipe: dict | None = None
) -> pathlib.Path:
    """Write a stage-2 checkpoint as shippable weights (float16) plus a JSON card beside it.

    The card (same name, ``.json``) holds the recipe, the training record, the weights'
    sha256 (checked by `load`) and, once `record_metrics` ran, the evaluation figures.

    Args:
        checkpoint: A stage-2 checkpoint (`critic.train`).
        out: The ``.pt`` to write.
        recipe: How the weights were made (commands, seeds, hardware, times).

    Returns:
        The path written.
    """
    data = _read_weights(pathlib.Path(checkpoint))
    out = pathlib.Path(out)
    shipped = {
        "format": WEIGHTS_FORMAT,
        "kind": data["kind"],
        "model_config": data["model_config"],
        "model": {k: v.half() if v.is_floating_point() else v for k, v in data["model"].items()},
        "version": data["version"],
        "torch": data["torch"],
        "data_digest": data["data_digest"],
        "train_config": data["train_config"],
        "train_step": data["step"],
        "train_elapsed_s": data["elapsed_s"],
        "train_metrics": data["metrics"],
        "shape_source": data.get("shape_source"),
        "recipe": {**_default_recipe(), **(recipe or {})},
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    torch.save(shipped, tmp)
    os.replace(tmp, out)
    card = {k: v for k, v in shipped.items() if k != "model"}
    card["sha256"] = hashlib.sha256(out.read_bytes()).hexdigest()
    card["size_bytes"] = out.stat().st_size
    card["metrics"] = {}
    _write_card(out, card)
    return out


def _default_recipe() -> dict:
    import platform

    return {
        "make": "make critic-weights",
        "hardware": f"{os.cpu_count()} CPU cores ({platform.machine()}), "
        + ("CUDA" if torch.cuda.is_available() else "no GPU"),
        "torch_threads": torch.get_num_threads(),
    }


def _card_path(weights: pathlib.Path) -> pathlib.Path:
    return weights.with_suffix(".json")


def _write_card(weights: pathlib.Path, card: dict) -> None:
    path = _card_path(weights)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(card, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def read_card(weights: str | os.PathLike) -> dict | None:
    """The JSON card beside a weights file, or None if it has none."""
    path = _card_path(pathlib.Path(weights))
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"the card {path} is not valid JSON: {err}") from err


def record_metrics(weights: str | os.PathLike, metrics: dict) -> None:
    """Add evaluation figures to a weights file's card (the weights are not touched).

    Keys already in the card's metrics are replaced, others kept, so the evaluation and the
    check set can record in any order.
    """
    weights = pathlib.Path(weights)
    card = read_card(weights)
    if card is None:
        raise FileNotFoundError(f"{weights} has no card ({_card_path(weights)}); export it first")
    card["metrics"] = {**card.get("metrics", {}), **metrics}
    _write_card(weights, card)
