"""Run a preset's work units on local processes or a Ray cluster, resumably; verify the result.

The driver owns the output folder: it cleans leftover temporary files, accepts every shard that
is complete and valid (also one finished after the last manifest write), runs the remaining
units and rewrites ``manifest.json`` atomically after each, unless that would spend more than
`MANIFEST_DUTY` of the driver's time on it (``diverse``'s 7344 units make a 3 MB manifest that
takes 0.13 s to write; a shard finished after the last write is accepted on resume anyway),
and once more at the end. Local workers (multiprocessing,
spawn context) write their shards themselves; Ray workers, which may not share the driver's
file system, send the shard's bytes back and the driver writes them. Both produce the same
bytes: `run_unit` depends only on (preset, unit, seed).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import multiprocessing
import os
import pathlib
import signal
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

from tqdm import tqdm

from grasp_env.camera import CameraRanges
from grasp_env.dataset.presets import DatasetPreset, load_preset
from grasp_env.dataset.storage import (
    FORMAT_VERSION,
    GENERATOR_VERSION,
    MANIFEST,
    TMP_MARK,
    CorruptShardError,
    dataset_digest,
    file_sha256,
    load_shard,
    read_manifest,
    shard_attrs,
    write_json_atomic,
    write_shard,
)
from grasp_env.dataset.units import WorkUnit, expected_grasps, plan_units, shard_name, unit_objects
from grasp_env.files import write_bytes_atomic
from grasp_env.gripper import GripperConfig
from grasp_env.validation import positive_int

__all__ = [
    "BACKENDS",
    "KILL_HOOK_ENV",
    "MANIFEST_DUTY",
    "generate_dataset",
    "preset_digest",
    "reshoot_dataset",
    "reshoot_digest",
]

logger = logging.getLogger(__name__)
BACKENDS: tuple[str, ...] = ("local", "ray")
MANIFEST_DUTY = 0.05
"""Most share of the time between units the driver spends rewriting the manifest."""
KILL_HOOK_ENV = "VRGRASP_TEST_KILL_AFTER_UNIT"
"""A test hook, off unless this environment variable is set: the driver kills itself (SIGKILL,
nothing cleaned up) after the N-th unit this call finishes, so a kill/resume test interrupts
generation at a point it chooses rather than after a sleep. ``"N"``: right after the N-th
shard is renamed into place, before the manifest lists it; ``"N:listed"``: right after the
manifest that lists it is written. Workers still running carry on until their pool notices;
the test ends them (their process group)."""
_ENTRY_KEYS = (
    "n_grasps",
    "n_scenes",
    "n_views",
    "n_success",
    "content_digest",
    "object",
    "category",
    "split",
    "style",
)


def preset_digest(preset: DatasetPreset) -> str:
    """sha256 of the preset's canonical JSON.

    The default gripper and absent camera ranges are left out of it: presets did not carry
    them before, and their data was made with the default gripper and one camera, so their
    datasets keep their digest (and resume). Any other gripper or any ranges enter the digest:
    they make another dataset.
    """
    data = preset.to_dict()
    if preset.gripper == GripperConfig():
        del data["gripper"]
    if preset.camera_ranges is None:  # as the gripper: presets had no ranges before
        del data["camera_ranges"]
    if preset.clutter is None:  # as the ranges: single-object presets had no clutter field
        del data["clutter"]
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def reshoot_digest(preset: DatasetPreset, source_digest: str, views_seed: int) -> str:
    """The digest a reshoot records in place of `preset_digest`.

    It is over the preset (with its new camera ranges), the source dataset's digest and the
    views' seed, so a reshoot never resumes into a generated dataset's folder, nor into one of
    another source or seed.
    """
    spec = {"preset": preset_digest(preset), "source": source_digest, "views_seed": views_seed}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def _unit_attrs(preset: DatasetPreset, unit: WorkUnit, digest: str) -> dict:
    return {
        "unit_id": unit.unit_id,
        "object": unit.object,
        "category": unit.category,
        "split": unit.split,
        "style": unit.style,
        "master_seed": preset.master_seed,
        "preset": preset.name,
        "preset_digest": digest,
    }


def _make_shard(
    preset_dict: dict, unit: WorkUnit, path: str, digest: str, reshoot: tuple | None = None
) -> tuple[dict, float]:
    """Run a unit and write its shard at `path`; returns (attrs, seconds).

    Given ``reshoot = (source shard, views seed)``, the finished unit is rendered anew instead.
    """
    from grasp_env.dataset.generate import reshoot_unit, run_unit  # the simulator, in workers

    start = time.perf_counter()
    preset = DatasetPreset.from_dict(preset_dict)
    if reshoot is None:
        data = run_unit(preset, unit, preset.master_seed)
    else:
        data = reshoot_unit(preset, unit, load_shard(reshoot[0]), reshoot[1])
    groups = {"grasps": data.grasps, "scenes": data.scenes, "views": data.views}
    attrs = write_shard(path, groups, {**_unit_attrs(preset, unit, digest), "info": data.info})
    return attrs, time.perf_counter() - start


def _local_task(task: tuple) -> tuple[int, dict, float]:
    preset_dict, unit, path, digest, reshoot = task
    attrs, seconds = _make_shard(preset_dict, unit, path, digest, reshoot)
    return unit.unit_id, attrs, seconds


def _shard_bytes(preset_dict: dict, unit: WorkUnit) -> tuple[bytes, float]:
    with tempfile.TemporaryDirectory(prefix="vrgrasp-unit-") as tmp:
        path = os.path.join(tmp, "shard.h5")
        digest = preset_digest(DatasetPreset.from_dict(preset_dict))
        _, seconds = _make_shard(preset_dict, unit, path, digest)
        return pathlib.Path(path).read_bytes(), seconds


def _run_local(
    preset: DatasetPreset,
    todo: list[WorkUnit],
    shards: pathlib.Path,
    workers: int,
    digest: str,
    source: pathlib.Path | None = None,
    views_seed: int = 0,
) -> Iterator[tuple[int, float]]:
    def reshoot(unit: WorkUnit) -> tuple | None:
        return None if source is None else (str(source / shard_name(unit)), views_seed)

    tasks = [(preset.to_dict(), u, str(shards / shard_name(u)), digest, reshoot(u)) for u in todo]
    if workers == 1:
        for task in tasks:
            unit_id, _, seconds = _local_task(task)
            yield unit_id, seconds
        return
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        for unit_id, _, seconds in pool.imap_unordered(_local_task, tasks, chunksize=1):
            yield unit_id, seconds


def _run_ray(
    preset: DatasetPreset,
    todo: list[WorkUnit],
    shards: pathlib.Path,
    workers: int,
    address: str | None,
) -> Iterator[tuple[int, float]]:
    try:
        import ray
    except ImportError as err:
        raise ValueError("--backend ray needs Ray: pip install 'vrgrasp[distributed]'") from err
    started = not ray.is_initialized()
    if started:
        env = {k: os.environ[k] for k in ("VRGRASP_CACHE_DIR",) if k in os.environ}
        kwargs = {"runtime_env": {"env_vars": env}} if env else {}
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, **kwargs)
    try:
        remote = ray.remote(num_cpus=1, max_retries=2)(_shard_bytes)
        preset_ref = ray.put(preset.to_dict())
        pending = {remote.remote(preset_ref, u): u for u in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            unit = pending.pop(done[0])
            payload, seconds = ray.get(done[0])
            write_bytes_atomic(shards / shard_name(unit), payload)
            yield unit.unit_id, seconds
    finally:
        if started:
            ray.shutdown()


def _entry(root: pathlib.Path, path: pathlib.Path, attrs: dict) -> dict:
    entry = {key: attrs[key] for key in _ENTRY_KEYS}
    entry.update(
        file=str(path.relative_to(root)), sha256=file_sha256(path), size=path.stat().st_size
    )
    return entry


def _accept_existing(
    root: pathlib.Path, digest: str, units: list[WorkUnit], old: dict
) -> dict[int, dict]:
    """Entries of the shards already on disk that are complete and valid (others deleted)."""
    entries = {}
    for unit in units:
        path = root / "shards" / shard_name(unit)
        if not path.exists():
            continue
        known = old.get(str(unit.unit_id))
        if (
            known
            and known.get("size") == path.stat().st_size
            and known.get("sha256") == file_sha256(path)
        ):
            entries[unit.unit_id] = known
            continue
        try:  # finished after the last manifest write, or unlisted: check it fully
            attrs = load_shard(path)["attrs"]
            if attrs.get("unit_id") != unit.unit_id or attrs.get("preset_digest") != digest:
                raise CorruptShardError(f"shard {path} belongs to another unit or preset")
            entries[unit.unit_id] = _entry(root, path, attrs)
        except CorruptShardError as err:
            logger.warning("regenerating %s: %s", path.name, err)
            path.unlink()
    return entries


def _kill_hook() -> tuple[int, bool] | None:
    """`KILL_HOOK_ENV`'s (unit count, after the manifest write), or None when it is unset."""
    value = os.environ.get(KILL_HOOK_ENV, "")
    if not value:
        return None
    count, _, when = value.partition(":")
    if not count.isdigit() or int(count) < 1 or when not in ("", "listed"):
        raise ValueError(f"{KILL_HOOK_ENV} must be 'N' or 'N:listed' with N >= 1, got {value!r}")
    return int(count), when == "listed"


