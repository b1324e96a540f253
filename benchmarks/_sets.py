"""The object sets the planning benchmarks and studies draw their episodes from."""

from __future__ import annotations

SETS: tuple[str, ...] = ("novel", "kuka-test", "extra", "validation", "diverse-validation")
"""The set names: `agents.evaluation.EVALUATION_SETS`' test sets and the critics' validation
objects (``validation``: the 7 tableware ones, `grasp_env.objects.VALIDATION_OBJECTS`;
``diverse-validation``: the 67 diverse-train ones, `grasp_env.objects.DIVERSE_VALIDATION_OBJECTS`),
held out of training, of the grasp prior and of mining."""


def set_objects(name: str) -> str | list[str]:
    """What `agents.evaluation.episode_set` draws the set ``name`` from.

    Args:
        name (str): one of `SETS` (or any `agents.evaluation.EVALUATION_SETS` name).

    Returns:
        str | list[str]: the validation sets' object names, or what
        `agents.evaluation.evaluation_objects` names for a test set (a split name or a list).

    Raises:
        ValueError: for a name that is neither a validation set nor an evaluation set.
    """
    from agents.evaluation import evaluation_objects
    from grasp_env.objects import DIVERSE_VALIDATION_OBJECTS, VALIDATION_OBJECTS

    if name == "validation":
        return list(VALIDATION_OBJECTS)
    if name == "diverse-validation":
        return list(DIVERSE_VALIDATION_OBJECTS)
    return evaluation_objects(name)
