"""RL replay room: `OneStepReplayBuffer`, a buffer without next observations (numpy, SB3).

Off-policy algorithms get it through their settings (``replay_buffer_class``, see
`agents.rl.algorithms`); it touches nothing else.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

__all__ = ["OneStepReplayBuffer"]


class OneStepReplayBuffer(DictReplayBuffer):
    """A replay buffer for learners that never read the next observation: each stored once.

    Every VRGrasp-v0 transition ends its episode, so SB3's TD target ``r + (1 - done) * gamma *
    Q(s', a')`` is ``r`` whatever ``s'`` is, and ``s'`` (the terminal observation) equals ``s``
    anyway. The buffer keeps no next observations and hands the observations back in their
    place, halving memory: about 131 kB per transition at 128 x 128 (rgb 49 152 B, depth
    65 536 B as float32, mask 16 384 B, matrices 128 B), 2.6 GB for 20 000 transitions against
    5.2 GB in SB3's `DictReplayBuffer`.

    A learner whose target is the reward alone (`agents.rl.QTOpt`, gamma 0) reads neither
    ``s'`` nor the episode ends, so for it the buffer may hold transitions of longer episodes
    too (a clutter round's attempts): ``terminal_only=False``.

    Takes SB3's `DictReplayBuffer` arguments, and:

    Args:
        terminal_only: Refuse a transition that does not end its episode (a learner that
            bootstraps from ``s'``, as SAC does, would read a wrong one). Defaults to True.

    Raises:
        ValueError: From `add`, for a transition that does not end its episode while
            ``terminal_only``.
    """

    def __init__(self, *args: Any, terminal_only: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.next_observations = {}  # dropped before any page of them was touched
        self.terminal_only = bool(terminal_only)

    def add(  # noqa: D102 - as DictReplayBuffer.add
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if self.terminal_only and not np.all(done):
            raise ValueError(
                "OneStepReplayBuffer(terminal_only=True) holds one-step episodes only; a "
                "transition did not end its episode (use SB3's DictReplayBuffer for longer "
                "episodes, or terminal_only=False for a learner that never reads s')"
            )
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> DictReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        return samples._replace(next_observations=samples.observations)
