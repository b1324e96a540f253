"""RL records room: a run folder's ``config.json``, written atomically and read as plain JSON.

The record names the run's algorithm, its full effective SB3 settings and the spaces its policy
was built on, so a policy can be rebuilt from it without unpickling anything (`agents.rl`).
`episode_clock` reads the run's Monitor logs and `trim_monitor_logs` cuts them back to a
checkpoint before a resume. Writes only ``config.json`` and the Monitor logs; no torch, no env.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import pathlib
import platform
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from agents.rl.config import RLConfig
from grasp_env.files import write_bytes_atomic, write_json_atomic

__all__ = [
    "FORMAT",
    "MAX_SPACE_SIZE",
    "check_recorded_settings",
    "episode_clock",
    "jsonable",
    "model_counters",
    "monitor_stem",
    "new_record",
    "read_record",
    "run_checkpoints",
    "run_critic",
    "seconds_at",
    "step_clock",
    "space_from_json",
    "space_to_json",
    "trim_monitor_logs",
    "versions",
    "write_record",
]

FORMAT = "vrgrasp-rl"
MAX_SPACE_SIZE = 1_000_000
"""Most elements of one recorded Box (`space_from_json`): VRGrasp-v0's largest, ``rgb`` at
128 x 128, has 49 152; a 512 x 512 camera's 786 432. A record asking for more is refused
before its bounds are allocated."""
COUNTERS: tuple[str, ...] = ("num_timesteps", "_n_updates", "_episode_num")
"""The training counters read back from a model zip's ``data`` JSON (non-negative ints)."""


def jsonable(value: Any) -> Any:
    """``value`` with classes and functions as their ``module.qualname`` (for config.json)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, type) or callable(value):
        return f"{value.__module__}.{value.__qualname__}"
    return value


def _json_floats(values: Any) -> Any:
    """Nested lists of floats, infinities as "inf" / "-inf" (JSON has no infinity)."""
    if isinstance(values, list):
        return [_json_floats(v) for v in values]
    return float(values) if math.isfinite(values) else str(float(values))


def _bound(values: np.ndarray) -> Any:
    """A Box bound in as few numbers as it takes: one for a uniform bound, else nested lists.

    Axes along which the bound does not change are kept with length 1 (a height map's
    per-channel bounds, (64, 64, 3), are recorded as (1, 1, 3)); `_unbound` broadcasts back.
    """
    reduced = np.asarray(values, dtype=np.float64)
    for axis in range(reduced.ndim):
        first = np.take(reduced, [0], axis=axis)
        if np.array_equal(reduced, np.broadcast_to(first, reduced.shape)):
            reduced = first
    if reduced.size == 1:
        return _json_floats(reduced.item())
    return _json_floats(reduced.tolist())


def _unbound(value: Any, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    """`_bound`'s output as an array of ``shape`` and ``dtype``.

    Also reads the flat lists of every value that records written before December 2026 hold.
    """

    def floats(v: Any) -> Any:
        return [floats(x) for x in v] if isinstance(v, list) else float(v)

    values = np.asarray(floats(value), dtype=np.float64)
    if values.ndim == 1 and values.size == math.prod(shape):
        values = values.reshape(shape)
    return np.broadcast_to(values, shape).astype(dtype)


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
            if any(n < 1 for n in shape) or math.prod(shape) > MAX_SPACE_SIZE:
                raise ValueError(
                    f"a Box of shape {shape} (at most MAX_SPACE_SIZE = {MAX_SPACE_SIZE:_} "
                    "elements, each axis >= 1)"
                )
            if dtype.kind not in "biuf":
                raise ValueError(f"a Box of dtype {dtype} (numbers only)")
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

    A record without its algorithm (``"algorithm"``: name, class, effective settings) is
    refused too: without it nothing says what the weights were trained with.

    Raises:
        ValueError: Naming the algorithm or the settings that differ, or the missing record.
    """
    recorded = record.get("algorithm")
    if not isinstance(recorded, Mapping) or not isinstance(recorded.get("kwargs"), Mapping):
        raise ValueError(
            f"{where} has no algorithm record (its name, class and effective settings, which "
            "agents.rl.train writes): it cannot be checked against what its config builds. "
            "Retrain it, or load its model file alone with load_policy(path, config=RLConfig(...))"
        )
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


def run_critic(config: RLConfig, run_dir: str | os.PathLike) -> RLConfig:
    """``config`` with its critic as a run folder's policy reads it (``features="critic-encoder"``).

    The policy of such a run reads ``config.critic``'s encoder when it is built (`train`,
    `load_policy`): a shipped critic's name stays as it is; any other name is a checkpoint path
    relative to the run folder (an absolute one too) that must lie inside it, so a run's record
    never makes a loader read a file elsewhere. Runs of other features never read the critic
    when loaded and are returned unchanged.

    Args:
        config: The run.
        run_dir: Its folder.

    Returns:
        The config, its ``critic`` a shipped name or an absolute path inside ``run_dir``.

    Raises:
        ValueError: If the critic is neither shipped nor a path inside the run folder.
    """
    if config.features != "critic-encoder":
        return config
    from critic.shipped import SHIPPED as CRITICS  # names and cards only: no torch

    if config.critic in CRITICS:
        return config
    folder = pathlib.Path(run_dir).resolve()
    path = (folder / config.critic).resolve()
    if not path.is_relative_to(folder):
        raise ValueError(
            f"the run in {run_dir} reads critic {config.critic!r}, which is neither a shipped "
            f"critic ({', '.join(CRITICS)}) nor a file inside the run folder: copy the "
            "checkpoint into the run folder and name it relative to the folder"
        )
    return dataclasses.replace(config, critic=str(path))


