"""Kill -9 the generator at random points, resume, and compare with an uninterrupted run."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np

from grasp_env.dataset.reader import build_index
from grasp_env.dataset.runner import generate_dataset
from grasp_env.dataset.storage import read_manifest, shard_attrs
from grasp_env.dataset.verify import verify_dataset


def _start(preset, out, workers):
    cmd = [
        sys.executable,
        "-m",
        "vrgrasp.cli",
        "dataset",
        "generate",
        "--preset",
        str(preset),
        "--out",
        str(out),
        "--workers",
        str(workers),
        "--quiet",
    ]
    return subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )


def _wait_for_units(out, n, proc, timeout=120.0):
    start = time.monotonic()
    while n and time.monotonic() - start < timeout and proc.poll() is None:
        try:
            done = len(read_manifest(out)["units"])
        except Exception:  # not written yet
            done = 0
        if done >= n:
            return
        time.sleep(0.05)


def _shard_contents(root) -> dict:
    """Per shard: its attributes (unit, counts, content digest over all arrays, ...)."""
    return {p.name: shard_attrs(p) for p in sorted((root / "shards").glob("unit_*.h5"))}


def test_kill_and_resume_gives_identical_dataset(tmp_path, tiny_preset_dict, shard_bytes):
    preset = tmp_path / "resume.json"
    preset.write_text(
        json.dumps(
            {
                **tiny_preset_dict,
                "name": "resume",
                "styles": ["top_down", "side", "rim"],
                "demos_per_unit": 2,
            }
        )
    )
    reference = tmp_path / "reference"
    generate_dataset(preset, reference, workers=1, progress=False)  # uninterrupted
    out = tmp_path / "killed"
    rng = np.random.default_rng(2024)
    kills = 0
    states = []  # shards the reader sees after each interrupted run
    # Kill early (before any shard), then after 1 and after 3 finished units plus a random
    # extra delay (mid-unit, or between a shard's rename and the manifest write).
    for wait_units in (0, 1, 3):
        proc = _start(preset, out, workers=2)
        _wait_for_units(out, wait_units, proc)
        time.sleep(float(rng.uniform(0.0, 1.0 if wait_units else 2.0)))
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its worker processes
            kills += 1
        proc.wait()
        if (out / "manifest.json").exists():
            # Whatever the kill left, the reader sees only complete, valid shards.
            index = build_index(out, allow_incomplete=True)
            assert all(p.name.startswith("unit_") for p in index.files)
            states.append(len(index.files))
    print(f"killed {kills} times; shards visible after each run: {states}")
    assert kills >= 2 and max(states) >= 3
    proc = _start(preset, out, workers=2)
    assert proc.wait(timeout=300) == 0
    assert not list((out / "shards").glob(".*"))  # temporary files cleaned up
    assert read_manifest(out)["digest"] == read_manifest(reference)["digest"]
    # Every shard holds the same records and attributes as the uninterrupted run's, and the same
    # bytes: a shard's file is a function of its content (grasp_env.dataset.storage; with LZF
    # compression one shard in about eight runs differed in bytes with equal content).
    assert _shard_contents(out) == _shard_contents(reference)
    assert shard_bytes(out) == shard_bytes(reference)
    assert verify_dataset(out)["ok"]


def test_resume_accepts_unlisted_valid_shards_and_cleans_temp_files(
    dataset_copy, tiny_preset_path, shard_bytes
):
    """A kill between a shard's rename and the manifest write: the shard is kept, not redone."""
    manifest_path = dataset_copy / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    dropped = manifest["units"].pop("1")
    manifest["complete"] = False
    manifest_path.write_text(json.dumps(manifest))
    shard = dataset_copy / dropped["file"]
    stamp = shard.stat().st_mtime_ns
    before = shard_bytes(dataset_copy)
    temp = dataset_copy / "shards" / f".{shard.name}.tmp-999-deadbeef"
    temp.write_bytes(b"half a shard")
    result = generate_dataset(tiny_preset_path, dataset_copy, progress=False)
    assert result["generated"] == 0 and result["complete"]
    assert shard.stat().st_mtime_ns == stamp and not temp.exists()
    assert shard_bytes(dataset_copy) == before
    assert verify_dataset(dataset_copy)["ok"]
