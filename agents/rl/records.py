"""RL records room: a run folder's ``config.json``, written atomically and read as plain JSON.

The record names the run's algorithm, its full effective SB3 settings and the spaces its policy
was built on, so a policy can be rebuilt from it without unpickling anything (`agents.rl`).
`episode_clock` reads the run's Monitor logs. Writes only ``config.json``; no torch, no env.
"""

from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import platform
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from agents.rl.config import RLConfig
from grasp_env.files import write_json_atomic

__all__ = [
    "FORMAT",
    "check_recorded_settings",
    "episode_clock",
    "jsonable",
    "new_record",
    "read_record",
    "space_from_json",
    "space_to_json",
    "versions",
    "write_record",
]

FORMAT = "vrgrasp-rl"


def jsonable(value: Any) -> Any:
    """``value`` with classes and functions as their ``module.qualname`` (for config.json)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, type) or callable(value):
        return f"{value.__module__}.{value.__qualname__}"
    return value


def _bound(values: np.ndarray) -> Any:
    """One number for a uniform bound, else a flat list; infinities as "inf" / "-inf"."""
    flat = [float(v) if math.isfinite(v) else str(float(v)) for v in values.ravel()]
    return flat[0] if len(set(flat)) == 1 else flat


def _unbound(value: Any, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    """`_bound`'s output as an array of ``shape`` and ``dtype``."""
    listed = isinstance(value, list)
    values = np.asarray([float(v) for v in value] if listed else float(value), np.float64)
    return np.broadcast_to(values.reshape(shape) if listed else values, shape).astype(dtype)


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """A Box or a Dict of Boxes as JSON (shape, dtype, bounds).

    Raises:
        ValueError: For any other space.
    """
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {k: space_to_json(s) for k, s in space.spaces.items()}}
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "shape": list(space.shape),
            "dtype": np.dtype(space.dtype).name,
            "low": _bound(space.low),
            "high": _bound(space.high),
        }
    raise ValueError(f"only Box and Dict spaces are recorded, got {space}")


def space_from_json(data: Mapping[str, Any]) -> spaces.Space:
    """Rebuild `space_to_json`'s output.

    Raises:
        ValueError: If ``data`` is not such a record.
    """
    try:
        if data["type"] == "Dict":
            return spaces.Dict({k: space_from_json(s) for k, s in data["spaces"].items()})
        if data["type"] == "Box":
            shape, dtype = tuple(int(n) for n in data["shape"]), np.dtype(data["dtype"])
            low, high = (_unbound(data[k], shape, dtype) for k in ("low", "high"))
            return spaces.Box(low, high, shape, dtype)
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"not a recorded space: {err}") from err
    raise ValueError(f"not a recorded space: type {data.get('type')!r}")


def versions() -> dict[str, str]:
    """The versions of the packages a run depends on."""
    from importlib import metadata

    import gymnasium
    import stable_baselines3
    import torch

    try:
        vrgrasp = metadata.version("vrgrasp")
    except metadata.PackageNotFoundError:
        vrgrasp = "unknown"
    return {
        "vrgrasp": vrgrasp,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def new_record(
    config: RLConfig,
    settings: Mapping[str, Any],
    observation_space: spaces.Space,
    action_space: spaces.Space,
) -> dict[str, Any]:
    """A running run's config.json: the config, the algorithm's effective settings, the spaces.

    Args:
        config: The run.
        settings: The keyword arguments the SB3 class was built with (policy_kwargs included).
        observation_space: The policy's observation space (as SB3 sees it: rgb channel-first).
        action_space: The policy's action space.
    """
    algorithm = config.algorithm
    return {
        "format": FORMAT,
        "status": "running",
        "config": config.to_dict(),
        "algorithm": {
            "name": algorithm.name,
            "class": jsonable(algorithm.cls),
            "kwargs": jsonable(settings),
        },
        "spaces": {
            "observation": space_to_json(observation_space),
            "action": space_to_json(action_space),
        },
    }


def write_record(path: str | os.PathLike, record: Mapping[str, Any]) -> None:
    """Write config.json atomically (a killed run never leaves half a file)."""
    write_json_atomic(path, record)


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    """A run's config.json (plain JSON), checked for its format.

    Raises:
        ValueError: If the file cannot be read or is not a VRGrasp RL run's.
    """
    path = pathlib.Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot read {path}: {err}") from err
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a VRGrasp RL run's config.json (format {FORMAT!r})")
    return data


def check_recorded_settings(
    record: Mapping[str, Any], config: RLConfig, settings: Mapping[str, Any], where: str
) -> None:
    """Refuse a run whose recorded algorithm or settings differ from what ``config`` builds now.

    A record written before algorithms were recorded (no ``"algorithm"``) passes.

    Raises:
        ValueError: Naming the algorithm or the settings that differ.
    """
    recorded = record.get("algorithm")
    if recorded is None:
        return
    if recorded.get("name") != config.algo:
        raise ValueError(
            f"{where} records algorithm {recorded.get('name')!r} but its config says "
            f"{config.algo!r}"
        )
    now = json.loads(json.dumps(jsonable(settings)))
    saved = recorded.get("kwargs", {})
    changed = sorted(k for k in set(now) | set(saved) if now.get(k) != saved.get(k))
    if changed:
        raise ValueError(
            f"{where} was trained with other {config.algo} settings than its config gives today "
            f"(they differ in {changed}); rebuild it with the recorded ones as algo_kwargs"
        )


def episode_clock(run: str | os.PathLike) -> np.ndarray:
    """When a run's episodes ended: seconds since it started, all envs' Monitor logs merged.

    Args:
        run: The run folder (its ``monitor/*.monitor.csv``).

    Returns:
        (N,) float64, sorted: entry ``k`` is when the run had finished ``k + 1`` episodes.
    """
    times: list[float] = []
    for path in sorted((pathlib.Path(run) / "monitor").glob("*.monitor.csv")):
        with path.open() as handle:
            next(handle)  # Monitor's JSON header line
            times += [float(row["t"]) for row in csv.DictReader(handle)]
    return np.sort(np.asarray(times, dtype=np.float64))