def model_counters(data: Any) -> dict[str, int]:
    """The `COUNTERS` an SB3 model zip's ``data`` JSON holds as non-negative ints."""
    data = data if isinstance(data, Mapping) else {}
    return {
        k: data[k]
        for k in COUNTERS
        if isinstance(data.get(k), int) and not isinstance(data[k], bool) and data[k] >= 0
    }


def run_checkpoints(run: str | os.PathLike) -> list[tuple[int, pathlib.Path]]:
    """(timesteps, path) of a run's ``checkpoints/model_{steps}_steps.zip``, oldest first."""
    found = []
    for path in (pathlib.Path(run) / "checkpoints").glob("model_*_steps.zip"):
        count = path.stem[len("model_") : -len("_steps")]
        if count.isdigit():
            found.append((int(count), path))
    return sorted(found)


_MONITOR_LOG = re.compile(r"^(\d+)(?:\.from(\d+))?\.monitor\.csv$")


def monitor_stem(rank: int, resumed_from: int = 0) -> str:
    """The Monitor log name of env ``rank`` (without SB3's ``.monitor.csv``).

    A run logs each of its segments to its own files: the first (``resumed_from=0``) to
    ``{rank}.monitor.csv``, one resumed from a checkpoint at ``resumed_from`` timesteps to
    ``{rank}.from{resumed_from}.monitor.csv``.
    """
    return str(rank) if resumed_from == 0 else f"{rank}.from{resumed_from}"


def _monitor_logs(folder: pathlib.Path) -> dict[int, list[pathlib.Path]]:
    """A run's Monitor logs by the timestep their segment started at, ranks in order."""
    segments: dict[int, list[pathlib.Path]] = {}
    for path in sorted(folder.glob("*.monitor.csv")):
        match = _MONITOR_LOG.match(path.name)
        if match:
            segments.setdefault(int(match.group(2) or 0), []).append(path)
    return dict(sorted(segments.items()))


def _read_monitor_log(path: pathlib.Path) -> tuple[str, list[dict[str, str]]]:
    """A Monitor log's JSON header line and its rows."""
    with path.open(newline="") as handle:
        header = handle.readline()
        return header, list(csv.DictReader(handle))


def trim_monitor_logs(folder: str | os.PathLike, n_envs: int, timesteps: int) -> None:
    """Make a run's Monitor logs end where the checkpoint it resumes from was taken.

    A vector env steps its ``n_envs`` envs together, so at ``timesteps`` each env had taken
    ``timesteps // n_envs`` steps. Episodes each env finished after that (logged before the run
    stopped, and about to be played again) are dropped, and the logs of segments that started
    at or after ``timesteps`` are deleted. Files are rewritten atomically.

    Args:
        folder: The run's ``monitor/`` folder (missing: nothing to do).
        n_envs: Envs in the run's vector env.
        timesteps: The checkpoint's timestep count.
    """
    root = pathlib.Path(folder)
    if not root.is_dir():
        return
    budget: dict[str, int] = {}  # steps each rank may still have logged, over its segments
    for start, paths in _monitor_logs(root).items():
        for path in paths:
            if start >= timesteps:
                path.unlink()
                continue
            rank = path.name.split(".", 1)[0]
            left = budget.setdefault(rank, timesteps // n_envs)
            header, rows = _read_monitor_log(path)
            kept = []
            for row in rows:
                left -= int(row["l"])
                if left < 0:
                    break
                kept.append(row)
            budget[rank] = max(left, 0)
            if len(kept) < len(rows):
                text = io.StringIO()
                text.write(header)
                writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
                writer.writeheader()
                writer.writerows(kept)
                write_bytes_atomic(path, text.getvalue().encode())


def episode_clock(run: str | os.PathLike) -> np.ndarray:
    """When a run's episodes ended: seconds of training, all envs' Monitor logs merged.

    A resumed run's segments (`monitor_stem`) follow one another: each starts when the one
    before it had logged its last kept episode (`trim_monitor_logs`), so the time between a
    stop and its resume is not counted.

    Args:
        run: The run folder (its ``monitor/*.monitor.csv``).

    Returns:
        (N,) float64, sorted: entry ``k`` is when the run had finished ``k + 1`` episodes.
    """
    return _clock(run, steps=False)


def step_clock(run: str | os.PathLike) -> np.ndarray:
    """When a run's env steps ended, as `episode_clock` (an episode's steps end with it).

    For multi-step episodes (clutter rounds): entry ``k`` is when the run had finished the
    episode holding its step ``k + 1``, so ``seconds_at(step_clock(run), steps)`` is the time a
    checkpoint at ``steps`` was reached, to within one episode.
    """
    return _clock(run, steps=True)


def _clock(run: str | os.PathLike, steps: bool) -> np.ndarray:
    times: list[np.ndarray] = []
    offset = 0.0
    for paths in _monitor_logs(pathlib.Path(run) / "monitor").values():
        rows = [row for path in paths for row in _read_monitor_log(path)[1]]
        segment = np.asarray([float(row["t"]) for row in rows], dtype=np.float64)
        if steps:
            segment = np.repeat(segment, [int(row["l"]) for row in rows])
        times.append(segment + offset)
        offset += float(segment.max(initial=0.0))
    return np.sort(np.concatenate(times)) if times else np.zeros(0, dtype=np.float64)


def seconds_at(clock: np.ndarray, episodes: int | None) -> float | None:
    """Seconds of training at which `episode_clock`'s run had finished ``episodes`` episodes.

    None without episodes or logs; past the logs' end, when the last logged episode ended.
    """
    if not episodes or not len(clock):
        return None
    return float(clock[min(episodes, len(clock)) - 1])