def _kill_self() -> None:
    os.kill(os.getpid(), getattr(signal, "SIGKILL", signal.SIGTERM))


def _manifest(
    preset: DatasetPreset,
    units: list[WorkUnit],
    entries: dict[int, dict],
    digest: str,
    views_from: dict | None = None,
) -> dict:
    totals = {
        key: sum(e[key] for e in entries.values())
        for key in ("n_grasps", "n_scenes", "n_views", "n_success")
    }
    manifest = {
        "format_version": FORMAT_VERSION,
        "generator_version": GENERATOR_VERSION,
        "preset": preset.to_dict(),
        "preset_digest": digest,
        "gripper": preset.gripper.to_dict(),
        "camera": preset.camera.to_dict(),
        "master_seed": preset.master_seed,
        "n_units": len(units),
        "complete": len(entries) == len(units),
        "units": {str(k): entries[k] for k in sorted(entries)},
        "totals": totals,
        "digest": dataset_digest(entries),
    }
    if preset.camera_ranges is not None:  # recorded only where there are any, as new data
        manifest["camera_ranges"] = preset.camera_ranges.to_dict()
    if views_from is not None:  # a reshoot (`reshoot_dataset`): its source and views' seed
        manifest["views_from"] = views_from
    return manifest


def generate_dataset(
    preset: str | os.PathLike | DatasetPreset,
    out: str | os.PathLike,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    seed: int | None = None,
    progress: bool = True,
    unit_ids: list[int] | None = None,
    objects: list[str] | None = None,
) -> dict:
    """Generate (or resume) a dataset.

    Args:
        preset: A preset name (`grasp_env.dataset.presets.PRESET_NAMES`), a JSON path or a
            `DatasetPreset`.
        out: Output folder (created); an existing dataset there is resumed.
        workers: Local processes, or Ray CPUs for a local Ray instance.
        backend: ``"local"`` or ``"ray"``.
        address: Ray cluster address (``ray`` backend only); None starts a local instance.
        seed: Master seed (default: the preset's ``master_seed``).
        progress: Show a progress bar with an ETA.
        unit_ids: Run only these units (the dataset stays incomplete; for benchmarks and
            for regenerating single units).
        objects: Run only these objects' units (every style of each; the dataset stays
            incomplete until a run without it): a subset to train on first, the rest later.
            Not with `unit_ids`.

    Returns:
        The manifest, plus ``"generated"`` (units run now) and ``"unit_seconds"``.

    Raises:
        ValueError: for bad arguments, or a folder holding a different dataset.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    workers = positive_int("workers", workers)
    preset = load_preset(preset)
    if seed is not None:
        preset = replace(preset, master_seed=int(seed))
    if objects is not None:
        if unit_ids is not None:
            raise ValueError("pass unit_ids or objects, not both")
        unit_ids = _object_units(preset, objects)
    return _drive(
        preset,
        pathlib.Path(out),
        _Run(
            preset_digest(preset),
            "another preset or seed; choose another --out or the same preset and seed to resume",
        ),
        workers,
        backend,
        address,
        progress,
        unit_ids,
    )


def _object_units(preset: DatasetPreset, objects: list[str]) -> list[int]:
    """The ids of the preset's units of these objects."""
    units = plan_units(preset)
    known = {u.object for u in units}
    names = set(objects)
    if not names or not names <= known:
        raise ValueError(
            f"objects must name objects of the {preset.name!r} preset ({len(known)} of them, "
            f"e.g. {sorted(known)[0]!r}), got unknown {sorted(names - known) or 'none'}"
        )
    return [u.unit_id for u in units if u.object in names]


