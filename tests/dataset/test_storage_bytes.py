"""A shard's bytes (so its sha256) are a function of its content (issue 8)."""

import hashlib
import subprocess
import sys
import textwrap

import h5py
import numpy as np

from grasp_env.dataset.storage import load_shard, shard_image, write_shard

# Builds synthetic render-like shards; with a "history" argument it first writes other shards
# (different images in the same shapes, so HDF5 and the compressor reuse the same buffers).
SCRIPT = textwrap.dedent(
    """
    import hashlib, sys
    import numpy as np
    from grasp_env.dataset.storage import write_shard

    def groups(seed):
        r = np.random.default_rng(seed)
        v, s, g = 6, 2, 30
        rgb = np.full((v, 64, 64, 3), 120, np.uint8)
        rgb[:, 20:44, 16:48] = r.integers(40, 90, (v, 24, 32, 3))
        depth = np.full((v, 64, 64), 0.9, np.float32)
        depth[:, 20:44, 16:48] = r.uniform(0.5, 0.6, (v, 24, 32))
        return {
            "views": {
                "rgb": rgb, "depth": depth, "mask": (depth < 0.8).astype(np.uint8),
                "view_matrix": r.random((v, 16), dtype=np.float32),
                "projection_matrix": r.random((v, 16), dtype=np.float32),
                "scene": np.arange(v, dtype=np.int32) % s,
            },
            "scenes": {"object_pose": r.random((s, 7)), "yaw_deg": r.random(s)},
            "grasps": {"pose": r.random((g, 7)), "success": r.random(g) > 0.5},
        }

    for k in range(int(sys.argv[2])):
        write_shard(sys.argv[1] + f".history{k}", groups(100 + k), {"unit_id": k})
    write_shard(sys.argv[1], groups(7), {"unit_id": 7, "info": {"b": [1, 2], "a": 1}})
    print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())
    """
)


def _digest_in_child(path, history: int) -> str:
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(path), str(history)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return done.stdout.strip().splitlines()[-1]


def test_same_content_same_bytes_whatever_the_process_did_before(tmp_path):
    digests = {_digest_in_child(tmp_path / f"shard_{h}.h5", h) for h in (0, 1, 5)}
    assert len(digests) == 1


def test_images_are_not_lzf_and_the_image_is_the_file(tmp_path):
    """LZF (h5py's) depends on the process's history; deflate does not."""
    rng = np.random.default_rng(0)
    groups = {
        "views": {
            "rgb": rng.integers(0, 255, (2, 8, 8, 3), dtype=np.uint8),
            "scene": np.zeros(2, np.int32),
        },
        "scenes": {"object_pose": rng.random((1, 7))},
        "grasps": {"success": np.array([True, False])},
    }
    image, attrs = shard_image(groups, {"unit_id": 1})
    path = tmp_path / "shard.h5"
    written = write_shard(path, groups, {"unit_id": 1})
    assert written == attrs and path.read_bytes() == image
    assert hashlib.sha256(image).hexdigest() == hashlib.sha256(path.read_bytes()).hexdigest()
    with h5py.File(path, "r") as f:
        rgb = f["views/rgb"]
        assert rgb.compression == "gzip" and rgb.compression_opts == 1 and rgb.fletcher32
    assert np.array_equal(load_shard(path)["views"]["rgb"], groups["views"]["rgb"])
    assert not list(tmp_path.glob(".*"))  # no temporary file left
