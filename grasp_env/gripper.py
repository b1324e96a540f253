"""Gripper room: the parallel-jaw gripper as data (numpy only, no simulator).

`GripperConfig` says what the gripper is: its opening, its fingers, its palm, masses and
actuation. The simulator (`grasp_env.sim.gripper`) builds its URDF from it; the demonstrators,
the grasp heuristics and the presets read their widths from it; datasets, checkpoints and
weight cards record it (`GripperConfig.to_dict`). Importing this module never imports pybullet.

The gripper frame: origin between the finger pads, +z the approach direction (from
the palm towards the object), +y the closing direction. The pads are the fingers' inner faces:
the URDF has no pad bodies distinct from the fingers, so the pad is `finger_length` long along
z and `finger_width` wide along x.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from grasp_env.validation import config_from_mapping

__all__ = ["GRASP_WIDTH_MARGIN", "LIMITS", "GripperConfig"]

GRASP_WIDTH_MARGIN = 0.015
"""Room left between the widest section aimed for and the full opening, metres.

The pads must clear the object's hulls (about 1 mm of collision margin on each side) and a
pre-grasp pose a few millimetres off. With the default 0.11 m opening this gives the 0.095 m
the demonstrators were built with."""

LIMITS: dict[str, tuple[float, float]] = {
    "max_opening": (0.06, 0.15),
    "finger_length": (0.02, 0.10),
    "finger_width": (0.005, 0.05),
    "finger_thickness": (0.003, 0.03),
    "palm_depth": (0.005, 0.10),
    "palm_width": (0.01, 0.15),
}
"""Allowed [low, high] of each length of `GripperConfig`, metres (inclusive): parallel-jaw
grippers from 6 to 15 cm of opening (a Franka hand's 8 cm, a Robotiq 2F-85's 8.5 cm, a 2F-140's
14 cm) with fingers of everyday proportions."""

_POSITIVE = ("palm_mass", "finger_mass", "grip_force", "pad_friction", "hold_force")
_NON_NEGATIVE = ("pad_spinning_friction",)


@dataclass(frozen=True)
class GripperConfig:
    """Geometry, masses and actuation of the parallel-jaw gripper.

    Every field is a float; lengths in metres must lie in `LIMITS`, the others be finite and
    positive (`pad_spinning_friction` may be 0). Integers are accepted and stored as floats.

    Attributes:
        max_opening: Distance between the pads when fully open, metres, in [0.06, 0.15].
            Defaults to 0.11.
        finger_length: Length of a finger (its pad) along the approach axis z, metres, in
            [0.02, 0.10]. The pads are centred on the gripper origin, so a finger spans z in
            [-L/2, L/2]. Defaults to 0.05.
        finger_width: Width of a finger (its pad) along x, metres, in [0.005, 0.05].
            Defaults to 0.022.
        finger_thickness: Thickness of a finger along the closing axis y, metres, in
            [0.003, 0.03]. Defaults to 0.008.
        palm_depth: Thickness of the palm along z, metres, in [0.005, 0.10]; it sits behind
            the fingers. Defaults to 0.02.
        palm_width: Width of the palm along x, metres, in [0.01, 0.15]. Defaults to 0.03.
        palm_mass: Mass of the palm, kg. Defaults to 0.4.
        finger_mass: Mass of one finger, kg. Defaults to 0.05.
        grip_force: Force limit of each finger's motor while closing and holding, newtons.
            Defaults to 40.
        pad_friction: Lateral friction coefficient of the pads (pybullet multiplies it with
            the object's). Defaults to 1.0.
        pad_spinning_friction: Torsional friction of the pads, >= 0; 0.001-0.002 stops an
            object from pivoting about a single contact point (``docs/physics_notes.md``).
            Defaults to 0.002.
        hold_force: Maximum force of the constraint that carries the free-floating palm,
            newtons. Defaults to 600.
    """

    max_opening: float = 0.11
    finger_length: float = 0.05
    finger_width: float = 0.022
    finger_thickness: float = 0.008
    palm_depth: float = 0.02
    palm_width: float = 0.03
    palm_mass: float = 0.4
    finger_mass: float = 0.05
    grip_force: float = 40.0
    pad_friction: float = 1.0
    pad_spinning_friction: float = 0.002
    hold_force: float = 600.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"GripperConfig.{field.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"GripperConfig.{field.name} must be finite, got {value!r}")
            object.__setattr__(self, field.name, float(value))
        for name, (low, high) in LIMITS.items():
            value = getattr(self, name)
            if not low <= value <= high:
                raise ValueError(
                    f"GripperConfig.{name} must be in [{low}, {high}] metres, got {value!r}"
                )
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"GripperConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0.0:
                raise ValueError(f"GripperConfig.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def stroke(self) -> float:
        """Travel of one finger from fully open to fully closed, metres (half the opening)."""
        return self.max_opening / 2.0

    @property
    def palm_face_z(self) -> float:
        """The z coordinate of the palm's front face in the gripper frame, metres (negative)."""
        return -self.finger_length / 2.0

    @property
    def max_grasp_width(self) -> float:
        """The widest section the demonstrators and the antipodal heuristics aim for, metres.

        The full opening less `GRASP_WIDTH_MARGIN`, rounded to the micrometre so that the
        default gripper gives exactly 0.095.
        """
        return round(self.max_opening - GRASP_WIDTH_MARGIN, 6)

    @property
    def outer_width(self) -> float:
        """Span of the open fingers' outer faces along the closing axis y, metres."""
        return self.max_opening + 2.0 * self.finger_thickness

    def to_dict(self) -> dict[str, float]:
        """The config as a JSON-serialisable dict (every field, floats)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> GripperConfig:
        """Rebuild a config from `to_dict`'s output; fields left out take their defaults.

        Args:
            data: Field names to values (JSON numbers).

        Returns:
            The validated config.

        Raises:
            ValueError: If `data` is not a mapping, names an unknown field, or a value is out of
                range.
        """
        return config_from_mapping(cls, data)
