"""The critic's file room: torch files that load without running code, and configs as JSON.

Checkpoints, shipped weights and packed scene caches are ``torch.save`` dicts of tensors,
numbers, strings, lists and dicts only, and every one is read with
``torch.load(..., weights_only=True)``: a file crafted by anyone cannot run code when it is
loaded (a pickle that calls a function is refused as unreadable). Configs travel inside them
as plain dicts (`config_to_dict`) and are rebuilt field by field (`config_from_dict`), so a
file of another configuration is refused, not half-loaded.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import typing
from collections.abc import Mapping

import torch
from torch.torch_version import TorchVersion

from grasp_env.files import atomic_path

__all__ = ["config_from_dict", "config_to_dict", "read_torch_dict", "save_torch_atomic"]

# Files written before this module recorded `torch.__version__` as a TorchVersion, a `str`
# subclass with no behaviour of its own; allowing it lets those files load as they are.
_SAFE_GLOBALS = [TorchVersion]


def read_torch_dict(path: str | os.PathLike, what: str) -> dict:
    """Load a dict saved with `torch.save` (checkpoints, weights, caches), CPU tensors.

    Nothing in the file is executed: it is read with ``weights_only=True``.

    Args:
        path: The file.
        what: What it should be, for the messages ("checkpoint", "critic weights").

    Raises:
        FileNotFoundError: if it does not exist.
        ValueError: naming the file, if it cannot be read, would run code, or holds no dict.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no {what} at {path}")
    try:
        with torch.serialization.safe_globals(_SAFE_GLOBALS):
            data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch raises many types for a damaged file
        raise ValueError(
            f"{what} {path} is corrupt, unreadable or holds more than tensors, numbers and "
            f"strings (it is not loaded, so nothing in it ran): {err}"
        ) from err
    if not isinstance(data, dict):
        raise ValueError(f"{what} {path} holds a {type(data).__name__}, not a dict")
    return data


def save_torch_atomic(data: dict, path: str | os.PathLike) -> None:
    """`torch.save` a dict so a reader never sees half of it (`grasp_env.files.atomic_path`)."""
    with atomic_path(path) as tmp:
        torch.save(data, tmp)


def config_to_dict(config: object) -> dict:
    """A (nested) frozen config dataclass as a JSON-ready dict (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def config_from_dict(cls: type, data: Mapping, defaults: Mapping[str, object] | None = None):
    """Rebuild a (nested) frozen config dataclass from `config_to_dict`'s output.

    Args:
        cls: The dataclass.
        data: Its fields; nested dataclass fields as dicts, tuples as lists.
        defaults: Fields that may be missing from `data` and what they were before they
            existed (files written by earlier versions), e.g. ``{"gripper": GripperConfig()}``.

    Raises:
        ValueError: naming the fields, if some are unknown or missing.
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    missing = names - set(data) - set(defaults or {})
    if missing or set(data) - names:
        raise ValueError(
            f"{cls.__name__} fields differ: expected {sorted(names)}, got {sorted(data)}"
        )
    kwargs: dict[str, object] = {}
    for name in names:
        if name not in data:
            kwargs[name] = (defaults or {})[name]
            continue
        value, hint = data[name], hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = config_from_dict(hint, value)
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)
