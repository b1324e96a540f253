"""The critic as a reward: a Gymnasium wrapper over VRGrasp-v0, and the ``VRGraspCritic-v0`` maker.

`CriticReward` replaces the simulated grasp trial's 0/1 reward by a scorer's success
probability of the action's pose on the episode's observation. With ``mode="critic"`` no
physics runs (an episode costs a reset, a render and one critic call); with ``mode="both"`` the
trial runs too and its label lands in ``info``, for measuring how far the two disagree.

`make_critic_env` is the entry point of the id ``VRGraspCritic-v0``, registered when this
module is imported (``import agents`` imports it)::

    env = gym.make("VRGraspCritic-v0")                                 # REWARD_CRITIC
    env = gym.make("VRGraspCritic-v0", critic="generalist")            # a name or a path
    env = gym.make("VRGraspCritic-v0", critic=my_critic, mode="both")  # or any scorer object

Unlike `critic.load`, whose default is `critic.RECOMMENDED`, the reward env's default critic is
`REWARD_CRITIC`, named here on purpose: the recorded critic-reward figures (throughput, the RL
baselines trained against the critic) were made with it, and a default that followed the
recommended critic would silently change what they measure.

`DeferredCriticReward` is the same episode with the scoring left to whoever holds the critic:
the env ends each episode without physics and hands out the observation (at `reset`) and the
pose (at `step`), so a vector env can score all its envs in one batched critic call
(`agents.rl.BatchedCriticReward`, what `agents.rl.make_vec_env` uses for ``reward="critic"``).

`grasp_env` never imports torch: a critic is loaded (`critic.load`) only when a name or path
is given.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import register, registry

from agents.scoring import Scorer, score_poses

__all__ = [
    "DEFERRED_OBSERVATION",
    "DEFERRED_POSE",
    "ENV_IDS",
    "MODES",
    "REWARD_CRITIC",
    "CriticReward",
    "DeferredCriticReward",
    "check_rig",
    "make_critic_env",
]

ENV_IDS: tuple[str, ...] = ("VRGraspCritic-v0",)
"""The env ids this module registers."""

REWARD_CRITIC = "geometry-aware"
"""The critic ``VRGraspCritic-v0`` rewards with when none is named: the paper's critic.

Named explicitly rather than following `critic.RECOMMENDED`: the recorded critic-reward
throughput and the RL baselines trained with ``reward="critic"`` were made with this critic, so
the env's default keeps reproducing them. Name another critic (``critic="generalist"``) to
reward with it."""

MODES: tuple[str, ...] = ("critic", "both")
"""``"critic"``: the critic's probability and no physics; ``"both"``: the trial runs too."""

DEFERRED_OBSERVATION = "critic_observation"
"""`DeferredCriticReward`'s `reset` info key: the episode's VRGrasp-v0 observation, to score on."""
DEFERRED_POSE = "critic_pose"
"""`DeferredCriticReward`'s `step` info key: (7,) float64 the world pose to score."""


def check_rig(scorer: object, env: gym.Env) -> None:
    """Let a scorer that knows its gripper and camera check an env's (`critic.GraspCritic`).

    A critic used with another gripper or camera than it was trained for warns
    (`critic.api.CriticMismatchWarning`); scorers without a ``check_env`` are not asked.
    """
    check = getattr(scorer, "check_env", None)
    if callable(check):
        check(env)


def _require_vrgrasp(env: gym.Env, wrapper: str) -> None:
    """Raise TypeError unless ``env`` is VRGrasp-v0's (it ends episodes without physics)."""
    base = env.unwrapped
    for method in ("action_to_pose", "end_episode"):
        if not callable(getattr(base, method, None)):
            raise TypeError(f"{wrapper} wraps VRGrasp-v0; {type(base).__name__} has no {method}()")


