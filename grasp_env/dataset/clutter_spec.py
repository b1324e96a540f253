"""A clutter preset's scene settings, as data (pure Python, no simulator).

`DatasetPreset.clutter` holds a `ClutterSpec` for a dataset of packed and pile clutter scenes
(`grasp_env.dataset.clutter` generates its units); a preset without one (None, every preset made
before clutter) is a single-object dataset. Like the preset, it only parses and validates.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

from grasp_env.validation import positive_int

__all__ = ["CLUTTER_SCENES", "MAX_CLUTTER_OBJECTS", "ClutterSpec"]

CLUTTER_SCENES: tuple[str, ...] = ("packed", "pile")
"""The scene types (`grasp_env.envs.clutter_scenes.SCENES`, named here so that parsing a preset
imports no simulator; a test keeps the two equal)."""
MAX_CLUTTER_OBJECTS = 10
"""The most objects a scene may ask for (`grasp_env.envs.clutter_rounds.MAX_OBJECTS`)."""


@dataclass(frozen=True)
class ClutterSpec:
    """What a clutter dataset's work units draw.

    Unit ``k`` is ``scenes_per_unit`` scenes of type ``scenes[k % len(scenes)]``, so a preset
    of both types alternates them unit by unit. Each scene is drawn as a `VRGraspClutter-v0`
    round's (`grasp_env.dataset.clutter`): `num_objects` objects of the preset's pool, packed
    (those that do not fit are left out, so a packed scene can hold fewer) or piled.

    Attributes:
        scenes: Scene types the units cycle through, from `CLUTTER_SCENES`.
        units: Work units (one shard each).
        scenes_per_unit: Scenes each unit holds when every scene attempt succeeds; a unit
            tries at most ``scenes_per_unit * DatasetPreset.max_scenes_per_demo`` attempts.
        num_objects: Objects asked for per scene, 1-10 (VGN's evaluation: 5).
        objects_per_unit: How many of the pool one unit's scenes draw from
            (`grasp_env.dataset.units.unit_pool`); 0 for the whole pool. A few per unit let
            each object's demonstration candidates, computed once per unit, serve several
            scenes.
    """

    scenes: tuple[str, ...] = CLUTTER_SCENES
    units: int = 2
    scenes_per_unit: int = 4
    num_objects: int = 5
    objects_per_unit: int = 0

    def __post_init__(self) -> None:
        scenes = (self.scenes,) if isinstance(self.scenes, str) else tuple(self.scenes)
        object.__setattr__(self, "scenes", scenes)
        unknown = [s for s in scenes if s not in CLUTTER_SCENES]
        if not scenes or unknown or len(set(scenes)) < len(scenes):
            raise ValueError(
                f"ClutterSpec.scenes must be distinct names from {CLUTTER_SCENES}, got {scenes}"
            )
        for key in ("units", "scenes_per_unit"):
            object.__setattr__(self, key, positive_int(f"ClutterSpec.{key}", getattr(self, key)))
        count = positive_int(
            "ClutterSpec.num_objects", self.num_objects, maximum=MAX_CLUTTER_OBJECTS
        )
        object.__setattr__(self, "num_objects", count)
        per_unit = positive_int("ClutterSpec.objects_per_unit", self.objects_per_unit, minimum=0)
        object.__setattr__(self, "objects_per_unit", per_unit)

    def scene_of(self, unit_id: int) -> str:
        """The scene type of unit ``unit_id``."""
        return self.scenes[int(unit_id) % len(self.scenes)]

    def to_dict(self) -> dict:
        """The spec as a JSON-serialisable dict."""
        data = asdict(self)
        data["scenes"] = list(self.scenes)
        return data

    @classmethod
    def from_dict(cls, data: Mapping) -> ClutterSpec:
        """Build a spec from a mapping, refusing unknown keys.

        Raises:
            ValueError: For unknown keys or invalid values.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"a clutter spec must be a JSON object, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown clutter key(s) {unknown}; known: {sorted(known)}")
        try:
            return cls(**dict(data))
        except TypeError as err:
            raise ValueError(f"bad clutter spec: {err}") from err
