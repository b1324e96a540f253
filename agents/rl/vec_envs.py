"""RL vector-env room: the critic's reward batched over a vector env, and per-env monitors (SB3).

`BatchedCriticReward` scores every env's episode of a vector env in this process, with one
critic call per step, instead of a critic in every env (``VRGraspCritic-v0`` per env). Its
envs end their episodes without physics (`agents.wrappers.DeferredCriticReward`) and hand out
the observation and the pose; the critic encodes each new observation once, in a batch over
the envs, while the envs start their next episodes, and scores all envs' poses at once. The
rewards equal ``VRGraspCritic-v0``'s on the same seeds and actions up to float rounding
(within 1e-5: a batch takes other convolution kernels than one image). Why it is faster: the
critic's cost is its image encoding, and on the CPU torch runs the shape network's 3D
convolutions through its slow reference kernels for a batch of one and through oneDNN for
two or more (`benchmarks/rl_throughput.py` measures it).

`EnvMonitors` is SB3's `Monitor` for every env of a vector env, kept outside it: a reward
filled in outside the envs is logged as they get it (``{k}.monitor.csv``, ``info["episode"]``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from agents.rl.records import monitor_stem
from agents.scoring import Scorer, check_scores, score_poses
from agents.wrappers import DEFERRED_OBSERVATION, DEFERRED_POSE, check_rig

__all__ = ["BatchedCriticReward", "EnvMonitors"]


class _EnvRig:
    """What `critic.GraspCritic.check_env` reads of an env, fetched from a vector env's env 0."""

    def __init__(self, venv: VecEnv) -> None:
        for name in ("gripper", "camera", "camera_ranges"):
            value = venv.get_attr(name, [0])[0] if venv.has_attr(name) else None
            setattr(self, name, value)


class BatchedCriticReward(VecEnvWrapper):
    """A critic's success probability as the reward of every env of a vector env, batched.

    The envs must be `agents.wrappers.DeferredCriticReward` envs (wrapped in any action
    design and observation): their `reset` info carries the episode's VRGrasp-v0 observation
    and their `step` info the pose tried. Per step this wrapper

    1. sends the actions to the envs (`step_async`) and, while they end their episodes and
       start the next (`SubprocVecEnv`: in their processes), encodes the observations it has
       not encoded yet in one batch (`critic.GraspCritic.encode_many`);
    2. scores every ended episode's pose on its observation in one call
       (`critic.GraspCritic.score_encoded`) and puts the probabilities in the rewards and in
       ``info["critic_probability"]``, as ``VRGraspCritic-v0`` does.

    A scorer without ``encode_many`` and ``score_encoded`` (`agents.scoring.Scorer`) is asked
    env by env. An observation the critic refuses (no object in view) raises its ValueError
    from `step_wait`, after the envs answered.

    Args:
        venv: The vector env of `DeferredCriticReward` envs.
        critic: A `critic.GraspCritic` (or any scorer); it runs in this process.

    Raises:
        TypeError: If ``critic`` has no ``score``, or (at the first `reset`) the envs are not
            `DeferredCriticReward` envs.
    """

    def __init__(self, venv: VecEnv, critic: Scorer) -> None:
        super().__init__(venv)
        if not callable(getattr(critic, "score", None)):
            raise TypeError(
                f"critic must have a score(observation, poses) method, got {type(critic).__name__}"
            )
        self.critic = critic
        self.batched = callable(getattr(critic, "encode_many", None)) and callable(
            getattr(critic, "score_encoded", None)
        )
        self._observations: list[dict[str, np.ndarray] | None] = [None] * self.num_envs
        self._encodings: list[Any] = [None] * self.num_envs
        self._error: ValueError | None = None
        check_rig(critic, _EnvRig(venv))

    # -- the episodes' observations ---------------------------------------------------------
    def _take_observations(self, indices: Sequence[int]) -> None:
        """Keep the new episodes' observations of envs ``indices`` (from their reset infos)."""
        infos = self.venv.reset_infos
        for i in indices:
            observation = infos[i].pop(DEFERRED_OBSERVATION, None)
            if observation is None:
                raise TypeError(
                    "BatchedCriticReward needs agents.wrappers.DeferredCriticReward envs: env "
                    f"{i}'s reset info has no {DEFERRED_OBSERVATION!r}"
                )
            self._observations[i], self._encodings[i] = observation, None
        self.reset_infos = infos

    def _encode_new(self) -> None:
        """Encode every kept observation not encoded yet, in one batch."""
        todo = [i for i, e in enumerate(self._encodings) if e is None]
        if not todo or not self.batched:
            return
        try:
            encoding = self.critic.encode_many([self._observations[i] for i in todo])
        except ValueError as err:
            raise ValueError(f"vector env: {err}") from err
        for row, i in enumerate(todo):
            self._encodings[i] = {k: v[row : row + 1] for k, v in encoding.items()}

    def _score(self, indices: list[int], poses: np.ndarray) -> np.ndarray:
        """(len(indices),) probabilities of ``poses`` (one (7,) per env) on the envs' episodes."""
        if not self.batched:
            return np.array(
                [
                    score_poses(self.critic, self._observations[i], pose[None])[0]
                    for i, pose in zip(indices, poses, strict=True)
                ]
            )
        self._encode_new()
        import torch  # the encodings are torch tensors: a critic is loaded, so torch is too

        parts = [self._encodings[i] for i in indices]
        encoding = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
        scores = self.critic.score_encoded(encoding, poses[:, None, :])
        return check_scores(np.asarray(scores)[:, 0], len(indices), self.critic)

    # -- VecEnv -----------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        """Reset every env and keep the observations their episodes are scored on."""
        obs = self.venv.reset()
        self._take_observations(range(self.num_envs))
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send the actions, then encode the episodes' observations while the envs work."""
        self.venv.step_async(actions)
        try:
            self._encode_new()
        except ValueError as err:  # raised from step_wait, once the envs have answered
            self._error = err

    def step_wait(self) -> VecEnvStepReturn:
        """The envs' step with the critic's probabilities as rewards (one critic call)."""
        obs, rewards, dones, infos = self.venv.step_wait()
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        rewards = np.array(rewards, copy=True)
        scored = [i for i, info in enumerate(infos) if DEFERRED_POSE in info]
        if scored:
            poses = np.stack([infos[i].pop(DEFERRED_POSE) for i in scored])
            for i, probability in zip(scored, self._score(scored, poses), strict=True):
                rewards[i] = probability
                infos[i]["critic_probability"] = float(probability)
        self._take_observations(np.flatnonzero(dones).tolist())
        return obs, rewards, dones, infos


