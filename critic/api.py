"""The public critic room: `load` a trained critic and `score` grasp poses on an observation.

    import critic
    c = critic.load()                            # the recommended critic (critic.RECOMMENDED)
    c = critic.load("geometry-aware")            # a shipped name (critic.SHIPPED), or a path
    c = critic.load(aim="content")               # where its camera aims (critic.views.AIMS)
    p = c.score(obs, poses)                      # obs from VRGrasp-v0; poses (N, 7) -> (N,)
    occupancy, lower = c.predict_shape(obs)      # (32, 32, 32) and the grid's lower corner
    c.check_env(env)                             # warns if env's gripper or camera differ
    e = c.encode_many([obs_a, obs_b])            # B observations in one network call
    p = c.score_encoded(e, poses)                # poses (B, N, 7) -> (B, N), N per observation

An observation's way through `score` is one line: checked once
(`grasp_env.observation.CheckedObservation`; a planner that made one hands it in and nothing is
checked again), reduced to the networks' 64 x 64 and turned into per-view inputs once
(`critic.inputs.view_batch`), encoded once (`OutcomeNet.encode`; the last observation's
encoding is remembered by its digest, so a planner that scores the same observation many
times pays for it once), then the poses are scored in batches (`OutcomeNet.score`). Inputs are
checked: an observation must be VRGrasp-v0's (128 x 128 RGBD with its camera matrices), poses
(N, 7) finite with unit quaternions (xyzw).

A critic knows the gripper it scores grasps of (its model config) and the camera its data was
rendered with (recorded at training); `check_env` / `check_compatible` say when an env differs,
as a `CriticMismatchWarning` or, with ``strict=True``, a ValueError. Shipped weights live in
``critic/weights/`` beside a JSON card of the recipe, the gripper, the camera and the metrics
they reached (`critic.SHIPPED`; which to use when: `critic.shipped`). Every file is read
without running code (`critic.checkpoint`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import pathlib
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from critic.checkpoint import config_from_dict, config_to_dict, read_torch_dict, save_torch_atomic
from critic.inputs import (
    CROP_SIDE_MARGIN_M,
    IMAGE_SIZE,
    pose_rotations,
    prepare_views,
    view_batch,
)
from critic.models import OutcomeConfig, OutcomeNet, build_outcome
from critic.shipped import RECOMMENDED, SHIPPED, card_path, read_card, weights_dir
from critic.views import AIMS, to_critic_camera
from grasp_env import __version__
from grasp_env.camera import CameraConfig
from grasp_env.files import write_json_atomic
from grasp_env.gripper import GripperConfig
from grasp_env.observation import (
    OBSERVATION_KEYS,
    CheckedObservation,
    check_observation,
    require_object,
)
from grasp_env.poses import validate_poses
from grasp_env.validation import positive_int

__all__ = [
    "RECOMMENDED",
    "SHIPPED",
    "CriticMismatchWarning",
    "GraspCritic",
    "check_aim",
    "export_weights",
    "load",
    "outcome_config",
    "read_card",
    "record_metrics",
    "resolve_weights",
    "scoring_aim",
    "weights_dir",
]

READS_WEIGHTS_OF: tuple[str, ...] = ("0.1", "0.2")
"""The vrgrasp versions (major.minor) whose weight files this version loads: the file's layout
has not changed since 0.1, so the shipped weights (written by 0.1) load as they are."""

WEIGHTS_FORMAT = "vrgrasp-critic-weights"
UNIT_TOLERANCE = 1e-3
_CAMERA_IGNORED = ("renderer",)  # how an image is rendered, not what it shows


class CriticMismatchWarning(UserWarning):
    """A critic is used with another gripper or camera than it was trained for."""


def outcome_config(data: Mapping) -> OutcomeConfig:
    """The outcome network's config recorded in a checkpoint or weights file.

    Files written before configs recorded the gripper scored grasps of the default gripper,
    the only one there was; those written before the crop's side margin was a field used
    1 mm.

    Raises:
        ValueError: if the recorded config is not an `OutcomeConfig`.
    """
    return config_from_dict(
        OutcomeConfig,
        data["model_config"],
        defaults={"gripper": GripperConfig(), "crop_side_margin_m": CROP_SIDE_MARGIN_M},
    )


def scoring_aim(meta: Mapping) -> str:
    """The aim (`critic.views.AIMS`) a critic scores with unless told otherwise.

    A critic trained on views aimed like its camera (``train_config.aim == "view"``, every
    shipped one) scores with ``"auto"``: at views aimed like the trained camera it keeps the
    view's placement point, which is exact there, and for a camera aimed elsewhere it falls
    back to the object's visible points, which the view's point would miss by centimetres. A
    critic trained with another aim scores with that aim, the one its inputs were made with.
    What each aim costs in grasp success: ``python benchmarks/camera_grid.py`` and the results
    pages.

    Args:
        meta: A weights card (`read_card`) or checkpoint metadata.
    """
    trained = str(meta.get("train_config", {}).get("aim", "view"))
    return "auto" if trained == "view" else trained


def check_aim(aim: object) -> str:
    """`aim` if it is one of `critic.views.AIMS`.

    Raises:
        ValueError: listing `critic.views.AIMS`, for anything else.
    """
    if not isinstance(aim, str) or aim not in AIMS:
        raise ValueError(f"aim must be one of {AIMS}, got {aim!r}")
    return aim


def _critic_arrays(observation: Mapping) -> dict[str, np.ndarray]:
    """An observation in the critic's camera as the arrays its inputs read (float32 matrices).

    A `CheckedObservation` (the critic's own camera passes it through) is not checked again.
    """
    obs = check_observation(observation)
    side = 2 * IMAGE_SIZE
    if obs["rgb"].shape != (side, side, 3):  # `to_critic_camera` makes it so; a guard
        raise ValueError(f"the critic reads {side} x {side} views, got {obs['rgb'].shape}")
    return {
        "rgb": obs["rgb"],
        "depth": obs["depth"].astype(np.float32),
        "mask": obs["mask"],
        "view_matrix": obs["view_matrix"].astype(np.float32),
        "projection_matrix": obs["projection_matrix"].astype(np.float32),
    }


class GraspCritic:
    """A trained grasp-outcome predictor.

    Args:
        model: An outcome network (`critic.models.OutcomeNet`).
        meta: What the weights carry: kind, model config, recipe, metrics, version, digest,
            and the camera their data was rendered with (``meta["camera"]``, if recorded).
        device: ``"cpu"`` (default) or a CUDA device.
        aim: Where the critic's camera aims (`critic.views.AIMS`); None (the default): the
            one the weights were trained for (`scoring_aim`).

    Raises:
        ValueError: for an `aim` not in `critic.views.AIMS`.
    """

    def __init__(
        self,
        model: OutcomeNet,
        meta: dict,
        device: str | torch.device = "cpu",
        aim: str | None = None,
    ):
        self._aim = scoring_aim(meta) if aim is None else check_aim(aim)
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.meta = meta
        self.kind: str = meta["kind"]
        self._cache_key: bytes | None = None
        self._cache: tuple[dict, dict] | None = None

    @property
    def aim(self) -> str:
        """Where the critic's camera aims (`critic.views.AIMS`), set at load (``load(aim=...)``).

        ``"auto"``, the view's placement unless the object's visible points put it more than
        `critic.views.AUTO_TOLERANCE_M` elsewhere; ``"view"``, always the view's (exact for
        cameras aimed like the trained one); ``"content"``, always the visible points'.
        Assigning it is still accepted and checked like `load`'s argument (the aim is part of
        the encoding cache's key, so the next `score` encodes anew).
        """
        return self._aim

    @aim.setter
    def aim(self, value: str) -> None:
        self._aim = check_aim(value)

    def __repr__(self) -> str:
        return f"GraspCritic(kind={self.kind!r}, device={str(self.device)!r}, aim={self.aim!r})"

    @property
    def metrics(self) -> dict:
        """The metrics recorded with the weights (evaluation figures)."""
        return dict(self.meta.get("metrics", {}))

    @property
    def gripper(self) -> GripperConfig:
        """The gripper the critic scores grasps of."""
        return self.model.config.gripper

    @property
    def camera(self) -> CameraConfig | None:
        """The camera the critic's training data was rendered with, or None if unrecorded."""
        record = self.meta.get("camera")
        return None if record is None else CameraConfig(**record)

    # -- what the critic was trained for ----------------------------------------------------
    def mismatches(
        self, gripper: GripperConfig | None = None, camera: CameraConfig | None = None
    ) -> list[str]:
        """How a gripper and a camera differ from what the critic was trained for.

        Args:
            gripper: The gripper grasps will be tried with; None skips the check.
            camera: The camera observations will come from; None skips the check.

        Returns:
            One line per differing field (empty when they match). A critic that recorded no
            camera (an untrained one built in memory) is not checked for it.
        """
        found = []
        if gripper is not None:
            own = dataclasses.asdict(self.gripper)
            for name, value in dataclasses.asdict(gripper).items():
                if value != own[name]:
                    found.append(f"gripper.{name} is {value!r}, the critic's is {own[name]!r}")
        if camera is not None and self.camera is not None:
            own = dataclasses.asdict(self.camera)
            for name, value in dataclasses.asdict(camera).items():
                if name not in _CAMERA_IGNORED and value != own[name]:
                    found.append(f"camera.{name} is {value!r}, the critic's is {own[name]!r}")
        return found

    def check_compatible(
        self,
        gripper: GripperConfig | None = None,
        camera: CameraConfig | None = None,
        strict: bool = False,
    ) -> list[str]:
        """Warn (or raise) if a gripper or camera differs from what the critic was trained for.

        The critic's probabilities are only calibrated for its own gripper and camera; with
        others they may still rank grasps usefully, which is for the user to decide.

        Args:
            gripper: The gripper grasps will be tried with; None skips the check.
            camera: The camera observations will come from; None skips the check.
            strict: Raise instead of warning.

        Returns:
            The differences (`mismatches`).

        Raises:
            ValueError: with ``strict=True``, listing the differences.
        """
        found = self.mismatches(gripper, camera)
        if found:
            message = f"the {self.kind!r} critic ({self.meta.get('path', 'in memory')}) " + (
                "was trained for another gripper or camera: " + "; ".join(found)
            )
            if strict:
                raise ValueError(message)
            warnings.warn(message, CriticMismatchWarning, stacklevel=2)
        return found

    def check_env(self, env: Any, strict: bool = False) -> list[str]:
        """`check_compatible` against a VRGrasp-v0 env's gripper and camera.

        Args:
            env: A VRGrasp-v0 env (wrapped or not): its ``unwrapped.gripper`` and
                ``unwrapped.camera`` are compared; an env that draws its camera per episode
                (``camera_ranges``) is named as such.
            strict: Raise instead of warning.

        Returns:
            The differences (`mismatches`).
        """
        base = getattr(env, "unwrapped", env)
        gripper, camera = getattr(base, "gripper", None), getattr(base, "camera", None)
        ranges = getattr(base, "camera_ranges", None)
        if ranges is None:
            return self.check_compatible(gripper, camera, strict)
        found = self.check_compatible(gripper, None, strict)
        note = (
            f"the {self.kind!r} critic was trained on one camera and the env draws each "
            f"episode's camera from {ranges}; every observation is resampled into the "
            "critic's camera (critic.views)"
        )
        if strict:
            raise ValueError(note)
        warnings.warn(note, CriticMismatchWarning, stacklevel=2)
        return [*found, note]

    # -- per observation --------------------------------------------------------------------
    def _critic_view(self, raw: CheckedObservation) -> dict[str, np.ndarray]:
        """A checked observation in the critic's camera, as its inputs read.

        The observation is resampled into the critic's own camera (`critic.views.to_critic_camera`,
        aiming as `aim` says); at that camera it passes through unchanged. An observation that
        shows no object, or whose object the critic's camera does not see, is refused (there is
        nothing to score grasps on).
        """
        require_object(raw)
        obs = _critic_arrays(to_critic_camera(raw, self.camera or CameraConfig(), self.aim))
        if not obs["mask"].any():
            raise ValueError(
                f"the object is outside the critic's view: with aim={self.aim!r} the "
                "critic's camera looks "
                + (
                    "where the camera's optical axis meets the plane of its aim height, "
                    "and the object is not there; for a camera not aimed at the object load "
                    "the critic with aim='content' (critic.load(name, aim='content'); or set "
                    "critic.aim = 'content'), or 'auto', the default"
                    if self.aim == "view"
                    else "at the object's visible points and sees none of them"
                )
            )
        return obs

    def _encode_views(
        self, views: list[dict[str, np.ndarray]]
    ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """B `_critic_view` outputs -> their view batch and its encoding, in one network call."""
        rgb, depth, mask = prepare_views(
            np.stack([v["rgb"] for v in views]),
            np.stack([v["depth"] for v in views]),
            np.stack([v["mask"] for v in views]),
        )
        side = 2 * IMAGE_SIZE
        batch = view_batch(
            torch.from_numpy(rgb),
            torch.from_numpy(depth.astype(np.float32)),
            torch.from_numpy(mask),
            torch.from_numpy(np.stack([v["view_matrix"] for v in views])),
            torch.from_numpy(np.stack([v["projection_matrix"] for v in views])),
            side,
            side,
        )
        with torch.inference_mode():
            encoded = self.model.encode({k: v.to(self.device) for k, v in batch.items()})
        return batch, encoded

    def _encode(self, observation: Mapping) -> tuple[dict, dict]:
        """The observation's per-view inputs and their encoding, computed once per observation.

        The observation is checked once here (a `CheckedObservation` handed in is not checked
        again) and what is handed down is the checked one; the cache is keyed by its digest
        (computed once per `CheckedObservation`) and the aim.
        """
        checked = CheckedObservation.of(observation, OBSERVATION_KEYS)
        key = checked.key(OBSERVATION_KEYS) + self.aim.encode()
        if key != self._cache_key or self._cache is None:
            self._cache_key, self._cache = key, self._encode_views([self._critic_view(checked)])
        return self._cache

    def score(self, observation: Mapping, poses, batch_size: int = 8192) -> np.ndarray:
        """Success probabilities of grasp poses on one observation.

        Args:
            observation: VRGrasp-v0's observation dict (rgb (128, 128, 3) uint8, depth
                (128, 128, 1) float32 metres, mask, view_matrix (16,), projection_matrix (16,)),
                or a `grasp_env.observation.CheckedObservation` of one (not checked again).
            poses: (N, 7) world-frame gripper poses, xyz metres + quaternion xyzw.
            batch_size: Poses per network call.

        Returns:
            (N,) float64 probabilities in [0, 1]; independent of the order of the poses and
            of `batch_size`.

        Raises:
            ValueError: for a malformed observation or poses (shape, dtype, non-finite values,
                non-unit quaternions), an observation that shows no object (its mask empty or
                its depth all background: `grasp_env.observation.require_object`) or whose
                object the critic's camera does not see, or singular camera intrinsics.
            TypeError: for inputs of the wrong type.
        """
        arr = validate_poses(poses, unit_tolerance=UNIT_TOLERANCE)
        positive_int("batch_size", batch_size)
        _, encoded = self._encode(observation)
        out = np.empty(len(arr))
        rotation_all = pose_rotations(arr[:, 3:])
        with torch.inference_mode():
            for start in range(0, len(arr), batch_size):
                chunk = slice(start, start + batch_size)
                position = torch.from_numpy(arr[chunk, :3].astype(np.float32))[None]
                rotation = torch.from_numpy(rotation_all[chunk])[None]
                logits = self.model.score(
                    encoded, position.to(self.device), rotation.to(self.device)
                )
                out[chunk] = torch.sigmoid(logits[0].double()).cpu().numpy()
        return out

    # -- many observations at once ----------------------------------------------------------
    def encode_many(self, observations: Sequence[Mapping]) -> dict[str, torch.Tensor]:
        """Encode B observations in one network call (a vector env's episodes, one per env).

        A batch runs the networks' convolutions far faster per observation than one at a
        time (on the CPU, torch takes its oneDNN convolutions only for batches of two or more;
        docs/benchmarks/rl_throughput.json). The single-observation cache of `score` is left
        alone.

        Args:
            observations: B VRGrasp-v0 observation dicts (as `score` takes).

        Returns:
            The encoding: a dict of (B, ...) tensors, row ``b`` the ``b``-th observation's;
            rows may be sliced (``{k: v[i:j]}``) and concatenated along dim 0 before
            `score_encoded`.

        Raises:
            ValueError: as `score` for a bad observation (naming its index), or for none.
            TypeError: for inputs of the wrong type.
        """
        if len(observations) == 0:
            raise ValueError("encode_many needs at least one observation, got none")
        views = []
        for index, observation in enumerate(observations):
            try:
                checked = CheckedObservation.of(observation, OBSERVATION_KEYS)
                views.append(self._critic_view(checked))
            except ValueError as err:
                raise ValueError(f"observation {index}: {err}") from err
        return self._encode_views(views)[1]

    def score_encoded(self, encoding: Mapping[str, torch.Tensor], poses) -> np.ndarray:
        """Success probabilities of N poses on each of B encoded observations, in one call.

        Row ``b`` equals ``score(observations[b], poses[b])`` up to float rounding (a batch
        takes other convolution kernels than one observation: within 1e-5).

        Args:
            encoding: `encode_many`'s output for B observations (or rows of it).
            poses: (B, N, 7) world-frame gripper poses, xyz metres + quaternion xyzw, N per
                observation.

        Returns:
            (B, N) float64 probabilities in [0, 1].

        Raises:
            ValueError: for malformed poses (as `score`) or B different from the encoding's.
            TypeError: for inputs of the wrong type.
        """
        arr = np.asarray(poses, dtype=np.float64) if not isinstance(poses, np.ndarray) else poses
        rows = len(next(iter(encoding.values())))
        if arr.ndim != 3 or arr.shape[0] != rows or arr.shape[2] != 7:
            raise ValueError(
                f"poses must be (B, N, 7) with B = {rows} encoded observations, got {arr.shape}"
            )
        b, n = arr.shape[:2]
        flat = validate_poses(arr.reshape(b * n, 7), unit_tolerance=UNIT_TOLERANCE)
        position = torch.from_numpy(flat[:, :3].astype(np.float32)).reshape(b, n, 3)
        rotation = torch.from_numpy(pose_rotations(flat[:, 3:])).reshape(b, n, 3, 3)
        with torch.inference_mode():
            logits = self.model.score(
                dict(encoding), position.to(self.device), rotation.to(self.device)
            )
            return torch.sigmoid(logits.double()).cpu().numpy()

    def predict_shape(self, observation: Mapping) -> tuple[np.ndarray, np.ndarray]:
        """The predicted occupancy of the object in the observation.

        Args:
            observation: VRGrasp-v0's observation dict.

        Returns:
            occupancy: (32, 32, 32) float32 probabilities, ``[i, j, k]`` the voxel at world
            ``lower + (i + 0.5, j + 0.5, k + 0.5) * 0.01`` m (see `critic.grid`).
            lower: (3,) float64, the grid's lower corner, world, metres.

        Raises:
            ValueError: for a critic without a shape network (the baseline) or a bad
                observation.
        """
        views, encoded = self._encode(observation)
        occupancy = self.model.occupancy(encoded)[0].float().cpu().numpy()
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
                f"the one recorded in {card_path(path)} ({card['sha256'][:12]}...)"
            )
    return path, _read_weights(path)