@dataclass(frozen=True)
class _Run:
    """What makes a run's folder its own: its digest, and, for a reshoot, its source."""

    digest: str
    mismatch: str
    source: pathlib.Path | None = None
    views_seed: int = 0
    views_from: dict | None = None


def _drive(
    preset: DatasetPreset,
    root: pathlib.Path,
    run: _Run,
    workers: int,
    backend: str,
    address: str | None,
    progress: bool,
    unit_ids: list[int] | None,
) -> dict:
    """Resume or start the run in `root`.

    Accepts the finished shards, runs the rest and keeps the manifest current; returns it,
    plus ``"generated"`` and ``"unit_seconds"``.
    """
    shards = root / "shards"
    shards.mkdir(parents=True, exist_ok=True)
    old: dict = {}
    if (root / MANIFEST).exists():
        manifest = read_manifest(root)
        if manifest.get("preset_digest") != run.digest:
            raise ValueError(f"{root} holds a dataset of {run.mismatch}")
        old = manifest.get("units", {})
    for folder in (root, shards):
        for leftover in folder.glob(f".*{TMP_MARK}*"):
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()
    units = plan_units(preset)

    def manifest_now() -> dict:
        return _manifest(preset, units, entries, run.digest, run.views_from)

    entries = _accept_existing(root, run.digest, units, old)
    write_json_atomic(root / MANIFEST, manifest_now())
    wanted = set(range(len(units)) if unit_ids is None else unit_ids)
    if not wanted <= set(range(len(units))):
        raise ValueError(f"unit_ids must be in [0, {len(units)}), got {sorted(wanted)}")
    todo = sorted(
        (u for u in units if u.unit_id not in entries and u.unit_id in wanted),
        key=lambda u: (not u.is_test, u.unit_id),
    )  # heavy test units first
    by_id = {u.unit_id: u for u in units}
    if todo:  # build the objects once, here: workers sharing a cache must not race to build
        from grasp_env.objects import build_all

        build_all(unit_objects(preset, todo), workers=min(workers, 2), progress=False)
    seconds: dict[int, float] = {}
    bar = tqdm(
        total=sum(expected_grasps(preset, u) for u in todo),
        unit="grasp",
        desc=f"dataset {preset.name}" + (" (reshoot)" if run.source else ""),
        disable=not progress,
        smoothing=0.1,
    )
    try:
        if backend == "local":
            stream = _run_local(
                preset, todo, shards, workers, run.digest, run.source, run.views_seed
            )
        else:
            stream = _run_ray(preset, todo, shards, workers, address)
        written, cost = time.perf_counter(), 0.0  # when the last write ended, what it took
        hook = _kill_hook()
        for unit_id, took in stream:
            path = shards / shard_name(by_id[unit_id])
            kill_now = hook is not None and len(seconds) + 1 == hook[0]
            if kill_now and not hook[1]:
                _kill_self()  # the shard is in place, the manifest does not list it
            entries[unit_id] = _entry(root, path, shard_attrs(path))
            seconds[unit_id] = took
            start = time.perf_counter()
            if start - written >= cost / MANIFEST_DUTY or kill_now:
                write_json_atomic(root / MANIFEST, manifest_now())
                written = time.perf_counter()
                cost = written - start
            if kill_now:
                _kill_self()
            bar.update(expected_grasps(preset, by_id[unit_id]))
            bar.set_postfix(units=f"{len(entries)}/{len(units)}")
    finally:
        bar.close()
    result = manifest_now()
    if seconds:
        write_json_atomic(root / MANIFEST, result)
    result.update(generated=len(seconds), unit_seconds=seconds)
    return result