def _copy(observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A copy of an observation dict that the env's next step cannot change."""
    return {key: np.array(value, copy=True) for key, value in observation.items()}


class CriticReward(gym.Wrapper):
    """Reward a VRGrasp-v0 episode with a critic's success probability of the chosen pose.

    The episode still ends after its one step. The observation `step` returns is the one
    `reset` returned (the scene before the grasp), as in VRGrasp-v0.

    | mode | physics | reward | extra `info` keys |
    |---|---|---|---|
    | ``"critic"`` | none | critic's | ``critic_probability``, ``position``, ``quaternion`` |
    | ``"both"`` | the trial | critic's | also ``sim_success`` and the trial's keys |

    Args:
        env: A VRGrasp-v0 env (``gym.make("VRGrasp-v0")`` or `VRGraspEnv`).
        critic: Anything with ``score(observation, poses) -> (N,) probabilities``
            (`critic.GraspCritic`, `agents.AntipodalScorer`, ...).
        mode: ``"critic"`` (default) or ``"both"``.

    Raises:
        TypeError: If ``critic`` has no ``score`` or ``env`` is not VRGrasp-v0's.
        ValueError: For an unknown mode.
    """

    def __init__(self, env: gym.Env, critic: Scorer, mode: str = "critic") -> None:
        super().__init__(env)
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if not callable(getattr(critic, "score", None)):
            raise TypeError(
                f"critic must have a score(observation, poses) method, got {type(critic).__name__}"
            )
        _require_vrgrasp(env, "CriticReward")
        self.critic = critic
        self.mode = mode
        self._observation: dict[str, np.ndarray] | None = None
        check_rig(critic, env)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset the wrapped env and remember the observation the critic will score on."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._observation = _copy(obs)
        return obs, info

    def critic_probability(self, action: np.ndarray) -> float:
        """The critic's success probability of an action on this episode's observation.

        Raises:
            RuntimeError: Before the first `reset`.
            ValueError: For an invalid action or a malformed critic output.
        """
        return self._score(action)[0]

    def _score(self, action: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        if self._observation is None:
            raise RuntimeError("call reset() before step()")
        position, quaternion = self.env.unwrapped.action_to_pose(action)
        pose = np.concatenate([position, quaternion])[None]
        return float(score_poses(self.critic, self._observation, pose)[0]), position, quaternion

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        """One grasp: the reward is the critic's probability of the action's pose.

        Raises:
            RuntimeError: If no episode is running (as VRGrasp-v0's `step`).
            ValueError: For an invalid action or a malformed critic output; the episode then
                goes on.
        """
        # Everything that can reject the action runs before the episode is ended.
        probability, position, quaternion = self._score(action)
        if self.mode == "both":
            obs, _, terminated, truncated, info = self.env.step(action)
            info["sim_success"] = bool(info["success"])
        else:
            obs, info = self.env.unwrapped.end_episode()
            terminated, truncated = True, False
            info.update(position=position, quaternion=quaternion)
        info["critic_probability"] = probability
        return obs, probability, terminated, truncated, info


class DeferredCriticReward(gym.Wrapper):
    """`CriticReward` in ``mode="critic"`` with the scoring left to the caller.

    Where `CriticReward` would score, this wrapper hands out what the score needs and leaves
    the reward NaN: `reset` puts a copy of the episode's VRGrasp-v0 observation into its info
    (`DEFERRED_OBSERVATION`), `step` ends the episode without physics and puts the action's
    world pose into its info (`DEFERRED_POSE`, (7,) xyz metres + quaternion xyzw, as
    `CriticReward` scores it; also ``position`` and ``quaternion``). The critic's probability of
    that pose on that observation is the episode's reward: `agents.rl.BatchedCriticReward`
    fills it in for every env of a vector env with one critic call, equal to what
    ``VRGraspCritic-v0`` gives on the same seeds and actions. The env needs no torch.

    Args:
        env: A VRGrasp-v0 env (``gym.make("VRGrasp-v0")`` or `VRGraspEnv`); an action design
            (`grasp_env.envs.designs.wrap`) goes around this wrapper, as around
            ``VRGraspCritic-v0``.

    Raises:
        TypeError: If ``env`` is not VRGrasp-v0's.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        _require_vrgrasp(env, "DeferredCriticReward")

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset the wrapped env; its info carries a copy of the observation to score on."""
        obs, info = self.env.reset(seed=seed, options=options)
        info[DEFERRED_OBSERVATION] = _copy(obs)
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        """End the episode without physics; the reward is NaN, the pose to score is in info.

        Raises:
            RuntimeError: If no episode is running (as VRGrasp-v0's `step`).
            ValueError: For an invalid action; the episode then goes on.
        """
        position, quaternion = self.env.unwrapped.action_to_pose(action)  # may refuse it
        obs, info = self.env.unwrapped.end_episode()
        info.update(position=position, quaternion=quaternion)
        info[DEFERRED_POSE] = np.concatenate([position, quaternion])
        return obs, float("nan"), True, False, info


def make_critic_env(
    critic: Scorer | str | os.PathLike = REWARD_CRITIC,
    mode: str = "critic",
    device: str = "cpu",
    **env_kwargs: Any,
) -> CriticReward:
    """Build VRGrasp-v0 wrapped in `CriticReward` (the entry point of ``VRGraspCritic-v0``).

    Args:
        critic: A scorer object, or a shipped critic's name (`critic.SHIPPED`) or a checkpoint
            path, loaded with `critic.load`. Defaults to `REWARD_CRITIC` (``"geometry-aware"``,
            the critic the recorded critic-reward figures used), not `critic.RECOMMENDED`.
        mode: ``"critic"`` or ``"both"``.
        device: Where a loaded critic runs (ignored for an object).
        **env_kwargs: Passed to ``gym.make("VRGrasp-v0", ...)`` (``render_mode``, ``split``,
            ``camera``, ...).

    Returns:
        The wrapped env.
    """
    if isinstance(critic, (str, os.PathLike)):
        import critic as critic_package  # torch is imported only here

        scorer: Scorer = critic_package.load(critic, device=device)
    elif isinstance(critic, Mapping):
        raise TypeError("critic must be a scorer object, a critic name or a path, not a dict")
    else:
        scorer = critic
    import grasp_env  # noqa: F401 - registers VRGrasp-v0

    return CriticReward(gym.make("VRGrasp-v0", **env_kwargs), scorer, mode=mode)


if "VRGraspCritic-v0" not in registry:
    register(id="VRGraspCritic-v0", entry_point="agents.wrappers:make_critic_env")
