"""RL policy room: `RLPolicy` (one observation in, one action out) and `load_policy` (torch, SB3).

Loading reads the run's ``config.json`` and the model zip's weights, never SB3's pickled data:
see `agents.rl` for where SB3 would unpickle and why this does not.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from agents.rl.config import RLConfig
from agents.rl.models import build_model, load_weights, model_settings
from agents.rl.records import check_recorded_settings, read_record, run_critic, space_from_json
from agents.rl.shipped import SHIPPED, shipped_path
from agents.rl.training import env_spaces, make_env

__all__ = ["RLPolicy", "load_policy"]


class RLPolicy:
    """A trained policy that maps one observation of its env to one action.

    ``act`` takes the observation as ``env.reset()`` returns it (unbatched, channel-last) and
    returns the deterministic action. `make_env` builds the env the policy was trained in (its
    design and observation); stepping that env with the action runs the grasp. For the full
    design ``env.unwrapped.action_to_pose(action)`` turns the action into a world pose (the
    conversion needs the episode's placement point, which only the env knows), and
    `agents.evaluation.run_episodes` accepts the policy as a planner; a design's action means a
    pose only to its own wrapper (`agents.evaluation.run_episodes` steps ``make_env()``'s env).

    Args:
        model: The SB3 model.
        algo: The registered algorithm's name (``"ppo"``, ``"sac"``, ...).
        run: The run's ``config.json`` contents, or None for a bare model file.
        config: The run's `RLConfig` (read from ``run`` when not given; the defaults with
            ``algo`` when neither is).
    """

    def __init__(
        self,
        model: BaseAlgorithm,
        algo: str,
        run: Mapping[str, Any] | None = None,
        config: RLConfig | None = None,
    ):
        self.model = model
        self.algo = algo
        self.run = dict(run or {})
        if config is None:
            recorded = self.run.get("config")
            config = RLConfig.from_dict(recorded) if recorded else RLConfig(algo=algo)
        self.config = config

    def __repr__(self) -> str:
        return f"RLPolicy(algo={self.algo!r}, timesteps={self.model.num_timesteps})"

    def make_env(self, **env_kwargs: Any) -> Any:
        """A new env of the policy's design and observation, on the simulated reward.

        Args:
            **env_kwargs: `VRGraspEnv` arguments (``split`` defaults to the training split).

        Returns:
            The env (``agents.rl.make_env``); close it when done.
        """
        return make_env(dataclasses.replace(self.config, reward="sim"), **env_kwargs)

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The policy's deterministic action on one observation.

        Args:
            observation: The env's observation dict, unbatched (VRGrasp-v0's ``rgb`` (H, W, 3)
                uint8, the compact one's ``depth`` (64, 64, 1) or the height map's
                ``heightmap`` (64, 64, 3)).

        Returns:
            (6,) float32 action in [-1, 1] (the design's action size: 4 for top-down).

        Raises:
            TypeError: If ``observation`` is not a dict.
            ValueError: If keys are missing or the observation is batched.
        """
        if not isinstance(observation, Mapping):
            raise TypeError(f"observation must be a dict, got {type(observation).__name__}")
        keys = list(self.model.observation_space.spaces)
        missing = [k for k in keys if k not in observation]
        if missing:
            raise ValueError(
                f"observation lacks {missing}; pass the observation dict of the policy's env "
                f"(design {self.config.design!r}, observation {self.config.observation!r})"
            )
        image = next(k for k in ("rgb", "depth", "heightmap") if k in keys)
        if np.ndim(observation[image]) != 3:
            raise ValueError(
                f"act takes one observation ({image} (H, W, C)), got {image} "
                f"{np.shape(observation[image])}"
            )
        obs = {k: np.asarray(observation[k]) for k in keys}
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float32).reshape(self.model.action_space.shape)


def _locate(path: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """(run folder, model file) of a run folder, its model.zip or one of its checkpoints."""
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
    return run_dir, model_path


def load_policy(
    path: str | os.PathLike, algo: str | None = None, config: RLConfig | None = None
) -> RLPolicy:
    """Load a policy saved by `train`, without running any code from the files.

    The model is rebuilt from the run's ``config.json`` (algorithm, settings, spaces) and its
    weights are read from the zip with ``torch.load(weights_only=True)``; SB3's ``load`` (which
    unpickles) is not called.

    Args:
        path: A shipped policy's name (`agents.rl.SHIPPED`: ``"qtopt-top-down"``), a run
            folder (with ``model.zip`` and ``config.json``), its ``model.zip`` or a file in its
            ``checkpoints/``, or a bare SB3 model ``.zip`` (no ``config.json`` beside it).
        algo: For a bare model file: its algorithm (built with the registered settings and
            ``RLConfig``'s defaults). For a run, checked against its ``config.json`` if given.
        config: For a bare model file trained with other settings: the `RLConfig` it was
            trained with (instead of ``algo``).

    Returns:
        The policy, on the CPU.

    Raises:
        FileNotFoundError: If there is no model file (the message lists the shipped names).
        ValueError: If ``path`` is empty, the algorithm is not known (a bare file without
            ``algo`` or ``config``), disagrees with ``config.json`` or ``config.json`` lacks its
            algorithm record, the run's critic (``features="critic-encoder"``) is neither
            shipped nor a file inside the run folder (`agents.rl.records.run_critic`), or the
            file's weights do not fit it.
    """
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise ValueError(
            f"load_policy takes a shipped policy's name ({', '.join(SHIPPED)}) or a run "
            f"folder or model file, got {path!r}"
        )
    if isinstance(path, str) and path in SHIPPED and not pathlib.Path(path).exists():
        path = shipped_path(path)
    if not pathlib.Path(path).exists():
        raise FileNotFoundError(
            f"no run folder or model file at {path}, and {os.fspath(path)!r} is not a shipped "
            f"policy (shipped: {', '.join(SHIPPED)})"
        )
    run_dir, model_path = _locate(pathlib.Path(path))
    run = None
    if (run_dir / "config.json").is_file():
        where = run_dir / "config.json"
        run = read_record(where)
        if not isinstance(run.get("config"), Mapping):
            raise ValueError(f"{where} has no config record (the run's RLConfig)")
        config_now = RLConfig.from_dict(run["config"])
        told = algo if algo is not None else getattr(config, "algo", None)
        if told is not None and told != config_now.algo:
            raise ValueError(f"{where} says algo {config_now.algo!r}, not {told!r}")
        check_recorded_settings(run, config_now, model_settings(config_now), str(where))
        config_now = run_critic(config_now, run_dir)  # a path: inside the run folder
        recorded = run.get("spaces")
        if recorded is not None:
            observation, action = (space_from_json(recorded[k]) for k in ("observation", "action"))
        else:  # a run recorded before spaces were
            observation, action = env_spaces(config_now)
    else:
        if config is None and algo is None:
            raise ValueError(
                f"{model_path} has no config.json beside it to say its algorithm; pass "
                "algo= (vrgrasp rl eval --algo) or config=, the RLConfig it was trained with"
            )
        if config is not None and algo is not None and config.algo != algo:
            raise ValueError(f"algo={algo!r} but config.algo is {config.algo!r}")
        config_now = config if config is not None else RLConfig(algo=algo)
        observation, action = env_spaces(config_now)
    model = build_model(config_now, policy_spaces=(observation, action))
    load_weights(model, model_path)
    return RLPolicy(model, config_now.algo, run, config=config_now)
