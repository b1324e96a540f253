"""Check a dataset folder against its manifest and summarise it (h5py + json, no simulator)."""

from __future__ import annotations

import os
import pathlib

import numpy as np

from grasp_env.dataset.presets import DatasetPreset
from grasp_env.dataset.storage import (
    MANIFEST,
    CorruptShardError,
    dataset_digest,
    file_sha256,
    load_shard,
    read_manifest,
    shard_file,
)
from grasp_env.dataset.units import plan_units, shard_name

__all__ = ["verify_dataset"]

_COUNTS = ("n_grasps", "n_scenes", "n_views", "n_success")


def _balance_errors(path: pathlib.Path, grasps: dict, preset: DatasetPreset) -> list[str]:
    errors = []
    demo, success = grasps["demo"], grasps["success"]
    for d in np.unique(demo):
        n, k = int(np.sum(demo == d)), int(np.sum(success[demo == d]))
        if n != preset.test_grasps_per_demo or k != preset.test_successes_per_demo:
            errors.append(
                f"{path}: test demo {int(d)} has {n} grasps, {k} successes (expected "
                f"{preset.test_grasps_per_demo}, {preset.test_successes_per_demo})"
            )
    return errors


def verify_dataset(root: str | os.PathLike) -> dict:
    """Check every shard of a dataset against the manifest.

    Reads every shard completely: file sha256, HDF5 checksums, the content digest, the counts,
    and the exact balance of every test demonstration; and checks that the manifest's gripper
    and camera records (where it has them) are its preset's.

    Args:
        root: The dataset folder.

    Returns:
        A JSON-serialisable report: ``ok``, ``errors`` (each naming the file), ``complete``,
        counts ``units``, ``grasps``, ``scenes``, ``views``, ``successes``, per-split counts
        ``splits``, the ``digest`` over all records in canonical order, and ``unlisted``
        (files in ``shards/`` the manifest does not list, e.g. temporary files; never read).
    """
    root = pathlib.Path(root)
    errors: list[str] = []
    try:
        manifest = read_manifest(root)
        preset = DatasetPreset.from_dict(manifest["preset"])
    except (CorruptShardError, ValueError, KeyError) as err:
        return {"ok": False, "errors": [str(err)], "digest": None}
    for key, recorded in (("gripper", preset.gripper), ("camera", preset.camera)):
        if key in manifest and manifest[key] != recorded.to_dict():
            errors.append(f"{root / MANIFEST}: its {key} record differs from its preset's {key}")
    entries = {int(k): v for k, v in manifest.get("units", {}).items()}
    splits: dict[str, dict[str, int]] = {}
    good: dict[int, dict] = {}
    listed = set()
    for unit in plan_units(preset):
        entry = entries.get(unit.unit_id)
        if entry is None:
            errors.append(
                f"unit {unit.unit_id} ({shard_name(unit)}) is not in the manifest: "
                "generation is incomplete (run generate again to resume)"
            )
            continue
        path = root / shard_file(entry)
        listed.add(path.name)
        if not path.is_file():
            errors.append(f"{path}: missing")
            continue
        if file_sha256(path) != entry["sha256"]:
            errors.append(f"{path}: sha256 differs from the manifest (corrupt or replaced)")
            continue
        try:
            shard = load_shard(path)
        except CorruptShardError as err:
            errors.append(str(err))
            continue
        attrs = shard["attrs"]
        wrong = [k for k in (*_COUNTS, "content_digest") if attrs.get(k) != entry.get(k)]
        if wrong or attrs.get("unit_id") != unit.unit_id:
            errors.append(f"{path}: {wrong or ['unit_id']} differ from the manifest")
            continue
        if unit.is_test:
            errors += _balance_errors(path, shard["grasps"], preset)
        good[unit.unit_id] = entry
        s = splits.setdefault(
            unit.split, {"units": 0, "grasps": 0, "scenes": 0, "views": 0, "successes": 0}
        )
        s["units"] += 1
        for key, name in zip(_COUNTS, ("grasps", "scenes", "views", "successes"), strict=True):
            s[name] += int(entry[key])
    digest = dataset_digest(good)
    if not errors and digest != manifest.get("digest"):
        errors.append(f"{root / MANIFEST}: digest differs from the shards' digests")
    unlisted = (
        sorted(p.name for p in (root / "shards").glob("*") if p.name not in listed)
        if (root / "shards").is_dir()
        else []
    )
    total = {
        name: sum(s[name] for s in splits.values())
        for name in ("units", "grasps", "scenes", "views", "successes")
    }
    return {
        "ok": not errors,
        "errors": errors,
        "complete": bool(manifest.get("complete")),
        "preset": preset.name,
        "master_seed": manifest.get("master_seed"),
        **total,
        "units_planned": len(plan_units(preset)),
        "splits": splits,
        "digest": digest,
        "unlisted": unlisted,
    }
