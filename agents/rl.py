"""RL baselines: stable-baselines3 PPO and SAC on VRGrasp-v0 (imports torch and SB3; no pybullet).

A policy maps one observation to one grasp action in ``Box(-1, 1, (6,))`` (an episode is one
grasp), trained on the simulated 0/1 reward (``reward="sim"``, ``VRGrasp-v0``) or on a critic's
success probability (``reward="critic"``, ``VRGraspCritic-v0`` in ``mode="critic"``: no
physics)::

    from agents.rl import RLConfig, load_policy, train
    path = train(RLConfig(algo="ppo", reward="critic", steps=50_000), "runs/rl/ppo-critic")
    policy = load_policy("runs/rl/ppo-critic")
    action = policy.act(obs)                                   # obs straight from env.reset()
    position, quaternion = env.unwrapped.action_to_pose(action)

`agents/__init__` does not import this module (``import agents`` stays free of torch and SB3):
import it as ``agents.rl``.

Observations inside SB3: the env's ``rgb`` is a uint8 Box in [0, 255], which SB3 counts as an
image and wraps in `VecTransposeImage` (channel-first, (3, H, W)); ``mask`` (a uint8 Box in
[0, 1]) and ``depth`` (float32) are not images to SB3 and stay channel-last. `GraspFeatures`
reads each key's layout from the space it is given, so it works on both. With a Dict space
SB3's ``preprocess_obs`` only casts every Box to float and, when ``normalize_images`` is true,
divides the image keys (``rgb`` here) by 255; the policies are built with
``normalize_images=False`` and `GraspFeatures` does all scaling itself, so training and
``predict`` on a raw observation see the same numbers.

Budget and seeds: every run states its `RLConfig` (logged to TensorBoard as a table and saved
in ``config.json``). One seed sets Python's, NumPy's and torch's generators (SB3's
``set_random_seed``), env ``k`` resets first with ``seed + k`` and torch runs on
``torch_threads`` threads (1 by default), so a run with the same config repeats exactly on the
same machine with `DummyVecEnv`; with `SubprocVecEnv` too, since every env keeps its own
generator.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import pathlib
import platform
import time
import zipfile
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from torch import nn
from torch.nn import functional as F

__all__ = [
    "ALGOS",
    "DEPTH_CENTER_M",
    "DEPTH_SCALE_M",
    "REWARDS",
    "START_METHOD",
    "VECS",
    "GraspFeatures",
    "OneStepReplayBuffer",
    "RLConfig",
    "RLPolicy",
    "load_policy",
    "make_vec_env",
    "train",
]

ALGOS: tuple[str, ...] = ("ppo", "sac")
REWARDS: tuple[str, ...] = ("sim", "critic")
VECS: tuple[str, ...] = ("subproc", "dummy")
SPLITS: tuple[str, ...] = ("train", "test", "all")
START_METHOD = "forkserver"
"""SubprocVecEnv's start method: workers fork from a clean server process, never from a parent
that holds a pybullet client or torch's thread pools (plain ``fork`` risks both). As with
``spawn``, a script that trains with ``vec="subproc"`` needs ``if __name__ == "__main__":``."""
DEPTH_CENTER_M = 0.5
"""Depth maps to ``(depth - 0.5 m) / 0.25 m`` clipped to [-2, 2]: 0.5 m is the default camera's
distance to its aim point, so 0 to 1 m (object and table) spans the range and the background
(``far`` = 2.5 m) saturates at +2."""
DEPTH_SCALE_M = 0.25
IMAGE_CHANNELS: dict[str, int] = {"rgb": 3, "depth": 1, "mask": 1}
MATRIX_KEYS: tuple[str, ...] = ("view_matrix", "projection_matrix")
FORMAT = "vrgrasp-rl"
_ALGO_CLASSES: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}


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


class GraspFeatures(BaseFeaturesExtractor):
    """A small CNN over the RGBD + mask image, concatenated with an MLP over the camera matrices.

    The image is 5 channels: rgb / 255, depth as ``(depth - DEPTH_CENTER_M) / DEPTH_SCALE_M``
    clipped to [-2, 2], and the 0/1 mask, average-pooled to ``image_size`` x ``image_size``,
    then four stride-2 convolutions. Each image key may be channel-first or channel-last (SB3
    transposes only ``rgb``, see the module docstring); the layout is read from the space.

    Args:
        observation_space: VRGrasp-v0's Dict space, possibly with transposed image keys.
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
        missing = [k for k in (*IMAGE_CHANNELS, *MATRIX_KEYS) if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"observation space lacks {missing}; expected VRGrasp-v0's")
        if features_dim < 1 or image_size < 8:
            raise ValueError(
                f"features_dim must be >= 1 and image_size >= 8, got {features_dim}, {image_size}"
            )
        super().__init__(observation_space, features_dim)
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
        self.cnn = nn.Sequential(
            nn.Conv2d(5, 16, 5, stride=2, padding=2),
            nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_cnn = self.cnn(torch.zeros(1, 5, self.image_size, self.image_size)).shape[1]
        self.matrices = nn.Sequential(nn.Linear(32, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(n_cnn + 64, features_dim), nn.ReLU())

    def _channels_first(self, observations: Mapping[str, torch.Tensor], key: str) -> torch.Tensor:
        x = observations[key].float()
        if self.layouts[key] == "first":
            return x
        if x.shape[-1] == 1:  # (B, H, W, 1) -> (B, 1, H, W) is the same memory: no copy
            return x.reshape(x.shape[0], 1, *x.shape[1:3])
        return x.permute(0, 3, 1, 2)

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
            in [0, 1] (the fraction of each pooled cell on the object).
        """
        # Pool each key before stacking: full-resolution copies cost more than the CNN.
        rgb = self._pool(self._channels_first(observations, "rgb")) / 255.0
        depth = self._channels_first(observations, "depth")
        depth = self._pool(((depth - DEPTH_CENTER_M) / DEPTH_SCALE_M).clamp(-2.0, 2.0))
        mask = self._pool(self._channels_first(observations, "mask"))
        return torch.cat([rgb, depth, mask], dim=1)

    def forward(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, features_dim) features of a batch of observations."""
        matrices = torch.cat([observations[k].float() for k in MATRIX_KEYS], dim=1)
        return self.head(
            torch.cat([self.cnn(self.image(observations)), self.matrices(matrices)], 1)
        )


class OneStepReplayBuffer(DictReplayBuffer):
    """SAC's replay buffer for one-step episodes: stores each observation once.

    Every VRGrasp-v0 transition ends its episode, so SB3's TD target ``r + (1 - done) * gamma *
    Q(s', a')`` is ``r`` whatever ``s'`` is, and ``s'`` (the terminal observation) equals ``s``
    anyway. The buffer keeps no next observations and hands the observations back in their
    place, halving memory: about 131 kB per transition at 128 x 128 (rgb 49 152 B, depth
    65 536 B as float32, mask 16 384 B, matrices 128 B), 2.6 GB for 20 000 transitions against
    5.2 GB in SB3's `DictReplayBuffer`.

    Raises:
        ValueError: From `add`, for a transition that does not end its episode.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.next_observations = {}  # dropped before any page of them was touched

    def add(  # noqa: D102 - as DictReplayBuffer.add
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if not np.all(done):
            raise ValueError(
                "OneStepReplayBuffer holds one-step episodes only; a transition did not end "
                "its episode (use SB3's DictReplayBuffer for longer episodes)"
            )
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> DictReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        return samples._replace(next_observations=samples.observations)


def _positive_int(name: str, value: Any, minimum: int = 1) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"RLConfig.{name} must be an int >= {minimum}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class RLConfig:
    """One RL run: algorithm, reward, budget, seed and the algorithm's hyperparameters.

    Defaults suit one-step episodes: ``gamma = 0`` (the return is the episode's one reward; SB3
    accepts it), short PPO rollouts, a small SAC buffer (memory: `OneStepReplayBuffer`).

    Attributes:
        algo (str): ``"ppo"`` or ``"sac"``. Defaults to ``"ppo"``.
        reward (str): ``"sim"`` (the simulated trial, ``VRGrasp-v0``) or ``"critic"`` (the
            critic's probability, ``VRGraspCritic-v0``, no physics). Defaults to ``"sim"``.
        critic (str): The critic for ``reward="critic"``: ``"geometry-aware"``, ``"baseline"``
            or a checkpoint path; each env process loads its own. Defaults to
            ``"geometry-aware"``.
        steps (int): Environment steps (= episodes) to train; PPO rounds up to whole rollouts
            of ``ppo_n_steps * n_envs``. Defaults to 50 000.
        n_envs (int): Parallel envs. Defaults to 2.
        vec (str): ``"subproc"`` (one process per env) or ``"dummy"`` (in this process).
            Defaults to ``"subproc"``.
        seed (int): Seeds everything (see the module docstring). Defaults to 0.
        split (str): Objects trained on: ``"train"``, ``"test"`` or ``"all"``. Defaults to
            ``"train"``.
        learning_rate (float): Adam's learning rate. Defaults to 3e-4.
        gamma (float): Discount, in [0, 1]; irrelevant for one-step episodes. Defaults to 0.
        features_dim (int): `GraspFeatures` output size. Defaults to 256.
        checkpoint_every (int): Env steps between checkpoints. Defaults to 5 000.
        torch_threads (int): Torch threads in this process and in every env process.
            Defaults to 1.
        ppo_n_steps (int): Steps per env per PPO rollout. Defaults to 64.
        ppo_batch_size (int): PPO minibatch, > 1. Defaults to 64.
        ppo_n_epochs (int): PPO epochs per rollout. Defaults to 4.
        ppo_ent_coef (float): PPO entropy bonus, >= 0. Defaults to 0.
        sac_buffer_size (int): SAC replay transitions (about 131 kB each). Defaults to 20 000.
        sac_learning_starts (int): Random-action steps before SAC learns. Defaults to 1 000.
        sac_batch_size (int): SAC minibatch. Defaults to 64.
        sac_train_freq (int): Steps per env between SAC updates. Defaults to 1.
        sac_gradient_steps (int): Gradient steps per SAC update. Defaults to 1.
    """

    algo: str = "ppo"
    reward: str = "sim"
    critic: str = "geometry-aware"
    steps: int = 50_000
    n_envs: int = 2
    vec: str = "subproc"
    seed: int = 0
    split: str = "train"
    learning_rate: float = 3e-4
    gamma: float = 0.0
    features_dim: int = 256
    checkpoint_every: int = 5_000
    torch_threads: int = 1
    ppo_n_steps: int = 64
    ppo_batch_size: int = 64
    ppo_n_epochs: int = 4
    ppo_ent_coef: float = 0.0
    sac_buffer_size: int = 20_000
    sac_learning_starts: int = 1_000
    sac_batch_size: int = 64
    sac_train_freq: int = 1
    sac_gradient_steps: int = 1

    def __post_init__(self) -> None:
        for name, allowed in (("algo", ALGOS), ("reward", REWARDS), ("vec", VECS)):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"RLConfig.{name} must be one of {allowed}, got {getattr(self, name)!r}"
                )
        if self.split not in SPLITS:
            raise ValueError(f"RLConfig.split must be one of {SPLITS}, got {self.split!r}")
        if not isinstance(self.critic, str) or not self.critic:
            raise ValueError(f"RLConfig.critic must be a critic name or path, got {self.critic!r}")
        for name in ("steps", "n_envs", "features_dim", "checkpoint_every", "torch_threads"):
            _positive_int(name, getattr(self, name))
        for name in ("ppo_n_steps", "ppo_n_epochs", "sac_buffer_size", "sac_batch_size"):
            _positive_int(name, getattr(self, name))
        for name in ("sac_train_freq", "sac_gradient_steps"):
            _positive_int(name, getattr(self, name))
        _positive_int("seed", self.seed, 0)
        _positive_int("sac_learning_starts", self.sac_learning_starts, 0)
        _positive_int("ppo_batch_size", self.ppo_batch_size, 2)  # SB3 normalizes advantages
        if self.ppo_n_steps * self.n_envs < 2:
            raise ValueError(
                f"PPO needs ppo_n_steps * n_envs > 1, got {self.ppo_n_steps} * {self.n_envs}"
            )
        for name, low, high in (("learning_rate", 0.0, 1.0), ("gamma", 0.0, 1.0)):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and low <= value <= high):
                raise ValueError(
                    f"RLConfig.{name} must be a number in [{low}, {high}], got {value!r}"
                )
        if self.learning_rate == 0.0:
            raise ValueError("RLConfig.learning_rate must be > 0")
        if not (isinstance(self.ppo_ent_coef, (int, float)) and self.ppo_ent_coef >= 0.0):
            raise ValueError(f"RLConfig.ppo_ent_coef must be >= 0, got {self.ppo_ent_coef!r}")

    @property
    def env_id(self) -> str:
        """``"VRGrasp-v0"`` for the simulated reward, ``"VRGraspCritic-v0"`` for the critic's."""
        return "VRGrasp-v0" if self.reward == "sim" else "VRGraspCritic-v0"

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RLConfig:
        """Rebuild from `to_dict`'s output; unknown keys raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown RLConfig field(s) {unknown}")
        return cls(**data)


def _build_env(
    rank: int, env_id: str, env_kwargs: dict[str, Any], monitor_dir: str | None, threads: int
) -> gym.Env:
    """One env of a vector env (module level, so SubprocVecEnv can pickle it)."""
    torch.set_num_threads(threads)
    import agents  # noqa: F401 - registers VRGraspCritic-v0
    import grasp_env  # noqa: F401 - registers VRGrasp-v0

    filename = None if monitor_dir is None else os.path.join(monitor_dir, str(rank))
    return Monitor(gym.make(env_id, **env_kwargs), filename=filename)


def make_vec_env(config: RLConfig, monitor_dir: str | os.PathLike | None = None) -> VecEnv:
    """``config.n_envs`` Monitor-wrapped envs in a `SubprocVecEnv` or a `DummyVecEnv`.

    Env ``k`` resets first with ``config.seed + k``. For ``reward="critic"`` each env (each
    process with ``vec="subproc"``) loads ``config.critic`` itself; torch runs on
    ``config.torch_threads`` threads there.

    Args:
        config: The run's config.
        monitor_dir: Folder for the Monitor CSVs (``{rank}.monitor.csv``: reward, length,
            time of every episode); None writes none.

    Returns:
        The vector env; close it when done.
    """
    env_kwargs: dict[str, Any] = {"split": config.split}
    if config.reward == "critic":
        env_kwargs.update(critic=config.critic, mode="critic")
    if monitor_dir is not None:
        os.makedirs(monitor_dir, exist_ok=True)
    folder = None if monitor_dir is None else os.fspath(monitor_dir)
    fns = [
        functools.partial(_build_env, k, config.env_id, env_kwargs, folder, config.torch_threads)
        for k in range(config.n_envs)
    ]
    venv = (
        SubprocVecEnv(fns, start_method=START_METHOD)
        if config.vec == "subproc"
        else DummyVecEnv(fns)
    )
    venv.seed(config.seed)
    return venv


def _policy_kwargs(config: RLConfig) -> dict[str, Any]:
    return {
        "features_extractor_class": GraspFeatures,
        "features_extractor_kwargs": {"features_dim": config.features_dim},
        "normalize_images": False,  # GraspFeatures scales every channel itself
    }


def _build_model(config: RLConfig, venv: VecEnv, tb_dir: str) -> BaseAlgorithm:
    common: dict[str, Any] = {
        "policy": "MultiInputPolicy",
        "env": venv,
        "learning_rate": config.learning_rate,
        "gamma": config.gamma,
        "seed": config.seed,
        "policy_kwargs": _policy_kwargs(config),
        "tensorboard_log": tb_dir,
        "device": "cpu",
        "verbose": 0,
    }
    if config.algo == "ppo":
        return PPO(
            n_steps=config.ppo_n_steps,
            batch_size=config.ppo_batch_size,
            n_epochs=config.ppo_n_epochs,
            ent_coef=config.ppo_ent_coef,
            **common,
        )
    return SAC(
        buffer_size=config.sac_buffer_size,
        learning_starts=config.sac_learning_starts,
        batch_size=config.sac_batch_size,
        train_freq=config.sac_train_freq,
        gradient_steps=config.sac_gradient_steps,
        replay_buffer_class=OneStepReplayBuffer,
        **common,
    )


class _RunStats(BaseCallback):
    """Counts Monitor's finished episodes, logs the config table, shows a tqdm bar."""

    def __init__(self, config: RLConfig, progress: bool) -> None:
        super().__init__()
        self.config = config
        self.progress = progress
        self.episodes = 0
        self.reward_sum = 0.0
        self._bar: Any = None

    def _on_training_start(self) -> None:
        rows = "\n".join(f"|{k}|{v}|" for k, v in self.config.to_dict().items())
        self.logger.record(
            "config", f"|field|value|\n|-|-|\n{rows}", exclude=("stdout", "log", "json", "csv")
        )
        self.logger.dump(self.num_timesteps)
        if self.progress:
            from tqdm import tqdm

            total = self.locals["total_timesteps"] - self.model.num_timesteps
            label = f"{self.config.algo}-{self.config.reward}"
            self._bar = tqdm(total=total, unit="ep", desc=label, dynamic_ncols=True)

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get("episode")
            if episode is not None:
                self.episodes += 1
                self.reward_sum += float(episode["r"])
        if self._bar is not None:
            self._bar.update(self.training_env.num_envs)
            recent = [float(e["r"]) for e in self.model.ep_info_buffer]
            if recent:
                self._bar.set_postfix(reward=f"{np.mean(recent):.3f}", refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


class _Checkpoints(BaseCallback):
    """Saves ``model_{steps}_steps.zip`` every ``every`` env steps, after the updates.

    SB3's `CheckpointCallback` saves from ``_on_step``, before the update that follows the
    rollout (its PPO checkpoint at step N lacks the update on steps up to N). This one saves when
    the next rollout starts, so a checkpoint holds every update its step count implies.
    Files are written under another name and renamed: a killed run leaves no half file.
    """

    def __init__(self, folder: pathlib.Path, every: int) -> None:
        super().__init__()
        self.folder = folder
        self.every = every
        self._next = every

    def _on_training_start(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            path = self.folder / f"model_{self.num_timesteps}_steps.zip"
            self.model.save(path.with_suffix(".part"))
            os.replace(path.with_suffix(".part"), path)
            self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return True


def _versions() -> dict[str, str]:
    from importlib import metadata

    import stable_baselines3

    try:
        vrgrasp = metadata.version("vrgrasp")
    except metadata.PackageNotFoundError:
        vrgrasp = "unknown"
    return {
        "vrgrasp": vrgrasp,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _write_json(path: pathlib.Path, data: Mapping[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)  # a killed run never leaves half a config.json


def _read_run(path: pathlib.Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot read {path}: {err}") from err
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a VRGrasp RL run's config.json (format {FORMAT!r})")
    return data


def _checkpoints(folder: pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    """(timesteps, path) of `_Checkpoints`' ``model_{steps}_steps.zip`` files, oldest first."""
    found = []
    for path in folder.glob("model_*_steps.zip"):
        count = path.stem[len("model_") : -len("_steps")]
        if count.isdigit():
            found.append((int(count), path))
    return sorted(found)


def _resume_point(
    config: RLConfig, out: pathlib.Path, resume: bool
) -> tuple[int, pathlib.Path | None]:
    """Timesteps already done and the model file to continue from (0, None for a new run)."""
    config_path, model_path = out / "config.json", out / "model.zip"
    candidates = _checkpoints(out / "checkpoints")
    if not (config_path.exists() or model_path.exists() or candidates):
        return 0, None
    if not resume:
        raise FileExistsError(
            f"{out} already holds an RL run; resume it (resume=True, --resume) or pick another "
            "output folder"
        )
    previous = _read_run(config_path)
    saved = RLConfig.from_dict(previous["config"])
    if dataclasses.replace(saved, steps=config.steps) != config:
        changed = sorted(
            k for k, v in saved.to_dict().items() if k != "steps" and getattr(config, k) != v
        )
        raise ValueError(f"cannot resume {out}: the config differs in {changed} (only steps may)")
    if previous.get("status") == "complete" and model_path.exists():
        candidates.append((int(previous["timesteps"]), model_path))
    # The newest; on a tie the final model.zip (appended last) wins over its checkpoint.
    return max(candidates, default=(0, None), key=lambda c: (c[0], c[1] == model_path))


def train(
    config: RLConfig, out_dir: str | os.PathLike, progress: bool = True, resume: bool = False
) -> pathlib.Path:
    """Train PPO or SAC on VRGrasp-v0 and save the model beside its config and figures.

    Writes into ``out_dir``: ``tb/`` (TensorBoard: SB3's losses and episode rewards, the config
    as a table), ``monitor/`` (every episode's reward), ``checkpoints/model_{steps}_steps.zip``
    every ``config.checkpoint_every`` steps (a killed run keeps them), ``model.zip`` and
    ``config.json`` (``status`` ``"running"`` until the run completes; then also versions,
    ``timesteps`` (in all), ``resumed_from``, and for this call ``wall_s`` (of SB3's ``learn``:
    collection and updates, not the env processes' start), ``episodes``, ``episodes_per_s``
    (env steps per second including learning), ``mean_reward``, and
    ``mean_reward_last_100``, Monitor's mean over the last 100 episodes).

    Args:
        config: The run.
        out_dir: Output folder.
        progress: Show a tqdm progress bar.
        resume: Continue the run in ``out_dir`` from its newest checkpoint (its config must
            equal ``config`` except ``steps``, which may grow). Resumed runs do not repeat an
            uninterrupted run bit for bit, and SAC restarts with an empty replay buffer.

    Returns:
        The path of ``model.zip``.

    Raises:
        FileExistsError: If ``out_dir`` holds a run and ``resume`` is false.
        ValueError: If the run to resume has another config.
    """
    out = pathlib.Path(out_dir)
    done, start_from = _resume_point(config, out, resume)
    model_path, config_path = out / "model.zip", out / "config.json"
    if start_from == model_path and done >= config.steps:
        return model_path
    out.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {"format": FORMAT, "config": config.to_dict(), "status": "running"}
    _write_json(config_path, record)
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    set_random_seed(config.seed)
    venv = make_vec_env(config, monitor_dir=out / "monitor")
    try:
        tb_dir = str(out / "tb")
        if start_from is None:
            model = _build_model(config, venv, tb_dir)
        else:
            venv.seed(config.seed + done)  # fresh episodes, not a replay of the first ones
            model = _ALGO_CLASSES[config.algo].load(
                start_from, env=venv, device="cpu", tensorboard_log=tb_dir
            )
        stats = _RunStats(config, progress)
        saver = _Checkpoints(out / "checkpoints", config.checkpoint_every)
        start = time.perf_counter()
        model.learn(
            total_timesteps=max(config.steps - model.num_timesteps, 0),
            callback=[stats, saver],
            tb_log_name=config.algo,
            reset_num_timesteps=start_from is None,
        )
        wall = time.perf_counter() - start
        model.save(model_path)
        steps_now = int(model.num_timesteps) - done
        recent = [float(e["r"]) for e in model.ep_info_buffer]
        record.update(
            status="complete",
            algo=config.algo,
            versions=_versions(),
            wall_s=round(wall, 3),
            timesteps=int(model.num_timesteps),
            resumed_from=done,
            episodes=stats.episodes,
            episodes_per_s=round(steps_now / wall, 3) if wall > 0 else None,
            mean_reward=stats.reward_sum / stats.episodes if stats.episodes else None,
            mean_reward_last_100=float(np.mean(recent)) if recent else None,
        )
        _write_json(config_path, record)
    finally:
        venv.close()
        torch.set_num_threads(threads)
    return model_path


def _zip_algo(path: pathlib.Path) -> str:
    """The algorithm a SB3 ``.zip`` holds, read from its ``data`` JSON (no weights loaded)."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = str(data["policy_class"]["__module__"])
    except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile) as err:
        raise ValueError(f"{path} is not a stable-baselines3 model file: {err}") from err
    if module.startswith("stable_baselines3.sac."):
        return "sac"
    if "clip_range" in data and "n_epochs" in data:  # PPO's policy lives in common.policies
        return "ppo"
    raise ValueError(f"{path} holds a {module} model, neither PPO nor SAC")


class RLPolicy:
    """A trained PPO or SAC policy that maps one VRGrasp-v0 observation to one action.

    ``act`` takes the observation as ``env.reset()`` returns it (unbatched, channel-last) and
    returns the deterministic action; ``env.unwrapped.action_to_pose(action)`` turns it into a
    world pose (the conversion needs the episode's placement point, which only the env knows).
    `agents.evaluation.run_episodes` accepts it as a planner.

    Args:
        model: The SB3 model.
        algo: ``"ppo"`` or ``"sac"``.
        run: The run's ``config.json`` contents, or None for a bare model file.
    """

    def __init__(self, model: BaseAlgorithm, algo: str, run: Mapping[str, Any] | None = None):
        self.model = model
        self.algo = algo
        self.run = dict(run or {})

    def __repr__(self) -> str:
        return f"RLPolicy(algo={self.algo!r}, timesteps={self.model.num_timesteps})"

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The policy's deterministic action on one observation.

        Args:
            observation: VRGrasp-v0's observation dict, unbatched (``rgb`` (H, W, 3) uint8).

        Returns:
            (6,) float32 action in [-1, 1].

        Raises:
            TypeError: If ``observation`` is not a dict.
            ValueError: If keys are missing or the observation is batched.
        """
        if not isinstance(observation, Mapping):
            raise TypeError(f"observation must be a dict, got {type(observation).__name__}")
        missing = [k for k in (*IMAGE_CHANNELS, *MATRIX_KEYS) if k not in observation]
        if missing:
            raise ValueError(f"observation lacks {missing}; pass VRGrasp-v0's observation dict")
        if np.ndim(observation["rgb"]) != 3:
            raise ValueError(
                f"act takes one observation (rgb (H, W, 3)), got rgb {np.shape(observation['rgb'])}"
            )
        obs = {k: np.asarray(observation[k]) for k in (*IMAGE_CHANNELS, *MATRIX_KEYS)}
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float32).reshape(6)


def load_policy(path: str | os.PathLike) -> RLPolicy:
    """Load a policy saved by `train`.

    Args:
        path: A run folder (with ``model.zip`` and ``config.json``) or a ``.zip`` (a run's
            model, a checkpoint, or a bare SB3 model); the algorithm is read from the run's
            ``config.json`` when there is one and checked against the file.

    Returns:
        The policy, on the CPU.

    Raises:
        FileNotFoundError: If there is no model file.
        ValueError: If the file is not a PPO/SAC model or disagrees with its ``config.json``.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no run folder or model file at {path}")
    if path.is_dir():
        run_dir, model_path = path, path / "model.zip"
    else:
        model_path = path
        run_dir = path.parent.parent if path.parent.name == "checkpoints" else path.parent
    if not model_path.is_file():
        raise FileNotFoundError(
            f"no model.zip in {path}: the run has not finished; resume it or load a file in "
            "its checkpoints/"
        )
    algo = _zip_algo(model_path)
    run = None
    if (run_dir / "config.json").is_file():
        run = _read_run(run_dir / "config.json")
        configured = run.get("config", {}).get("algo")
        if configured != algo:
            raise ValueError(
                f"{run_dir / 'config.json'} says algo {configured!r} but {model_path} holds a "
                f"{algo.upper()} model"
            )
    model = _ALGO_CLASSES[algo].load(model_path, device="cpu")
    return RLPolicy(model, algo, run)
