"""The novel-object split: which built-in objects are held out for testing, and for validation.

The diverse objects' splits (``"diverse-train"``, ``"diverse-test"``, ``"eval-only"``) are
ruled in :mod:`grasp_env.objects.diverse`; `split_of` answers for them too.

This room is pure data. The 21 test objects (3 per category) were drawn once with
``numpy.random.default_rng(SeedSequence([101, 2018, 7]))``: for each category in
:data:`~grasp_env.objects.recipes.CATEGORIES` order, the first three indices of
``rng.permutation(count)``, sorted. They are written out so the split never
changes silently. The seven validation objects are training objects the critic's
training holds out to choose its checkpoint (`VALIDATION_OBJECTS`), and beside them 67
diverse-train objects (`DIVERSE_VALIDATION_OBJECTS`).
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

DIVERSE_VALIDATION_OBJECTS: tuple[str, ...] = (
    "box_000", "box_026", "cylinder_000", "cylinder_030", "ellipsoid_000", "ellipsoid_024",
    "superquadric_000", "superquadric_026", "prism_000", "prism_029", "lshape_001", "lshape_024",
    "tshape_000", "tshape_024", "ushape_002", "ushape_023", "ring_000", "ring_025",
    "blob_000", "blob_022", "blobunion_000", "blobunion_029",
    "kuka_001", "kuka_023", "kuka_045", "kuka_067", "kuka_089", "kuka_112", "kuka_134",
    "kuka_156", "kuka_179", "kuka_202", "kuka_224", "kuka_246", "kuka_268", "kuka_291",
    "kuka_313", "kuka_335", "kuka_357", "kuka_379", "kuka_402", "kuka_424", "kuka_446",
    "kuka_468", "kuka_491", "kuka_513", "kuka_535", "kuka_557", "kuka_579", "kuka_602",
    "kuka_624", "kuka_646", "kuka_668", "kuka_691", "kuka_713", "kuka_735", "kuka_757",
    "kuka_779", "kuka_802", "kuka_824", "kuka_846", "kuka_868", "kuka_891", "kuka_913",
    "kuka_935", "kuka_957", "kuka_979",
)  # fmt: skip
"""Diverse-train objects the critic's stage 2 holds out beside `VALIDATION_OBJECTS` (67 of the
1,224, 5.5 %): of each diverse category (`grasp_env.objects.DIVERSE_CATEGORIES`), its
diverse-train objects in name order (`grasp_env.objects.diverse.diverse_names`), every 20th
from the first, ``names[::20]``. Only diverse-train objects: never diverse-test (Kuka's numbers
ending in 0, the families' test draw) nor the evaluation-only ones. Written out so the rule's
result never changes silently; mining leaves them out too (`agents.mining.MiningConfig`)."""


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