class EnvMonitors(VecEnvWrapper):
    """SB3's `Monitor` for each env of a vector env, from outside it.

    For a reward the envs do not compute themselves (`BatchedCriticReward`): each env's
    episodes are logged as its `Monitor` would, to ``{folder}/{k}.monitor.csv`` (a JSON header
    line with ``t_start`` and ``env_id``, then ``r``, ``l``, ``t`` per episode), and an ended
    episode's info gets ``info["episode"] = {"r", "l", "t"}`` (what SB3 reads for its episode
    statistics).

    Args:
        venv: The vector env.
        folder: Where the CSVs go (created); None writes none.
        env_id: The env id the header records (``Monitor`` records ``env.spec.id``).
        resumed_from: For a resumed run: the checkpoint's timesteps, which name the CSVs
            (`agents.rl.records.monitor_stem`). Defaults to 0, a new run.
    """

    def __init__(
        self,
        venv: VecEnv,
        folder: str | os.PathLike | None,
        env_id: str | None,
        resumed_from: int = 0,
    ) -> None:
        super().__init__(venv)
        self.t_start = time.time()
        self._writers = []
        if folder is not None:
            os.makedirs(folder, exist_ok=True)
            header = {"t_start": self.t_start, "env_id": str(env_id)}
            self._writers = [
                ResultsWriter(
                    os.path.join(os.fspath(folder), monitor_stem(k, resumed_from)), header=header
                )
                for k in range(self.num_envs)
            ]
        self._returns = np.zeros(self.num_envs, dtype=np.float64)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)

    def reset(self) -> VecEnvObs:
        """Reset every env; episodes start over."""
        obs = self.venv.reset()
        self.reset_infos = self.venv.reset_infos
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        """The envs' step; ended episodes are logged and get ``info["episode"]``."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self.reset_infos = self.venv.reset_infos
        self._returns += np.asarray(rewards, dtype=np.float64)
        self._lengths += 1
        for i in np.flatnonzero(dones):
            episode = {
                "r": round(float(self._returns[i]), 6),
                "l": int(self._lengths[i]),
                "t": round(time.time() - self.t_start, 6),
            }
            infos[i]["episode"] = episode
            if self._writers:
                self._writers[i].write_row(episode)
            self._returns[i], self._lengths[i] = 0.0, 0
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close the envs and the CSVs."""
        try:
            self.venv.close()
        finally:
            for writer in self._writers:
                writer.close()
