"""The clutter round's bookkeeping: object pools, outcomes and the running counts (pure Python).

Shared by `VRGraspClutter-v0` (`grasp_env.envs.clutter_v0`) and the clutter benchmark: what a
round counts is defined once, here.

- GSR, the grasp success rate, is successes / attempts.
- DR, the declutter rate, is cleared / placed: objects carried out of the workspace by a held
  grasp (a `"multiple"` pick clears all it carried) over the objects the round started with.
  Objects pushed out of the workspace are not cleared.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from grasp_env.objects import EVAL_ONLY_OBJECTS, OBJECT_SPLITS, TRAINING_SPLITS, list_objects
from grasp_env.outcomes import OUTCOMES

__all__ = [
    "CLUTTER_OUTCOMES",
    "CLUTTER_SPLITS",
    "MAX_OBJECTS",
    "RoundTally",
    "clutter_pool",
    "ratio",
]

MAX_OBJECTS = 10
CLUTTER_OUTCOMES: tuple[str, ...] = (*OUTCOMES, "multiple")
"""A clutter attempt's outcomes: the trial's (`grasp_env.OUTCOMES`) and ``"multiple"``, a held
grasp that carried two or more objects out together (a double pick; not a success)."""
CLUTTER_SPLITS: tuple[str, ...] = (*OBJECT_SPLITS, "kuka-test", "families-test", "training")
"""The object pools a round draws from: the tableware's ``"train"`` and ``"test"`` (novel)
objects, ``"diverse-train"`` / ``"diverse-test"`` (procedural families and Kuka's
random_urdfs), ``"eval-only"`` (pybullet_data's duck, teddy and mug), ``"kuka-test"``:
Kuka's test objects alone (random_urdfs whose number ends in 0), ``"families-test"``: the
procedural families' test objects alone (``"diverse-test"`` without Kuka's), and
``"training"``: every object that may be trained on (``"train"`` and ``"diverse-train"``)."""


def ratio(part: int, whole: int) -> float:
    """``part / whole``, or 0 with nothing to divide by (GSR, DR)."""
    return part / whole if whole else 0.0


def clutter_pool(split: str | Sequence[str]) -> list[str]:
    """The object names a round draws from.

    Args:
        split: One of `CLUTTER_SPLITS`, or a non-empty list of object names (built-in or
            registered; they are resolved when a round uses them).

    Returns:
        The names, in a fixed order.

    Raises:
        ValueError: An unknown split, or an empty or malformed list.
    """
    if isinstance(split, str):
        if split == "training":
            return [n for name in TRAINING_SPLITS for n in list_objects(name)]
        if split in ("kuka-test", "families-test"):
            kuka = split == "kuka-test"
            return [n for n in list_objects("diverse-test") if n.startswith("kuka_") == kuka]
        if split not in OBJECT_SPLITS:
            raise ValueError(
                f"split must be one of {list(CLUTTER_SPLITS)} or a list of object names, "
                f"got {split!r}"
            )
        if split == "eval-only":
            return list(EVAL_ONLY_OBJECTS)
        return list_objects(split)
    if not isinstance(split, Sequence) or not split or not all(isinstance(n, str) for n in split):
        raise ValueError(
            f"split must be one of {list(CLUTTER_SPLITS)} or a non-empty list of object names, "
            f"got {split!r}"
        )
    return list(split)


@dataclass(frozen=True)
class RoundTally:
    """What a round has counted so far.

    Attributes:
        placed: Objects in the scene when the round started.
        attempts: Grasp attempts (steps).
        successes: Attempts that carried exactly one object out.
        cleared: Objects carried out by held grasps.
        failures_in_a_row: Attempts since the last success.
    """

    placed: int
    attempts: int = 0
    successes: int = 0
    cleared: int = 0
    failures_in_a_row: int = 0

    def after(self, outcome: str, carried: int) -> RoundTally:
        """The tally after one attempt with `outcome` that carried `carried` objects out."""
        if outcome not in CLUTTER_OUTCOMES:
            raise ValueError(f"outcome must be one of {CLUTTER_OUTCOMES}, got {outcome!r}")
        success = outcome == "success"
        return replace(
            self,
            attempts=self.attempts + 1,
            successes=self.successes + int(success),
            cleared=self.cleared + int(carried),
            failures_in_a_row=0 if success else self.failures_in_a_row + 1,
        )

    @property
    def gsr(self) -> float:
        """Successes / attempts (0 before the first attempt)."""
        return ratio(self.successes, self.attempts)

    @property
    def dr(self) -> float:
        """Cleared / placed (0 for an empty scene)."""
        return ratio(self.cleared, self.placed)

    def as_info(self) -> dict[str, float | int]:
        """The counts and rates as env info entries."""
        return {
            "placed": self.placed,
            "attempts": self.attempts,
            "successes": self.successes,
            "cleared": self.cleared,
            "failures_in_a_row": self.failures_in_a_row,
            "gsr": self.gsr,
            "dr": self.dr,
        }
