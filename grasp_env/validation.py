"""Argument checks room: the one way user input is checked for whole numbers (numpy only).

Configs and functions across the package validate their integer arguments here, so every
message reads the same way and a ``bool`` (which Python counts as an int) is refused
everywhere alike.
"""

from __future__ import annotations

import numbers

__all__ = ["positive_int"]


def positive_int(name: str, value: object, minimum: int = 1) -> int:
    """Check that `value` is an integer of at least `minimum` (not a bool).

    Args:
        name: What the value is, for the message (``"CEMConfig.iterations"``).
        value: The value to check; Python and NumPy integers are accepted.
        minimum: The smallest value allowed. Defaults to 1.

    Returns:
        int: The value as a Python int.

    Raises:
        ValueError: Naming `name`, if `value` is not an integer or is below `minimum`.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)
