"""Work units: the dataset cut into independent, individually reproducible pieces (pure Python).

One unit is one (object, style) pair; unit ids number the pairs in canonical order (objects
sorted by name, then the preset's styles in order). Its object is a tableware object (split
``"train"`` or ``"test"``) or a diverse one (``"diverse-train"``, ``"diverse-test"`` or
``"eval-only"``, `grasp_env.objects.OBJECT_SPLITS`); units of the `EVALUATION_SPLITS` get the
balanced evaluation labels, the others the training labels. A unit's randomness comes only from the
master seed and its id (`unit_rng`), and each scene it tries from (master seed, unit id, scene
attempt) (`scene_rng`), so any unit, or any scene of it, can be regenerated alone, on any
machine, in any order, and a resumed run equals an uninterrupted one.

A clutter preset (`DatasetPreset.clutter`) has units of another kind: unit ``k`` is
``scenes_per_unit`` scenes of one scene type (`ClutterSpec.scene_of`), its object and category
`CLUTTER_OBJECT`, split ``"train"`` (its scenes hold training objects only) and style the scene
type, so its shard is ``unit_{k:05d}_clutter_{scene}.h5``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_env.dataset.presets import DatasetPreset

__all__ = [
    "CLUTTER_OBJECT",
    "EVALUATION_SPLITS",
    "clutter_objects",
    "WorkUnit",
    "expected_grasps",
    "object_info",
    "plan_units",
    "scene_rng",
    "shard_name",
    "split_selection",
    "unit_objects",
    "unit_pool",
    "unit_rng",
    "views_rng",
]

EVALUATION_SPLITS: tuple[str, ...] = ("test", "diverse-test", "eval-only")
"""Object splits whose units hold evaluation data (the balanced 100-grasp sets), never training
data: the tableware's novel objects, the diverse test objects, the evaluation-only objects."""
CLUTTER_OBJECT = "clutter"
"""The object and category name of a clutter unit (its objects are drawn per scene)."""


@dataclass(frozen=True)
class WorkUnit:
    """One (object, style) pair.

    Attributes:
        unit_id: Index in canonical order.
        object: Object name, e.g. ``"mug_03"``, ``"box_007"``, ``"kuka_001"``.
        category: Its category (a tableware one, a diverse family or ``"kuka"``).
        split: The object's split (`grasp_env.objects.split_of`); units of the
            `EVALUATION_SPLITS` get the balanced 100-grasp evaluation set.
        style: Demonstrator style.
    """

    unit_id: int
    object: str
    category: str
    split: str
    style: str

    @property
    def is_test(self) -> bool:
        """Whether this is an evaluation unit (its object's split is an `EVALUATION_SPLITS`)."""
        return self.split in EVALUATION_SPLITS


def object_info(name: str) -> tuple[str, str]:
    """(category, split) of a tableware or diverse object name.

    Raises:
        ValueError: if the name is neither (registered objects have no split).
    """
    from grasp_env.objects.diverse import diverse_category, diverse_split, is_diverse
    from grasp_env.objects.recipes import parse_name
    from grasp_env.objects.split import split_of

    if is_diverse(name):
        return diverse_category(name), diverse_split(name)
    try:
        category = parse_name(name)[0]
    except ValueError:
        raise ValueError(
            "dataset objects must be built-in objects like 'mug_03', 'box_007' or 'kuka_001', "
            f"got {name!r}"
        ) from None
    return category, split_of(name)


def split_selection(split: str) -> frozenset[str]:
    """The unit splits a reader's split filter selects.

    ``"train"`` selects every training unit (`grasp_env.objects.TRAINING_SPLITS`: the
    tableware's training objects and ``"diverse-train"``), so the critic trains on a diverse
    dataset as it does on the tableware's; any other split selects itself only (``"test"``
    stays the 21 novel tableware objects of Tables I/II).

    Raises:
        ValueError: for a name that is not an object split.
    """
    from grasp_env.objects.diverse import OBJECT_SPLITS, TRAINING_SPLITS

    if split not in OBJECT_SPLITS:
        raise ValueError(f"split must be one of {OBJECT_SPLITS}, got {split!r}")
    return frozenset(TRAINING_SPLITS) if split == "train" else frozenset({split})