def reshoot_dataset(
    source: str | os.PathLike,
    out: str | os.PathLike,
    camera_ranges: CameraRanges | None = None,
    views_seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    allow_incomplete: bool = False,
) -> dict:
    """Render a finished dataset's scenes anew under random cameras, keeping every label.

    Labels cost physics (minutes per unit); views cost a render (milliseconds). A reshoot
    copies the source's grasps and scenes and renders each of its views again at the view's
    own elevation and azimuth, with a distance, field of view, aim height and aim offset drawn
    from `camera_ranges` (`grasp_env.dataset.generate.reshoot_unit`): a camera-randomized
    dataset in minutes, for training a critic under camera variation. Its manifest is a
    dataset's like any other (its preset carries the ranges, so `critic.data.pack_scenes`
    resamples its views into the critic's camera) plus ``views_from``: the source's digest and
    the views' seed. It resumes as `generate_dataset` does, on local processes.

    Args:
        source: A complete dataset folder.
        out: Output folder (created); an unfinished reshoot of the same source, ranges and
            seed there is resumed.
        camera_ranges: The ranges; None takes `grasp_env.camera.CameraRanges()` (distance
            0.3-1.0 m, fov 30-80 degrees, aim height 0.05-0.15 m). Their elevation and azimuth
            ranges are not used: every view keeps its source's.
        views_seed: Seed of the new views (the same seed gives the same bytes).
        workers: Local processes.
        progress: Show a progress bar with an ETA.
        allow_incomplete: Reshoot the source's finished units, complete or not (a dataset
            still being generated). The reshoot is then keyed on the source's preset rather
            than its content (``views_from`` names its ``preset_digest``), so running it again
            as the source grows renders just the new units, to completion; every shard still
            names its source unit's content digest (``info["reshot_from"]``).

    Returns:
        The manifest, plus ``"generated"`` (units rendered now) and ``"unit_seconds"``.

    Raises:
        ValueError: for bad arguments, an incomplete source (without `allow_incomplete`) or
            one with no finished unit, a source that is itself a reshoot, or a folder holding
            a different dataset.
        grasp_env.dataset.CorruptShardError: naming a source shard that fails its checks.
    """
    workers = positive_int("workers", workers)
    if isinstance(views_seed, bool) or not isinstance(views_seed, int) or views_seed < 0:
        raise ValueError(f"views_seed must be an integer >= 0, got {views_seed!r}")
    ranges = CameraRanges() if camera_ranges is None else camera_ranges
    if not isinstance(ranges, CameraRanges):
        raise ValueError(
            f"camera_ranges must be a grasp_env.camera.CameraRanges or None, got "
            f"{type(ranges).__name__}"
        )
    source = pathlib.Path(source)
    manifest = read_manifest(source)
    complete = bool(manifest.get("complete"))
    if not complete and not allow_incomplete:
        raise ValueError(
            f"{source} is incomplete: finish it (vrgrasp dataset generate resumes) or pass "
            "allow_incomplete to reshoot its finished units"
        )
    if "views_from" in manifest:
        raise ValueError(f"{source} is itself a reshoot: reshoot its source instead")
    if pathlib.Path(out).resolve() == source.resolve():
        raise ValueError("out must be another folder than source")
    preset = replace(DatasetPreset.from_dict(manifest["preset"]), camera_ranges=ranges)
    unit_ids = None
    if allow_incomplete:  # keyed on the source's preset, so the reshoot grows with the source
        unit_ids = sorted(int(unit_id) for unit_id in manifest.get("units", {}))
        if not unit_ids:
            raise ValueError(f"{source} has no finished unit to reshoot yet")
        source_key = f"preset:{manifest['preset_digest']}"
        views_from = {"preset_digest": manifest["preset_digest"], "views_seed": views_seed}
    else:
        source_key = manifest["digest"]
        views_from = {"digest": source_key, "views_seed": views_seed}
    run = _Run(
        reshoot_digest(preset, source_key, views_seed),
        "another source, camera ranges or views seed; choose another out to reshoot anew",
        source / "shards",
        views_seed,
        views_from,
    )
    return _drive(preset, pathlib.Path(out), run, workers, "local", None, progress, unit_ids)
