"""Argument checks room: the one way user input is checked for whole numbers (numpy only).

Configs and functions across the package validate their integer arguments here, so every
message reads the same way and a ``bool`` (which Python counts as an int) is refused
everywhere alike; flat config dataclasses are rebuilt from JSON objects here too, and names
that become files inside a folder (a scene part, a manifest's shard) are checked to stay in it
(`plain_name`).
"""

from __future__ import annotations

import dataclasses
import numbers
import pathlib
from collections.abc import Mapping
from typing import Any, TypeVar

__all__ = ["config_from_mapping", "is_plain_name", "plain_name", "positive_int"]

T = TypeVar("T")


def positive_int(name: str, value: object, minimum: int = 1, maximum: int | None = None) -> int:
    """Check that `value` is an integer of at least `minimum` (not a bool), and at most `maximum`.

    Args:
        name: What the value is, for the message (``"CEMConfig.iterations"``).
        value: The value to check; Python and NumPy integers are accepted.
        minimum: The smallest value allowed. Defaults to 1.
        maximum: The largest value allowed, or None for no bound. Defaults to None.

    Returns:
        int: The value as a Python int.

    Raises:
        ValueError: Naming `name`, if `value` is not an integer or lies outside the bounds.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum:_}]"
        raise ValueError(f"{name} must be an int {bound}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be an int in [{minimum}, {maximum:_}], got {value!r}")
    return int(value)


def config_from_mapping(cls: type[T], data: Any) -> T:
    """Rebuild a flat config dataclass from a JSON object; fields left out take their defaults.

    Args:
        cls: The dataclass (its ``__post_init__`` validates the values).
        data: Field names to values.

    Returns:
        The config.

    Raises:
        ValueError: If `data` is not a mapping or names an unknown field (listing the known
            ones), or a value is invalid.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a {cls.__name__} must be a JSON object, got {type(data).__name__}")
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} key(s) {unknown}; known: {known}")
    return cls(**data)


def is_plain_name(name: object) -> bool:
    r"""Whether `name` is a plain file name: it names a file inside a folder, never outside it.

    A plain name is a non-empty string without ``/``, ``\`` or NUL, is not ``.`` or ``..``,
    and is neither absolute nor a Windows drive (``C:x``).
    """
    return (
        isinstance(name, str)
        and bool(name)
        and name not in (".", "..")
        and not any(c in name for c in ("/", "\\", "\0"))
        and not pathlib.PurePosixPath(name).is_absolute()
        and not pathlib.PureWindowsPath(name).drive
    )


def plain_name(what: str, name: object) -> str:
    """Check that `name` is a plain file name (`is_plain_name`).

    Args:
        what: What the name is, for the message (``"add_scene_part's name"``).
        name: The name to check.

    Returns:
        str: The name.

    Raises:
        ValueError: Naming `what`, if `name` is not a plain file name.
    """
    if not is_plain_name(name):
        raise ValueError(
            f"{what} must be a plain file name (no '/' or '\\\\', not '.' or '..', not "
            f"absolute), got {name!r}"
        )
    return name
