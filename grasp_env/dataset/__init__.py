"""The VRGrasp-101 dataset: demonstrator, augmentation, generation (local / Ray), shards, reader.

Importing this package never imports torch or pybullet; `GraspDataset` (torch) and the generator
(pybullet, through `grasp_env.sim`) load what they need when first used.

    from grasp_env.dataset import generate_dataset, verify_dataset, GraspDataset
    generate_dataset("small", "data/small", workers=2)
    reshoot_dataset("data/small", "data/small-cams")  # the same labels under random cameras
    ds = GraspDataset("data/small", split="train", elevations=(15, 45))
"""

from grasp_env.dataset.presets import DatasetPreset, load_preset
from grasp_env.dataset.storage import CorruptShardError, load_shard
from grasp_env.dataset.units import WorkUnit, plan_units

__all__ = [
    "CorruptShardError",
    "DatasetPreset",
    "GraspDataset",
    "WorkUnit",
    "generate_dataset",
    "load_preset",
    "load_shard",
    "plan_units",
    "reshoot_dataset",
    "verify_dataset",
]


def __getattr__(name: str):
    if name == "GraspDataset":
        from grasp_env.dataset import reader

        return reader.GraspDataset
    if name in ("generate_dataset", "reshoot_dataset"):
        from grasp_env.dataset import runner

        return getattr(runner, name)
    if name == "verify_dataset":
        from grasp_env.dataset.verify import verify_dataset

        return verify_dataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
