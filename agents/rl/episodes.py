"""RL episodes room: the random policy every action design is measured against (numpy).

A policy acts in its own env (an action design, `grasp_env.envs.designs`, or VRGrasp-v0):
`agents.evaluation.run_episodes` resets that env on each episode (the benchmark's seeds and
options, hence the same scenes) and steps it with the action as it is; the wrapper reports the
world pose it tried.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["RandomPolicy"]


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
