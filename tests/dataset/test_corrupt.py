"""A damaged or partial shard is never read silently: verify names it, the reader raises."""

import json

import h5py
import pytest

from grasp_env.dataset.reader import GraspDataset, build_index
from grasp_env.dataset.storage import CorruptShardError, read_manifest
from vrgrasp.cli import main


def _verify(root, capsys):
    code = main(["dataset", "verify", str(root)])
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


def _largest_shard(root):
    entries = read_manifest(root)["units"].values()
    return root / max(entries, key=lambda e: e["size"])["file"]


def test_verify_prints_counts_and_digest(reference_dataset, capsys):
    code, report, _ = _verify(reference_dataset, capsys)
    assert code == 0 and report["ok"]
    assert {"grasps", "scenes", "views", "units", "digest", "splits"} <= set(report)


def test_truncated_shard(dataset_copy, capsys):
    shard = _largest_shard(dataset_copy)
    data = shard.read_bytes()
    shard.write_bytes(data[: len(data) // 2])
    code, report, err = _verify(dataset_copy, capsys)
    assert code != 0 and not report["ok"] and shard.name in err
    with pytest.raises(CorruptShardError, match=shard.name):
        build_index(dataset_copy)


def test_flipped_bytes_in_an_image_chunk(dataset_copy, capsys):
    shard = _largest_shard(dataset_copy)
    with h5py.File(shard, "r") as f:
        chunk = f["views/rgb"].id.get_chunk_info(0)
    data = bytearray(shard.read_bytes())
    for k in range(8):
        data[chunk.byte_offset + 16 + k] ^= 0xFF
    shard.write_bytes(bytes(data))
    code, _, err = _verify(dataset_copy, capsys)
    assert code != 0 and shard.name in err
    # The header is intact, so the index builds; reading the damaged view raises.
    ds = GraspDataset(dataset_copy, views_per_sample=4)
    rows = [i for i in range(len(ds)) if ds.index.files[ds.index.shard[i]] == shard]
    with pytest.raises(CorruptShardError, match=shard.name):
        for i in rows:
            ds[i]


def test_missing_shard_and_missing_manifest(dataset_copy, capsys):
    shard = _largest_shard(dataset_copy)
    shard.unlink()
    code, _, err = _verify(dataset_copy, capsys)
    assert code != 0 and shard.name in err
    with pytest.raises(CorruptShardError, match=shard.name):
        GraspDataset(dataset_copy)
    (dataset_copy / "manifest.json").unlink()
    code, report, err = _verify(dataset_copy, capsys)
    assert code != 0 and "manifest.json" in err


def test_temporary_and_unlisted_files_are_invisible(dataset_copy, reference_dataset, capsys):
    shards = dataset_copy / "shards"
    (shards / ".unit_00000_bottle_00_top_down.h5.tmp-123-abc").write_bytes(b"\x89HDF half")
    (shards / "unit_99999_mug_00_rim.h5").write_bytes(b"garbage")
    index = build_index(dataset_copy)
    assert len(index.row) == len(build_index(reference_dataset).row)
    assert all(p.parent == shards and p.name.startswith("unit_0000") for p in index.files)
    code, report, _ = _verify(dataset_copy, capsys)
    assert code == 0 and len(report["unlisted"]) == 2
