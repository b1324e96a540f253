"""Work units: the dataset cut into independent, individually reproducible pieces (pure Python).

One unit is one (object, style) pair; unit ids number the pairs in canonical order (objects
sorted by name, then the preset's styles in order). A unit's randomness comes only from the
master seed and its id (`unit_rng`), and each scene it tries from (master seed, unit id, scene
attempt) (`scene_rng`), so any unit, or any scene of it, can be regenerated alone, on any
machine, in any order, and a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_env.dataset.presets import DatasetPreset

__all__ = ["WorkUnit", "plan_units", "unit_rng", "scene_rng", "shard_name", "expected_grasps"]


@dataclass(frozen=True)
class WorkUnit:
    """One (object, style) pair.

    Attributes:
        unit_id: Index in canonical order.
        object: Object name, e.g. ``"mug_03"``.
        category: Its category.
        split: ``"train"`` or ``"test"`` (test units get the balanced 100-grasp evaluation set).
        style: Demonstrator style.
    """

    unit_id: int
    object: str
    category: str
    split: str
    style: str

    @property
    def is_test(self) -> bool:
        """Whether this is a novel-object (evaluation) unit."""
        return self.split == "test"


def _object_info(name: str) -> tuple[str, str]:
    from grasp_env.objects.recipes import parse_name
    from grasp_env.objects.split import split_of

    try:
        category = parse_name(name)[0]
    except ValueError:
        raise ValueError(
            f"dataset objects must be built-in objects like 'mug_03', got {name!r}"
        ) from None
    return category, split_of(name)


def plan_units(preset: DatasetPreset) -> list[WorkUnit]:
    """All work units of a preset, in canonical order (objects sorted by name x styles).

    Raises:
        ValueError: if an object is not a built-in one.
    """
    if preset.objects:
        names = sorted(preset.objects)
    else:
        from grasp_env.objects.recipes import builtin_names

        names = sorted(builtin_names())
    units = []
    for name in names:
        category, split = _object_info(name)
        for style in preset.styles:
            units.append(WorkUnit(len(units), name, category, split, style))
    return units


def unit_rng(master_seed: int, unit_id: int) -> np.random.Generator:
    """The unit's own generator: ``default_rng(SeedSequence([master_seed, unit_id]))``."""
    return np.random.default_rng(np.random.SeedSequence([int(master_seed), int(unit_id)]))


def scene_rng(master_seed: int, unit_id: int, attempt: int) -> np.random.Generator:
    """The generator of a unit's scene attempt ``attempt`` (0, 1, ...)."""
    seq = np.random.SeedSequence([int(master_seed), int(unit_id), 1 + int(attempt)])
    return np.random.default_rng(seq)


def shard_name(unit: WorkUnit) -> str:
    """File name of the unit's shard, ``unit_{id:05d}_{object}_{style}.h5``."""
    return f"unit_{unit.unit_id:05d}_{unit.object}_{unit.style}.h5"


def expected_grasps(preset: DatasetPreset, unit: WorkUnit) -> int:
    """Grasps the unit holds when every demonstration is found."""
    if unit.is_test:
        return preset.test_demos_per_unit * preset.test_grasps_per_demo
    return preset.demos_per_unit * (preset.grasps_per_demo + 1)
