"""The novel-object split: which built-in objects are held out for testing, and for validation.

The diverse objects' splits (``"diverse-train"``, ``"diverse-test"``, ``"eval-only"``) are
ruled in :mod:`grasp_env.objects.diverse`; `split_of` answers for them too.

This room is pure data. The 21 test objects (3 per category) were drawn once with
``numpy.random.default_rng(SeedSequence([101, 2018, 7]))``: for each category in
:data:`~grasp_env.objects.recipes.CATEGORIES` order, the first three indices of
``rng.permutation(count)``, sorted. They are written out so the split never
changes silently. The seven validation objects are training objects the critic's
training holds out to choose its checkpoint (`VALIDATION_OBJECTS`).
"""

from __future__ import annotations

from grasp_env.objects.diverse import diverse_split, is_diverse
from grasp_env.objects.recipes import parse_name

TEST_OBJECTS: frozenset[str] = frozenset(
    (
        "bottle_06", "bottle_10", "bottle_11",
        "bowl_06", "bowl_08", "bowl_09",
        "cup_00", "cup_02", "cup_08",
        "plate_00", "plate_02", "plate_06",
        "mug_01", "mug_04", "mug_13",
        "sugarbowl_02", "sugarbowl_06", "sugarbowl_10",
        "teapot_10", "teapot_12", "teapot_13",
    )
)  # fmt: skip

VALIDATION_OBJECTS: tuple[str, ...] = (
    "bottle_00",
    "bowl_00",
    "cup_01",
    "plate_01",
    "mug_00",
    "sugarbowl_00",
    "teapot_00",
)
"""Training objects the critic's stage 2 holds out to choose its checkpoint (the first training
object of each category); the novel objects are never looked at during training."""


def split_of(name: str) -> str:
    """Split of a built-in or diverse object.

    Args:
        name: built-in object name, e.g. ``"mug_03"``, or a diverse one (``"box_007"``,
            ``"kuka_010"``, ``"pybullet_duck"``).

    Returns:
        ``"test"`` for the 21 novel objects, ``"train"`` for the other 80 tableware objects;
        ``"diverse-train"``, ``"diverse-test"`` or ``"eval-only"`` for a diverse object.

    Raises:
        ValueError: if ``name`` is neither.
    """
    if is_diverse(name):
        return diverse_split(name)
    parse_name(name)
    return "test" if name in TEST_OBJECTS else "train"
