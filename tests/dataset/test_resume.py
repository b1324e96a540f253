"""Kill -9 the generator at points the test chooses, resume, and compare with an uninterrupted run.

The generator kills itself after the N-th unit it finishes (`KILL_HOOK_ENV`), before or after
the manifest lists it, so what each interrupted run leaves does not depend on sleeps or on how
fast units run.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys

import pytest

from grasp_env.dataset.reader import build_index
from grasp_env.dataset.runner import KILL_HOOK_ENV, generate_dataset
from grasp_env.dataset.storage import read_manifest, shard_attrs
from grasp_env.dataset.verify import verify_dataset


def _run(preset, out, workers, kill_after=None, timeout=300):
    """The CLI's generate, killed by its own hook after ``kill_after``; its return code."""
    cmd = [sys.executable, "-m", "vrgrasp.cli", "dataset", "generate", "--preset", str(preset)]
    cmd += ["--out", str(out), "--workers", str(workers), "--quiet"]
    env = {k: v for k, v in os.environ.items() if k != KILL_HOOK_ENV}
    if kill_after is not None:
        env[KILL_HOOK_ENV] = kill_after
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=env,
    )
    try:
        return proc.wait(timeout=timeout)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # workers left behind by the kill


def _shard_contents(root) -> dict:
    """Per shard: its attributes (unit, counts, content digest over all arrays, ...)."""
    return {p.name: shard_attrs(p) for p in sorted((root / "shards").glob("unit_*.h5"))}


def _finished_shards(root) -> int:
    return len(list((root / "shards").glob("unit_*.h5")))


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
    n_units = read_manifest(reference)["n_units"]
    assert n_units == 6
    out = tmp_path / "killed"
    # 1: killed right after its first shard is renamed into place, before the manifest lists
    # it (the other worker is mid-unit). The reader sees no shard; the shard is on disk.
    assert _run(preset, out, workers=2, kill_after="1") == -signal.SIGKILL
    assert read_manifest(out)["units"] == {}
    assert build_index(out, allow_incomplete=True).files == []
    on_disk = _finished_shards(out)
    assert 1 <= on_disk < n_units
    # 2: the unlisted shards are accepted, two more units run, killed once the manifest lists
    # the second of them.
    assert _run(preset, out, workers=2, kill_after="2:listed") == -signal.SIGKILL
    listed = read_manifest(out)["units"]
    assert len(listed) == on_disk + 2 < n_units
    index = build_index(out, allow_incomplete=True)
    assert len(index.files) == len(listed) and all(p.name.startswith("unit_") for p in index.files)
    # 3: resumed to the end.
    assert _run(preset, out, workers=2) == 0
    assert not list((out / "shards").glob(".*"))  # temporary files cleaned up
    assert read_manifest(out)["digest"] == read_manifest(reference)["digest"]
    # Every shard holds the same records and attributes as the uninterrupted run's, and the same
    # bytes: a shard's file is a function of its content (grasp_env.dataset.storage; with LZF
    # compression one shard in about eight runs differed in bytes with equal content).
    assert _shard_contents(out) == _shard_contents(reference)
    assert shard_bytes(out) == shard_bytes(reference)
    assert verify_dataset(out)["ok"]


def test_the_kill_hook_is_off_unless_set_and_checks_its_value(monkeypatch):
    from grasp_env.dataset.runner import _kill_hook

    monkeypatch.delenv(KILL_HOOK_ENV, raising=False)
    assert _kill_hook() is None
    for value, expected in (("3", (3, False)), ("2:listed", (2, True))):
        monkeypatch.setenv(KILL_HOOK_ENV, value)
        assert _kill_hook() == expected
    for bad in ("0", "x", "2:later", "-1"):
        monkeypatch.setenv(KILL_HOOK_ENV, bad)
        with pytest.raises(ValueError, match=KILL_HOOK_ENV):
            _kill_hook()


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
