"""Objects beyond the tableware: their names, categories and splits.

This room is pure data and rules; it never touches pybullet or the file system.

- The procedural families (`grasp_env.objects.families`): ``"box_007"`` ... ``"blobunion_039"``,
  about 80/20 ``"diverse-train"`` / ``"diverse-test"`` by a seeded, size-stratified draw.
- KukaDiverseObjectEnv's objects, pybullet_data's ``random_urdfs/NNN/NNN.urdf``:
  ``"kuka_000"`` ... ``"kuka_999"``, category ``"kuka"``. Kuka's own split: numbers not
  ending in 0 are ``"diverse-train"``, numbers ending in 0 ``"diverse-test"``. Number 168 is
  left out (`KUKA_BROKEN`): every vertex of its OBJ is NaN.
- Evaluation only, never in a training split: pybullet_data's duck, teddy and mug
  (`EVAL_ONLY_OBJECTS`, split ``"eval-only"``, category ``"pybullet-extra"``). Objects from
  any other package belong here too; user files stay ``"custom"`` (`register_object`).

The 101 tableware objects keep their ``"train"`` / ``"test"`` split and `CATEGORIES`.
"""

from __future__ import annotations

from grasp_env.objects.families import (
    DIVERSE_FAMILIES,
    family_names,
    family_split,
    parse_family_name,
)
from grasp_env.objects.recipes import CATEGORIES

__all__ = [
    "ALL_CATEGORIES",
    "DIVERSE_CATEGORIES",
    "DIVERSE_SPLITS",
    "EVAL_ONLY_CATEGORY",
    "EVAL_ONLY_OBJECTS",
    "EVAL_ONLY_SOURCES",
    "KUKA_BROKEN",
    "KUKA_CATEGORY",
    "KUKA_COUNT",
    "OBJECT_SPLITS",
    "TRAINING_SPLITS",
    "category_index",
    "diverse_category",
    "diverse_names",
    "diverse_split",
    "is_diverse",
    "kuka_number",
    "kuka_split",
]

KUKA_CATEGORY = "kuka"
KUKA_COUNT = 1000
KUKA_BROKEN: frozenset[int] = frozenset({168})
"""random_urdfs numbers that cannot be simulated (pybullet 3.2.7's 168.obj: 35 NaN vertices)."""
EVAL_ONLY_CATEGORY = "pybullet-extra"
EVAL_ONLY_SOURCES: dict[str, str] = {
    "pybullet_duck": "duck_vhacd.urdf",
    "pybullet_teddy": "teddy_vhacd.urdf",
    "pybullet_mug": "objects/mug.urdf",
}
"""Evaluation-only objects and their URDF inside pybullet_data."""
EVAL_ONLY_OBJECTS: tuple[str, ...] = tuple(EVAL_ONLY_SOURCES)
DIVERSE_CATEGORIES: tuple[str, ...] = (*DIVERSE_FAMILIES, KUKA_CATEGORY)
"""Categories of the diverse training and test objects (beside the tableware's `CATEGORIES`)."""
ALL_CATEGORIES: tuple[str, ...] = (*CATEGORIES, *DIVERSE_CATEGORIES, "custom")
"""Every category a dataset's or a scene's object can have: the tableware's first (Tables I/II
index them), the diverse families and Kuka's objects, and ``"custom"`` for anything else
(registered objects, the evaluation-only ones)."""
DIVERSE_SPLITS: tuple[str, ...] = ("diverse-train", "diverse-test", "eval-only")
OBJECT_SPLITS: tuple[str, ...] = ("train", "test", *DIVERSE_SPLITS)
"""Every split `list_objects` accepts (None lists the 101 and registered objects)."""
TRAINING_SPLITS: tuple[str, ...] = ("train", "diverse-train")
"""The splits whose objects may be trained or mined on; no other split's objects may."""


def category_index(category: str) -> int:
    """The index of a category in `ALL_CATEGORIES` (an unknown one counts as ``"custom"``)."""
    return ALL_CATEGORIES.index(category if category in ALL_CATEGORIES else "custom")


def kuka_number(name: str) -> int:
    """The random_urdfs number of a Kuka object name, ``"kuka_042"`` -> 42.

    Raises:
        ValueError: if ``name`` is not ``kuka_000`` ... ``kuka_999``, or is a broken one.
    """
    prefix, _, number = name.rpartition("_")
    if prefix == KUKA_CATEGORY and number.isdigit() and len(number) == 3:
        if int(number) in KUKA_BROKEN:
            raise ValueError(f"{name!r} is left out: pybullet_data's mesh of it is broken")
        return int(number)
    raise ValueError(f"not a Kuka object name: {name!r} (expected 'kuka_000' .. 'kuka_999')")


def kuka_split(number: int) -> str:
    """KukaDiverseObjectEnv's split of random_urdfs: numbers ending in 0 are test only."""
    if not 0 <= number < KUKA_COUNT:
        raise ValueError(f"random_urdfs numbers are 0-{KUKA_COUNT - 1}, got {number}")
    return "diverse-test" if number % 10 == 0 else "diverse-train"


def is_diverse(name: str) -> bool:
    """Whether ``name`` is a family, Kuka or evaluation-only object."""
    try:
        diverse_split(name)
    except ValueError:
        return False
    return True


def diverse_split(name: str) -> str:
    """Split of a family, Kuka or evaluation-only object.

    Raises:
        ValueError: for any other name.
    """
    if name in EVAL_ONLY_SOURCES:
        return "eval-only"
    if name.startswith(KUKA_CATEGORY + "_"):
        return kuka_split(kuka_number(name))
    try:
        return family_split(name)
    except ValueError:
        raise ValueError(
            f"not a diverse object name: {name!r} (expected e.g. 'box_007', 'kuka_001' "
            f"or one of {EVAL_ONLY_OBJECTS})"
        ) from None


def diverse_category(name: str) -> str:
    """Category of a family (the family), Kuka (``"kuka"``) or evaluation-only object.

    Raises:
        ValueError: for any other name.
    """
    diverse_split(name)
    if name in EVAL_ONLY_SOURCES:
        return EVAL_ONLY_CATEGORY
    if name.startswith(KUKA_CATEGORY + "_"):
        return KUKA_CATEGORY
    return parse_family_name(name)[0]


def diverse_names(split: str | None = None, category: str | None = None) -> list[str]:
    """Names of the diverse objects, families first (``DIVERSE_FAMILIES`` order), then Kuka's.

    Args:
        split: None (every diverse split, eval-only included), or one of `DIVERSE_SPLITS`.
        category: None, one of `DIVERSE_CATEGORIES` or `EVAL_ONLY_CATEGORY`.

    Returns:
        The names.

    Raises:
        ValueError: for an unknown split or category.
    """
    if split is not None and split not in DIVERSE_SPLITS:
        raise ValueError(f"split must be None or one of {DIVERSE_SPLITS}, got {split!r}")
    allowed = (*DIVERSE_CATEGORIES, EVAL_ONLY_CATEGORY)
    if category is not None and category not in allowed:
        raise ValueError(f"category must be None or one of {allowed}, got {category!r}")
    names: list[str] = []
    if category in (None, *DIVERSE_FAMILIES):
        names += family_names(category)
    if category in (None, KUKA_CATEGORY):
        names += [f"{KUKA_CATEGORY}_{i:03d}" for i in range(KUKA_COUNT) if i not in KUKA_BROKEN]
    if category in (None, EVAL_ONLY_CATEGORY):
        names += list(EVAL_ONLY_OBJECTS)
    return [n for n in names if split is None or diverse_split(n) == split]
