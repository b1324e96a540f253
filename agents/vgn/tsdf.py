"""A truncated signed distance volume over the clutter workspace, fused from one depth image.

VGN (Breyer et al., CoRL 2020) reads grasps off a TSDF of 40^3 voxels over a 30 cm workspace.
Ours is fused from the single depth image a VRGraspClutter-v0 observation (or a real frame's,
`critic.observation_from_rgbd`) holds, projectively: a voxel's signed distance is the measured
depth at the pixel its centre projects to minus the centre's own depth along the optical axis,
positive in front of the surface. Divided by the truncation distance and clipped, it lies in
[-1, 1]: 1 in free space, 0 on the surface, -1 a truncation behind it.

With one view most of the volume is not seen: voxels behind the surface by more than the
truncation, outside the image, or behind a pixel without depth. They hold -1, as solid as
what was seen just behind a surface, so that a planner treats what it cannot see as
something it could hit; `TSDF.observed` tells them apart. A pixel without depth is 0,
non-finite or at the far plane: `grasp_env.depth_noise` reads its holes as the far plane, as
the renderer reads the background, and a hole says nothing about the space along its ray.

The volume's axes are world x, y, z (``values[i, j, k]`` is the voxel whose centre is
``lower + (i + 0.5, j + 0.5, k + 0.5) * voxel_size``). By default it spans the clutter
workspace (x, y in [-15, 15] cm) from 1.5 cm under the table plane, so the table is in it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grasp_env.camera import near_far, project_points
from grasp_env.envs.clutter_v0 import WORKSPACE_HALF_SIDE

__all__ = [
    "RESOLUTION",
    "TRUNCATION_VOXELS",
    "VOLUME_LOWER",
    "VOLUME_SIZE",
    "TSDF",
    "fuse_tsdf",
]

RESOLUTION = 40  # voxels a side (VGN's)
VOLUME_SIZE = 2 * WORKSPACE_HALF_SIDE  # metres a side: 7.5 mm voxels
VOLUME_LOWER = (-WORKSPACE_HALF_SIDE, -WORKSPACE_HALF_SIDE, -0.015)  # metres, world
TRUNCATION_VOXELS = 4.0  # the truncation distance, in voxels (VGN's)
_FAR_MARGIN = 1e-3  # a depth within this fraction of the far plane is no reading


@dataclass(frozen=True)
class TSDF:
    """A fused volume (`fuse_tsdf`).

    Attributes:
        values: (R, R, R) float32 in [-1, 1], indexed along world x, y, z (module doc).
        observed: (R, R, R) bool: the voxel was seen (in front of the surface, or behind it by
            at most the truncation).
        lower: (3,) float64 world position of the volume's lower corner, metres.
        voxel_size: The voxel's side, metres.
        truncation: The truncation distance, metres.
    """

    values: np.ndarray
    observed: np.ndarray
    lower: np.ndarray
    voxel_size: float
    truncation: float

    @property
    def resolution(self) -> int:
        """Voxels a side."""
        return int(self.values.shape[0])

    def centers(self) -> np.ndarray:
        """(R, R, R, 3) float64 world centres of the voxels, metres."""
        return voxel_centers(self.lower, self.voxel_size, self.resolution)

    def center_of(self, index: np.ndarray) -> np.ndarray:
        """(N, 3) float64 world centres of voxel indices (N, 3), metres (`index_of` inverted)."""
        index = np.asarray(index, dtype=np.float64).reshape(-1, 3)
        return np.asarray(self.lower, dtype=np.float64) + (index + 0.5) * self.voxel_size

    def index_of(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) int64 voxel indices of world points (N, 3), metres; outside: -1 rows."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        index = np.floor((points - self.lower) / self.voxel_size).astype(np.int64)
        inside = np.all((index >= 0) & (index < self.resolution), axis=1)
        index[~inside] = -1
        return index


def voxel_centers(lower: Sequence[float], voxel_size: float, resolution: int) -> np.ndarray:
    """(R, R, R, 3) float64 world centres of a cubic grid's voxels, metres, axes x, y, z."""
    steps = (np.arange(resolution) + 0.5) * voxel_size
    grid = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1)
    return grid + np.asarray(lower, dtype=np.float64)


def fuse_tsdf(
    depth: np.ndarray,
    view_matrix: Sequence[float] | np.ndarray,
    projection_matrix: Sequence[float] | np.ndarray,
    *,
    resolution: int = RESOLUTION,
    size: float = VOLUME_SIZE,
    lower: Sequence[float] = VOLUME_LOWER,
    truncation_voxels: float = TRUNCATION_VOXELS,
) -> TSDF:
    """Fuse one depth image into a TSDF volume.

    Args:
        depth: (H, W) or (H, W, 1) metres along the optical axis; 0, non-finite or the far
            plane where the sensor gave nothing.
        view_matrix: (16,) the camera's OpenGL view matrix, column-major.
        projection_matrix: (16,) its OpenGL projection matrix, column-major.
        resolution: Voxels a side.
        size: The volume's side, metres.
        lower: (3,) its lower corner, world, metres.
        truncation_voxels: The truncation distance, in voxels.

    Returns:
        The volume.

    Raises:
        ValueError: a depth image that is not 2-D (or (H, W, 1)), or a non-positive size,
            resolution or truncation.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[..., 0]
    if depth.ndim != 2 or min(depth.shape) == 0:
        raise ValueError(f"depth must be an (H, W) or (H, W, 1) image, got shape {depth.shape}")
    if int(resolution) < 1 or not size > 0 or not truncation_voxels > 0:
        raise ValueError(
            "resolution, size and truncation_voxels must be positive, got "
            f"{resolution}, {size}, {truncation_voxels}"
        )
    lower = np.asarray(lower, dtype=np.float64)
    if lower.shape != (3,) or not np.all(np.isfinite(lower)):
        raise ValueError(f"lower must be a finite (3,) point, got {lower}")
    resolution = int(resolution)
    voxel = float(size) / resolution
    truncation = truncation_voxels * voxel
    height, width = depth.shape
    centers = voxel_centers(lower, voxel, resolution).reshape(-1, 3)
    uv, z = project_points(centers, view_matrix, projection_matrix, width, height)
    col = np.floor(uv[:, 0]).astype(np.int64)
    row = np.floor(uv[:, 1]).astype(np.int64)
    in_image = (z > 0) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    measured = np.full(len(centers), np.nan)
    measured[in_image] = depth[row[in_image], col[in_image]]
    _, far = near_far(projection_matrix)
    valid = in_image & np.isfinite(measured) & (measured > 0)
    valid &= ~(measured >= far * (1.0 - _FAR_MARGIN))  # a hole, or nothing in range
    sdf = measured - z
    observed = valid & (sdf >= -truncation)
    values = np.full(len(centers), -1.0)
    values[observed] = np.clip(sdf[observed] / truncation, -1.0, 1.0)
    shape = (resolution,) * 3
    return TSDF(
        values=values.reshape(shape).astype(np.float32),
        observed=observed.reshape(shape),
        lower=lower,
        voxel_size=voxel,
        truncation=truncation,
    )
