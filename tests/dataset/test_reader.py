import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from grasp_env.dataset.reader import GraspDataset, build_index  # noqa: E402
from grasp_env.dataset.storage import load_shard, read_manifest  # noqa: E402


def test_item_shapes_and_dtypes(reference_dataset):
    ds = GraspDataset(reference_dataset, views_per_sample=4)
    item = ds[0]
    expect = {
        "rgb": ((4, 3, 48, 48), torch.uint8),
        "depth": ((4, 1, 48, 48), torch.float32),
        "mask": ((4, 1, 48, 48), torch.float32),
        "view_matrix": ((4, 16), torch.float32),
        "projection_matrix": ((4, 16), torch.float32),
        "elevation_deg": ((4,), torch.float32),
        "pose": ((7,), torch.float32),
        "success": ((), torch.float32),
        "outcome": ((), torch.int64),
        "category": ((), torch.int64),
    }
    for key, (shape, dtype) in expect.items():
        assert tuple(item[key].shape) == shape and item[key].dtype == dtype, key
    assert set(torch.unique(item["mask"]).tolist()) <= {0.0, 1.0}
    assert len(ds) == sum(e["n_grasps"] for e in read_manifest(reference_dataset)["units"].values())


def test_filters(reference_dataset):
    manifest = read_manifest(reference_dataset)
    train = GraspDataset(reference_dataset, split="train", elevations=(15, 45), views_per_sample=2)
    test = GraspDataset(reference_dataset, split="test", views_per_sample=2)
    n_train = sum(e["n_grasps"] for e in manifest["units"].values() if e["split"] == "train")
    assert len(train) == n_train and len(train) + len(test) == len(GraspDataset(reference_dataset))
    for i in range(0, len(train), 7):
        assert set(train[i]["elevation_deg"].tolist()) <= {15.0, 45.0}
    novel = GraspDataset(reference_dataset, split="test", elevations=[30], views_per_sample=1)
    assert all(novel[i]["elevation_deg"].item() == 30.0 for i in range(0, len(novel), 11))
    assert len(GraspDataset(reference_dataset, category="bottle")) == len(train) + len(test)
    assert len(GraspDataset(reference_dataset, category="mug")) == 0
    with pytest.raises(ValueError, match="views_per_sample"):
        GraspDataset(reference_dataset, views_per_sample=0)


def test_items_match_the_shard_and_repeat(reference_dataset):
    ds = GraspDataset(reference_dataset, seed=3)
    index = build_index(reference_dataset)
    i = len(ds) - 1
    shard = load_shard(index.files[index.shard[i]])
    row = index.row[i]
    item = ds[i]
    np.testing.assert_allclose(item["pose"].numpy(), shard["grasps"]["pose"][row], atol=1e-6)
    assert item["success"].item() == float(shard["grasps"]["success"][row])
    assert torch.equal(ds[i]["rgb"], item["rgb"])  # same epoch, same views
    loader = torch.utils.data.DataLoader(ds, batch_size=8, num_workers=2)
    batch = next(iter(loader))
    assert tuple(batch["rgb"].shape) == (8, 4, 3, 48, 48)


def test_grasp_env_does_not_import_torch():
    code = (
        "import sys, grasp_env, grasp_env.dataset, grasp_env.dataset.reader, "
        "grasp_env.dataset.stats; from grasp_env.dataset import load_shard; "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
