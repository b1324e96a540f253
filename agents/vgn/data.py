"""VGN's training samples from a clutter dataset: one view's TSDF and its scene's labelled grasps.

A clutter shard (`grasp_env.dataset.clutter`) holds per scene several views and every grasp
labelled by a trial in that scene. A sample is one view: its TSDF (`fuse_tsdf`, from its depth,
with depth noise drawn afresh when asked) and the scene's grasps whose centre falls inside the
volume, as voxel indices with their label (``success``: exactly one object held), orientation
and pre-grasp opening. VGN learns from such labels at the voxels they fall in and nowhere else.

Augmentation turns a sample about the world's z axis by a quarter turn k times (k drawn per
sample): the volume is centred on the workspace's axis, so the TSDF's voxels, the grasps'
voxels and their orientations turn exactly, without resampling. (A mirror would make a
left-handed gripper: it is not used.)

Which units train and which validate is decided by the unit id (`split_units`), so a
scene's views never fall on both sides.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from agents.vgn.tsdf import TSDF, fuse_tsdf
from grasp_env.dataset.storage import load_shard, read_manifest, shard_file
from grasp_env.depth_noise import DepthNoise, apply_depth_noise

__all__ = ["VGNSample", "rotate_sample", "sample_views", "split_units", "view_sample"]


@dataclass(frozen=True)
class VGNSample:
    """One view's TSDF and the grasps of its scene inside the volume (G of them).

    Attributes:
        tsdf: (R, R, R) float32 TSDF values (`TSDF.values`).
        voxels: (G, 3) int64 voxel index of each grasp's centre.
        success: (G,) bool labels.
        quaternions: (G, 4) float32 gripper orientations, xyzw, world.
        widths: (G,) float32 pre-grasp openings, metres.
    """

    tsdf: np.ndarray
    voxels: np.ndarray
    success: np.ndarray
    quaternions: np.ndarray
    widths: np.ndarray

    def __len__(self) -> int:
        return int(len(self.success))


def split_units(unit_ids: Sequence[int], every: int = 10) -> tuple[list[int], list[int]]:
    """(training, validation) unit ids: every `every`-th unit (id % every == every - 1) validates.

    Raises:
        ValueError: for `every` under 2.
    """
    if int(every) < 2:
        raise ValueError(f"every must be at least 2 (one unit in `every` validates), got {every}")
    ids = sorted(int(u) for u in unit_ids)
    validation = [u for u in ids if u % every == every - 1]
    return [u for u in ids if u % every != every - 1], validation


def view_sample(
    shard: dict,
    view: int,
    noise: DepthNoise | None = None,
    rng: np.random.Generator | None = None,
) -> VGNSample:
    """The sample of one view of a loaded clutter shard (`load_shard(..., images=True)`).

    Args:
        shard: The shard's groups.
        view: The view's row in ``/views``.
        noise: Depth noise to apply before fusing (None: the rendered depth).
        rng: The noise's generator (required with `noise`).

    Raises:
        ValueError: a shard without clutter grasps (``/grasps/target``), a view out of range,
            or noise without a generator.
    """
    views, grasps = shard["views"], shard["grasps"]
    if "target" not in grasps:
        raise ValueError(
            "not a clutter shard: its /grasps has no 'target' (a single-object shard?)"
        )
    if not 0 <= int(view) < len(views["scene"]):
        raise ValueError(f"view {view} is out of range: the shard has {len(views['scene'])}")
    depth = views["depth"][view]
    projection = views["projection_matrix"][view]
    if noise is not None:
        if rng is None:
            raise ValueError("depth noise needs its generator: pass rng")
        depth = apply_depth_noise(depth, projection, noise, rng)
    tsdf = fuse_tsdf(depth, views["view_matrix"][view], projection)
    rows = np.flatnonzero(grasps["scene"] == views["scene"][view])
    return _labels(tsdf, grasps, rows)


def _labels(tsdf: TSDF, grasps: dict, rows: np.ndarray) -> VGNSample:
    poses = grasps["pose"][rows]
    index = tsdf.index_of(poses[:, :3])
    inside = index[:, 0] >= 0
    return VGNSample(
        tsdf=tsdf.values,
        voxels=index[inside],
        success=grasps["success"][rows][inside].astype(bool),
        quaternions=poses[inside, 3:].astype(np.float32),
        widths=grasps["preshape_opening_m"][rows][inside].astype(np.float32),
    )


def rotate_sample(sample: VGNSample, quarter_turns: int) -> VGNSample:
    """The sample turned about the world z axis by ``quarter_turns`` x 90 degrees (module doc).

    The volume's x, y extent must be centred on the z axis (the default volume is).
    """
    k = int(quarter_turns) % 4
    if k == 0:
        return sample
    r = sample.tsdf.shape[0]
    # np.rot90 over axes (0, 1) takes voxel (i, j) to (r - 1 - j, i): a turn by +90 degrees
    tsdf = np.ascontiguousarray(np.rot90(sample.tsdf, k, axes=(0, 1)))
    i, j, z = sample.voxels.T.copy()
    for _ in range(k):
        i, j = r - 1 - j, i
    turn = Rotation.from_euler("z", 90.0 * k, degrees=True)
    quaternions = (turn * Rotation.from_quat(sample.quaternions)).as_quat().astype(np.float32)
    return VGNSample(
        tsdf=tsdf,
        voxels=np.stack([i, j, z], axis=1),
        success=sample.success,
        quaternions=quaternions,
        widths=sample.widths,
    )


def sample_views(
    root: str | os.PathLike,
    unit_ids: Sequence[int] | None = None,
) -> Iterator[tuple[int, dict, int]]:
    """(unit id, shard, view) for every view of a clutter dataset's units, in unit order.

    Each shard is read once, whole, and its digest checked (`load_shard`).

    Args:
        root: The dataset folder.
        unit_ids: Only these units (default: every finished one).
    """
    root = pathlib.Path(root)
    manifest = read_manifest(root)
    units = manifest["units"]
    chosen = sorted(int(u) for u in units) if unit_ids is None else sorted(int(u) for u in unit_ids)
    for unit in chosen:
        entry = units.get(str(unit))
        if entry is None:
            raise ValueError(f"unit {unit} is not in {root}'s manifest")
        shard = load_shard(root / shard_file(entry))
        for view in range(len(shard["views"]["scene"])):
            yield unit, shard, view