def plan_units(preset: DatasetPreset) -> list[WorkUnit]:
    """All work units of a preset, in canonical order (objects sorted by name x styles).

    Raises:
        ValueError: if an object is not a tableware or diverse one; for a clutter preset, also
            if an object is not a training object.
    """
    if preset.clutter is not None:
        clutter_objects(preset)  # its pool: training objects only
        spec = preset.clutter
        return [
            WorkUnit(k, CLUTTER_OBJECT, CLUTTER_OBJECT, "train", spec.scene_of(k))
            for k in range(spec.units)
        ]
    if preset.objects:
        names = sorted(preset.objects)
    else:
        from grasp_env.objects.recipes import builtin_names

        names = sorted(builtin_names())
    units = []
    for name in names:
        category, split = object_info(name)
        for style in preset.styles:
            units.append(WorkUnit(len(units), name, category, split, style))
    return units


def clutter_objects(preset: DatasetPreset) -> list[str]:
    """A clutter preset's whole pool, sorted: its `objects`, or every training object.

    Every training object is the tableware's ``"train"`` split and ``"diverse-train"``
    (`grasp_env.objects.TRAINING_SPLITS`); clutter training scenes never hold a test object.

    Raises:
        ValueError: for a pool object that is not a training object.
    """
    from grasp_env.objects import TRAINING_SPLITS, list_objects

    if not preset.objects:
        return sorted(n for split in TRAINING_SPLITS for n in list_objects(split=split))
    wrong = [n for n in preset.objects if object_info(n)[1] not in TRAINING_SPLITS]
    if wrong:
        raise ValueError(
            f"a clutter preset's objects must be training objects (splits {TRAINING_SPLITS}): "
            f"{wrong} are not (clutter training scenes never hold a test object)"
        )
    return sorted(preset.objects)


def unit_pool(preset: DatasetPreset, unit: WorkUnit) -> list[str]:
    """The objects a clutter unit's scenes draw from, sorted.

    ``ClutterSpec.objects_per_unit`` of the pool (`clutter_objects`; all of it for 0 or a
    number as large): unit ``k`` takes places ``k * m ... k * m + m - 1`` (modulo the pool's
    size) of the pool in an order drawn from the master seed alone, so the units cover the
    pool evenly and each unit's objects meet again in its scenes (their candidates are
    computed once per unit).
    """
    pool = clutter_objects(preset)
    m = preset.clutter.objects_per_unit
    if m == 0 or m >= len(pool):
        return pool
    seq = np.random.SeedSequence([int(preset.master_seed)], spawn_key=(3,))
    order = np.random.default_rng(seq).permutation(len(pool))
    places = (unit.unit_id * m + np.arange(m)) % len(pool)
    return sorted(pool[i] for i in order[places])


def unit_objects(preset: DatasetPreset, units: list[WorkUnit]) -> list[str]:
    """The objects the units load, sorted (a clutter unit's: its `unit_pool`)."""
    if preset.clutter is None:
        return sorted({u.object for u in units})
    return sorted({name for u in units for name in unit_pool(preset, u)})


def unit_rng(master_seed: int, unit_id: int) -> np.random.Generator:
    """The unit's own generator: ``default_rng(SeedSequence([master_seed, unit_id]))``."""
    return np.random.default_rng(np.random.SeedSequence([int(master_seed), int(unit_id)]))


def scene_rng(master_seed: int, unit_id: int, attempt: int) -> np.random.Generator:
    """The generator of a unit's scene attempt ``attempt`` (0, 1, ...)."""
    seq = np.random.SeedSequence([int(master_seed), int(unit_id), 1 + int(attempt)])
    return np.random.default_rng(seq)


def views_rng(views_seed: int, unit_id: int, scene: int) -> np.random.Generator:
    """The generator of the views a reshoot renders of a unit's scene ``scene`` (0, 1, ...).

    Its own stream (spawn key 1): it never repeats a `unit_rng` or `scene_rng` stream.
    """
    seq = np.random.SeedSequence([int(views_seed), int(unit_id), int(scene)], spawn_key=(1,))
    return np.random.default_rng(seq)


def shard_name(unit: WorkUnit) -> str:
    """File name of the unit's shard, ``unit_{id:05d}_{object}_{style}.h5``."""
    return f"unit_{unit.unit_id:05d}_{unit.object}_{unit.style}.h5"


def expected_grasps(preset: DatasetPreset, unit: WorkUnit) -> int:
    """Grasps the unit holds when every demonstration is found (and every object fits)."""
    if preset.clutter is not None:
        spec = preset.clutter
        return spec.scenes_per_unit * spec.num_objects * (preset.grasps_per_demo + 1)
    if unit.is_test:
        return preset.test_demos_per_unit * preset.test_grasps_per_demo
    return preset.demos_per_unit * (preset.grasps_per_demo + 1)
