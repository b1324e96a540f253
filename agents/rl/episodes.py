"""RL episodes room: run a policy on the benchmark's episodes by stepping its own env (numpy).

`agents.evaluation.run_episodes` turns an ``act`` action into a pose with VRGrasp-v0's
``action_to_pose`` and steps VRGrasp-v0 with it: right for the full design only. A design's
action (`grasp_env.envs.designs`) means a pose only to its wrapper, and a compact-observation
policy cannot read VRGrasp-v0's observation, so `run_env_episodes` resets the policy's env on
each episode (the same seeds and options as `run_episodes`, hence the same scenes) and steps it
with the action as it is; the wrapper reports the world pose it tried. The results are
`agents.evaluation.EpisodeResult` rows, for `agents.evaluation.summarize`.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np

from agents.evaluation import Episode, EpisodeResult

__all__ = ["RandomPolicy", "run_env_episodes"]


class RandomPolicy:
    """Uniformly random actions in an action space, reseeded per episode.

    Args:
        action_space: The env's action `Box`.
        seed: Seeds the first episode's draw (`reseed` replaces it). Defaults to 0.
    """

    def __init__(self, action_space: gym.spaces.Box, seed: int = 0) -> None:
        if not isinstance(action_space, gym.spaces.Box):
            raise TypeError(f"RandomPolicy needs a Box action space, got {action_space}")
        self.action_space = action_space
        self._rng = np.random.default_rng(seed)

    def reseed(self, seed: int) -> None:
        """Draw the next actions from a generator seeded with ``seed``."""
        self._rng = np.random.default_rng(seed)

    def act(self, observation: Any) -> np.ndarray:
        """A uniform draw in the action box (the observation is not looked at)."""
        space = self.action_space
        return self._rng.uniform(space.low, space.high).astype(space.dtype)


def run_env_episodes(
    env: gym.Env,
    policy: Any,
    episodes: Iterable[Episode],
    progress: bool = True,
    desc: str = "episodes",
) -> list[EpisodeResult]:
    """Run a policy on every episode, stepping the env with its action as it is.

    Args:
        env: The policy's env (`agents.rl.make_env`, ``policy.make_env()``, a design id); its
            reward is the simulated trial's, and its step ``info`` has ``position``,
            ``quaternion`` and ``outcome`` (VRGrasp-v0's, which the designs pass on).
        policy: ``act(observation) -> action`` in ``env``'s action space; reseeded per episode
            if it has ``reseed(seed)``.
        episodes: From `agents.evaluation.episode_set`.
        progress: Show a progress bar with the running success rate.
        desc: The progress bar's label.

    Returns:
        One `EpisodeResult` per episode, in order (``plan_s`` times ``act``; no ``score``).

    Raises:
        TypeError: If ``policy`` has no ``act``.
    """
    if not callable(getattr(policy, "act", None)):
        raise TypeError(f"policy must have act(observation), got {type(policy).__name__}")
    from tqdm import tqdm

    episodes = list(episodes)
    results: list[EpisodeResult] = []
    bar = tqdm(episodes, desc=desc, disable=not progress, leave=False, dynamic_ncols=True)
    for episode in bar:
        obs, info = env.reset(
            seed=episode.seed,
            options={"object": episode.object, "elevation": episode.elevation_deg},
        )
        if callable(getattr(policy, "reseed", None)):
            policy.reseed(episode.seed)
        start = time.perf_counter()
        action = policy.act(obs)
        plan_s = time.perf_counter() - start
        _, reward, _, _, step_info = env.step(action)
        pose = np.concatenate([step_info["position"], step_info["quaternion"]])
        results.append(
            EpisodeResult(
                episode=episode,
                category=str(info.get("category", "custom")),
                success=bool(reward > 0.5),
                outcome=str(step_info["outcome"]),
                plan_s=plan_s,
                score=float("nan"),
                pose=pose.astype(np.float64),
            )
        )
        bar.set_postfix(success=f"{np.mean([r.success for r in results]):.0%}")
    return results
