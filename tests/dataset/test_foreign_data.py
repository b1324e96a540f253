"""A shard reads only its own bytes, and a manifest names only files in its own folder.

A crafted shard whose datasets live in another file (HDF5 external storage, a virtual dataset)
or link to one, listed by a manifest that agrees with it (size and sha256 updated, as whoever
crafted it would), must be refused by every reader before any of its data is read.
"""

import json

import h5py
import numpy as np
import pytest

from grasp_env.dataset.reader import GraspDataset, build_index
from grasp_env.dataset.storage import (
    CorruptShardError,
    file_sha256,
    load_shard,
    read_manifest,
    shard_attrs,
    shard_file,
)
from grasp_env.dataset.verify import verify_dataset

SECRET = np.arange(1000, dtype=np.float64) + 0.5  # another file's bytes


def _first_entry(root):
    manifest = read_manifest(root)
    key = min(manifest["units"], key=int)
    return key, manifest["units"][key]


def _relist(root, key):
    """Make the manifest agree with the (crafted) shard: its size and sha256."""
    path = root / "manifest.json"
    manifest = json.loads(path.read_text())
    shard = root / manifest["units"][key]["file"]
    manifest["units"][key].update(size=shard.stat().st_size, sha256=file_sha256(shard))
    path.write_text(json.dumps(manifest))


def _swap(shard, name, make):
    """Replace grasps/<name> by what ``make(group, name, shape, dtype)`` creates."""
    with h5py.File(shard, "r+") as f:
        old = f["grasps"][name]
        shape, dtype = old.shape, old.dtype
        del f["grasps"][name]
        make(f["grasps"], name, shape, dtype)
    return shape, dtype


def _external(tmp_path):
    secret = tmp_path / "secret.bin"
    secret.write_bytes(SECRET.tobytes())

    def make(group, name, shape, dtype):
        nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
        group.create_dataset(name, shape=shape, dtype=dtype, external=[(str(secret), 0, nbytes)])

    return make


def _virtual(tmp_path):
    other = tmp_path / "other.h5"

    def make(group, name, shape, dtype):
        with h5py.File(other, "w") as f:
            f["x"] = SECRET[: int(np.prod(shape))].reshape(shape).astype(dtype)
        layout = h5py.VirtualLayout(shape=shape, dtype=dtype)
        layout[...] = h5py.VirtualSource(str(other), "x", shape=shape)
        group.create_virtual_dataset(name, layout)

    return make


def _external_link(tmp_path):
    other = tmp_path / "other.h5"

    def make(group, name, shape, dtype):
        with h5py.File(other, "w") as f:
            f["x"] = SECRET[: int(np.prod(shape))].reshape(shape).astype(dtype)
        group[name] = h5py.ExternalLink(str(other), "x")

    return make


def _soft_link(tmp_path):
    def make(group, name, shape, dtype):
        group[name] = h5py.SoftLink("/grasps/lift_m")

    return make


@pytest.mark.parametrize(
    ("kind", "match"),
    [
        (_external, "stored in an external file"),
        (_virtual, "virtual dataset"),
        (_external_link, "external link"),
        (_soft_link, "soft link"),
    ],
)
def test_every_reader_refuses_a_shard_that_reads_another_file(dataset_copy, tmp_path, kind, match):
    key, entry = _first_entry(dataset_copy)
    shard = dataset_copy / entry["file"]
    _swap(shard, "pose", kind(tmp_path))
    _relist(dataset_copy, key)
    # What h5py itself would hand out (the hole): another file's numbers (or another dataset).
    if kind is not _soft_link:
        with h5py.File(shard, "r") as f:
            assert f["grasps/pose"][0, 0] == SECRET[0]
    with pytest.raises(CorruptShardError, match=match) as err:
        load_shard(shard, images=False)
    assert shard.name in str(err.value)
    for read in (load_shard, shard_attrs):
        with pytest.raises(CorruptShardError, match=match):
            read(shard)
    with pytest.raises(CorruptShardError, match=match):
        build_index(dataset_copy)
    with pytest.raises(CorruptShardError, match=match):
        GraspDataset(dataset_copy)
    report = verify_dataset(dataset_copy)
    assert not report["ok"] and any(match in e for e in report["errors"])


def test_the_lazy_reader_refuses_a_shard_swapped_after_indexing(dataset_copy, tmp_path):
    """GraspDataset opens a shard again when an item first needs it: checked again there."""
    ds = GraspDataset(dataset_copy, views_per_sample=1)
    key, entry = _first_entry(dataset_copy)
    shard = dataset_copy / entry["file"]
    _swap(shard, "pose", _external(tmp_path))
    rows = [i for i in range(len(ds)) if ds.index.files[ds.index.shard[i]] == shard]
    with pytest.raises(CorruptShardError, match="external file"):
        ds[rows[0]]
    ds.close()


@pytest.mark.parametrize(
    "file",
    [
        "../outside.h5",
        "shards/../../outside.h5",
        "shards/sub/unit.h5",
        "/tmp/outside.h5",
        "shards//tmp/outside.h5",
        "shards/..",
        "unit_00000.h5",
        "shards/",
        "shards\\..\\x.h5",
        None,
    ],
)
def test_a_manifest_naming_a_file_outside_its_shards_folder_is_refused(dataset_copy, file):
    path = dataset_copy / "manifest.json"
    manifest = json.loads(path.read_text())
    key = min(manifest["units"], key=int)
    manifest["units"][key]["file"] = file
    path.write_text(json.dumps(manifest))
    with pytest.raises(CorruptShardError, match="shards/<file name>|without a file name"):
        read_manifest(dataset_copy)
    with pytest.raises(CorruptShardError):
        build_index(dataset_copy)
    report = verify_dataset(dataset_copy)
    assert not report["ok"] and "manifest.json" in report["errors"][0]


def test_shard_file_accepts_the_names_the_generator_writes(reference_dataset):
    for entry in read_manifest(reference_dataset)["units"].values():
        assert shard_file(entry) == entry["file"] and entry["file"].startswith("shards/unit_")


def test_a_manifest_with_a_unit_id_that_is_not_a_number_is_refused(dataset_copy):
    path = dataset_copy / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["units"]["x"] = manifest["units"].pop(min(manifest["units"], key=int))
    path.write_text(json.dumps(manifest))
    with pytest.raises(CorruptShardError, match="unit id 'x' is not a whole number"):
        build_index(dataset_copy)
