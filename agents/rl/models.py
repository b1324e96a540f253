"""RL models room: build an SB3 model from an `RLConfig`, fill it from a saved zip's weights.

`build_model` is the one place an algorithm class is constructed (training, resuming and
loading alike). `load_weights` reads a model zip without running code: every ``*.pth`` member
with ``torch.load(weights_only=True)`` and three counters from the ``data`` member as plain JSON;
the cloudpickled parts of ``data`` are never decoded. Touches no env.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pickle
import zipfile
from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.vec_env import VecEnv, VecTransposeImage

from agents.rl.config import RLConfig
from agents.rl.features import features_class
from agents.rl.records import COUNTERS, model_counters

__all__ = [
    "COUNTERS",
    "SavedModel",
    "SpacesOnlyEnv",
    "build_model",
    "load_weights",
    "model_settings",
    "read_model",
    "sb3_space",
]


def model_settings(config: RLConfig) -> dict[str, Any]:
    """The keyword arguments the algorithm class gets: its settings plus the features extractor.

    The extractor is ``config.features``'s (`GraspFeatures`, or `CriticEncoderFeatures` reading
    ``config.critic``'s encoder). An algorithm whose policy has its own network
    (`Algorithm.features` false) gets its settings alone.
    """
    settings = config.settings()
    if not config.algorithm.features:
        return settings
    extractor: dict[str, Any] = {"features_dim": config.features_dim}
    if config.features == "critic-encoder":
        extractor["critic"] = config.critic
    settings["policy_kwargs"] = {
        **settings.get("policy_kwargs", {}),
        "features_extractor_class": features_class(config.features),
        "features_extractor_kwargs": extractor,
        "normalize_images": False,  # the extractors scale every channel themselves
    }
    return settings


def sb3_space(observation_space: spaces.Dict) -> spaces.Dict:
    """The observation space as SB3 trains on it: channel-last image keys channel-first.

    SB3 wraps a vec env whose Dict space holds a channel-last image (a uint8 Box in [0, 255]:
    ``rgb``) in `VecTransposeImage`; ``depth`` and ``mask`` are not images to SB3.
    """
    transpose = any(
        is_image_space(s) and not is_image_space_channels_first(s)
        for s in observation_space.spaces.values()
    )
    return spaces.Dict(
        {
            key: VecTransposeImage.transpose_space(s, key) if transpose and is_image_space(s) else s
            for key, s in observation_space.spaces.items()
        }
    )


def build_model(
    config: RLConfig,
    env: VecEnv | None = None,
    policy_spaces: tuple[spaces.Dict, spaces.Space] | None = None,
    tensorboard_log: str | None = None,
) -> BaseAlgorithm:
    """A fresh SB3 model of ``config``'s algorithm and settings, on the CPU.

    Args:
        config: The run.
        env: The vec env to train on; the model is seeded with ``config.seed`` (SB3 seeds
            Python, NumPy, torch, the action space and the env).
        policy_spaces: Without an env: the (observation, action) spaces, observation as
            `sb3_space` gives it; the model gets a `SpacesOnlyEnv` and no seed (no global
            generator is reseeded).
        tensorboard_log: TensorBoard folder. Defaults to none.

    Returns:
        The model.

    Raises:
        ValueError: If neither or both of ``env`` and ``policy_spaces`` are given.
    """
    if (env is None) == (policy_spaces is None):
        raise ValueError("build_model takes an env or policy_spaces, exactly one")
    kwargs: dict[str, Any] = {
        "policy": "MultiInputPolicy",
        "env": env,
        "seed": config.seed if env is not None else None,
        "tensorboard_log": tensorboard_log,
        "device": "cpu",
        "verbose": 0,
        **model_settings(config),
    }
    if env is None:
        kwargs["env"] = SpacesOnlyEnv(*policy_spaces, n_envs=config.n_envs)  # buffers as trained
    return config.algorithm.cls(**kwargs)


class SpacesOnlyEnv(VecEnv):
    """A vec env that has only its spaces: what a model is built on outside training.

    Building needs an env for its spaces (SAC reads the action space in its setup); this one
    cannot reset or step. Give the model a real env (``model.set_env``) to train it.
    """

    def __init__(
        self, observation_space: spaces.Space, action_space: spaces.Space, n_envs: int = 1
    ) -> None:
        super().__init__(n_envs, observation_space, action_space)

    def _no_env(self, *args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("this model was loaded for acting: it has no env (model.set_env)")

    reset = step_async = step_wait = set_attr = env_method = _no_env

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:  # noqa: D102
        if attr_name == "render_mode":
            return [None] * self.num_envs
        raise AttributeError(f"a SpacesOnlyEnv has no {attr_name!r}")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:  # noqa: D102
        return [False] * self.num_envs

    def close(self) -> None:  # noqa: D102
        pass


@dataclasses.dataclass(frozen=True)
class SavedModel:
    """What `read_model` takes from a model zip.

    Attributes:
        state_dicts (dict): ``policy``, its optimizers, ... (member name without ``.pth``).
        variables (dict): ``pytorch_variables.pth`` (SAC's ``log_ent_coef``), or empty.
        counters (dict): `COUNTERS` found in ``data`` as non-negative ints.
    """

    state_dicts: Mapping[str, Any]
    variables: Mapping[str, Any]
    counters: Mapping[str, int]


def read_model(path: str | os.PathLike) -> SavedModel:
    """Read an SB3 model zip's weights and counters; no code in the file runs.

    Raises:
        ValueError: If the file is not a model zip, or a ``.pth`` holds anything but tensors.
    """
    state_dicts: dict[str, Any] = {}
    variables: dict[str, Any] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            if "policy.pth" not in names:
                raise ValueError("it has no policy.pth")
            for name in (n for n in names if n.endswith(".pth")):
                # weights_only: torch's restricted unpickler, tensors and containers only.
                value = torch.load(
                    io.BytesIO(archive.read(name)), map_location="cpu", weights_only=True
                )
                if name == "pytorch_variables.pth":
                    variables = dict(value)
                else:
                    state_dicts[name.removesuffix(".pth")] = value
            data = json.loads(archive.read("data")) if "data" in names else {}
    except (
        OSError,
        zipfile.BadZipFile,
        pickle.UnpicklingError,
        RuntimeError,
        TypeError,
        ValueError,
    ) as err:
        raise ValueError(f"{path} is not a stable-baselines3 model file: {err}") from err
    return SavedModel(state_dicts, variables, model_counters(data))


def load_weights(model: BaseAlgorithm, path: str | os.PathLike) -> None:
    """Fill ``model`` (from `build_model`) with the weights, optimizer states and counters.

    A zip without the optimizer states (a shipped policy's) fills the weights and counters.

    Nothing in ``path`` is unpickled but tensors (`read_model`).

    Raises:
        ValueError: If the file is not a model zip, or its weights do not fit ``model``.
    """
    saved = read_model(path)
    expected = set(model._get_torch_save_params()[0])  # SB3's list of state dicts it saves
    # A shipped policy's zip leaves the optimizers out (agents.rl.shipped): they keep their
    # fresh state, which only training would read.
    optimizers = {name for name in expected if "optimizer" in name}
    found = set(saved.state_dicts)
    if found != expected and found != expected - optimizers:
        raise ValueError(
            f"{path} holds state dicts {sorted(saved.state_dicts)}, a "
            f"{type(model).__name__} has {sorted(expected)}"
        )
    try:
        model.set_parameters(dict(saved.state_dicts), exact_match=found == expected, device="cpu")
    except (RuntimeError, ValueError, KeyError) as err:
        raise ValueError(
            f"the weights in {path} do not fit a {type(model).__name__} built from its config: "
            f"{err}"
        ) from err
    for name, value in saved.variables.items():
        target = getattr(model, name, None)
        if isinstance(target, torch.Tensor) and isinstance(value, torch.Tensor):
            if target.shape != value.shape:
                raise ValueError(f"{path}'s {name} has shape {tuple(value.shape)}")
            target.data = value.data.clone()
    for name, value in saved.counters.items():
        setattr(model, name, value)
