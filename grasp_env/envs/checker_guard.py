"""Keep Gymnasium's passive env checker working after a rejected first `reset`.

`gym.make` wraps every env in `gymnasium.wrappers.PassiveEnvChecker`, which checks the first
`reset` and the first `step`. In Gymnasium 1.4.0 it marks the reset as checked *before* calling
it and keeps the returned observation for its first-step check; when that first reset raises
(a mistyped object name, say), it keeps nothing, every later reset skips the check, and the
first `step` fails inside the checker with "TypeError: cannot unpack non-iterable NoneType
object". `CheckerResetGuard`, applied by `gym.make("VRGrasp-v0")` through the registration's
`additional_wrappers`, undoes that mark when the first reset is rejected, so the next reset is
checked as if it were the first: the checker's checks all still run, none is skipped. A rejected
first `step` (a NaN action) is treated the same way, so the checker still checks the first step
that runs. It changes nothing when the env checker is disabled or when the calls succeed.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.utils import RecordConstructorArgs
from gymnasium.wrappers import PassiveEnvChecker

__all__ = ["CheckerResetGuard"]


def _passive_checker(env: gym.Env) -> PassiveEnvChecker | None:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, PassiveEnvChecker):
            return env
        env = env.env
    return None


class CheckerResetGuard(gym.Wrapper, RecordConstructorArgs):
    """Re-arm the passive env checker's first-reset check when a first reset is rejected.

    Args:
        env: The env as `gym.make` built it (with or without a `PassiveEnvChecker` inside).
    """

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env; if it raises before any reset succeeded, the checker checks the next."""
        checker = _passive_checker(self.env)
        unchecked = checker is not None and not getattr(checker, "checked_reset", True)
        try:
            return self.env.reset(seed=seed, options=options)
        except Exception:
            if unchecked and getattr(checker, "_previous_data", None) is None:
                checker.checked_reset = False
            raise

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step the env; if the first step raises, the checker checks the next one instead."""
        checker = _passive_checker(self.env)
        unchecked = checker is not None and not getattr(checker, "checked_step", True)
        try:
            return self.env.step(action)
        except Exception:
            if unchecked:
                checker.checked_step = False
            raise