def load(
    name_or_path: str | os.PathLike = RECOMMENDED, device: str = "cpu", aim: str | None = None
) -> GraspCritic:
    """Load a shipped critic by name or a checkpoint / weights file by path.

    With no name it loads the recommended critic (`RECOMMENDED`, ``"generalist"``: the one to
    plan grasps with, on tableware and beyond). Name ``"geometry-aware"`` for the critic reward
    and the figures it made; ``"baseline"`` for the fastest scoring (`critic.shipped` says
    which to use when).

    Args:
        name_or_path: A shipped name (`SHIPPED`: ``"generalist"``,
            ``"geometry-aware-refined"``, ``"geometry-aware"``, ``"baseline"``), or a path to
            a file written by `critic.train` or `export_weights`. Defaults to `RECOMMENDED`.
        device: ``"cpu"`` (default) or e.g. ``"cuda"``.
        aim: Where the critic's camera aims (`critic.views.AIMS`: ``"view"``, ``"content"``,
            ``"auto"``; `GraspCritic.aim`). None (the default): the aim the weights were
            trained for (`scoring_aim`: ``"auto"`` for every shipped critic).

    Returns:
        The critic, in evaluation mode.

    Raises:
        FileNotFoundError: if the file does not exist.
        ValueError: naming the file, if it is corrupt, of another configuration, or written
            by an incompatible version; for an `aim` not in `critic.views.AIMS` (before any
            file is read).
    """
    if aim is not None:
        check_aim(aim)
    path, data = resolve_weights(name_or_path)
    card = read_card(path)
    written_by = ".".join(str(data.get("version", "")).split(".")[:2])
    if written_by not in READS_WEIGHTS_OF:
        raise ValueError(
            f"{path} was written by vrgrasp {data.get('version')!r}; this is "
            f"{__version__}, which reads weights of vrgrasp {list(READS_WEIGHTS_OF)} (retrain, "
            "or use the matching version)"
        )
    try:
        model = build_outcome(outcome_config(data))
        state = {k: v.float() for k, v in data["model"].items()}
        model.load_state_dict(state, strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path} holds a critic of another configuration: {err}") from err
    meta = {k: v for k, v in data.items() if k not in ("model", "optimizer", "history")}
    meta["path"] = str(path)
    if card is not None:
        meta["metrics"] = card.get("metrics", {})
        meta.setdefault("camera", card.get("camera"))
    if meta.get("camera") is None:
        meta.pop("camera", None)
    return GraspCritic(model, meta, device, aim=aim)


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
        "model_config": config_to_dict(outcome_config(data)),
        "model": {k: v.half() if v.is_floating_point() else v for k, v in data["model"].items()},
        "gripper": config_to_dict(outcome_config(data).gripper),
        "camera": data.get("camera"),
        "version": data["version"],
        "torch": str(data["torch"]),
        "data_digest": data["data_digest"],
        "train_config": data["train_config"],
        "train_step": data["step"],
        "train_elapsed_s": data["elapsed_s"],
        "train_metrics": data["metrics"],
        "shape_source": data.get("shape_source"),
        "recipe": {**_default_recipe(), **(recipe or {})},
    }
    save_torch_atomic(shipped, out)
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


def _write_card(weights: pathlib.Path, card: dict) -> None:
    write_json_atomic(card_path(weights), card)


def record_metrics(weights: str | os.PathLike, metrics: dict) -> None:
    """Add evaluation figures to a weights file's card (the weights are not touched).

    Keys already in the card's metrics are replaced, others kept, so the evaluation and the
    check set can record in any order.
    """
    weights = pathlib.Path(weights)
    card = read_card(weights)
    if card is None:
        raise FileNotFoundError(f"{weights} has no card ({card_path(weights)}); export it first")
    card["metrics"] = {**card.get("metrics", {}), **metrics}
    _write_card(weights, card)
