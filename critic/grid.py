"""The voxel grid room: where the critic's 32^3 occupancy lives in the world (numpy + torch).

The one owner of the grid's geometry; nothing else in the package hard-codes it. The grid is a
world-aligned cube of `SIZE_M` = 0.32 m split into `RESOLUTION` = 32 voxels of 1 cm per side,
its bottom `BELOW_TABLE_M` = 1 cm below the table top (z = 0) and centred horizontally on the
object's placement point, so the tallest bottle (28.8 cm) and the widest plate (25.7 cm) fit
with the placement jitter. It does not move with the camera: the same object gives the same
grid from every viewpoint, as in the paper.

The critic finds the grid from the observation alone. The camera aims at the placement point
raised by `CameraConfig.target_height`, so the optical axis meets the plane
``z = target_height`` exactly at the aim point; subtracting the height gives the placement
point, for every elevation and distance (`placement_from_view`).

Array conventions: a voxel array ``occupancy[i, j, k]`` is the voxel at world
``x = lower_x + (i + 0.5) * VOXEL_M`` (likewise j for y, k for z); as a torch tensor it is
``(B, C, X, Y, Z)``. `torch.nn.functional.grid_sample` reads ``(x, y, z)`` sample coordinates
as (W, H, D), i.e. (k, j, i), so `sample_coords` returns them in the order (z, y, x),
normalized to [-1, 1] over the cube's outer faces (``align_corners=False``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from grasp_env.camera import CameraConfig, cam2world_gl

__all__ = [
    "BELOW_TABLE_M",
    "RESOLUTION",
    "SIZE_M",
    "VOXEL_M",
    "grid_lower",
    "placement_from_view",
    "sample_coords",
    "voxel_centers",
]

SIZE_M: float = 0.32
"""Side of the cube, metres."""
RESOLUTION: int = 32
"""Voxels per side."""
VOXEL_M: float = SIZE_M / RESOLUTION
"""Side of one voxel, metres (1 cm)."""
BELOW_TABLE_M: float = 0.01
"""How far the grid's bottom face lies below the table top, metres."""


def placement_from_view(
    view_matrix: Sequence[float] | np.ndarray, target_height: float | None = None
) -> np.ndarray:
    """The object's placement point, found from the camera alone.

    Args:
        view_matrix ((16,) or (B, 16) float): pybullet/OpenGL view matrices, column-major.
        target_height (float, optional): How far above the placement point the camera aims,
            metres. Defaults to ``CameraConfig().target_height``.

    Returns:
        (3,) or (B, 3) float64: The placement point (z = 0), world, metres.

    Raises:
        ValueError: for a camera whose optical axis is (nearly) parallel to the table.
    """
    height = CameraConfig().target_height if target_height is None else float(target_height)
    views = np.asarray(view_matrix, dtype=np.float64)
    single = views.ndim == 1
    views = views.reshape(-1, 16)
    out = np.empty((len(views), 3))
    for b, view in enumerate(views):
        c2w = cam2world_gl(view)
        eye, axis = c2w[:3, 3], -c2w[:3, 2]  # OpenGL cameras look down -z
        if abs(axis[2]) < 1e-6:
            raise ValueError(
                "the camera's optical axis is parallel to the table; the grid is found where "
                f"it meets z = {height} m (the camera must look down at the object)"
            )
        t = (height - eye[2]) / axis[2]
        out[b] = eye + t * axis
        out[b, 2] = 0.0
    return out[0] if single else out


def grid_lower(placement: np.ndarray) -> np.ndarray:
    """The grid's lower corner for a placement point.

    Args:
        placement ((3,) or (B, 3) float): Placement points, world, metres (z is ignored).

    Returns:
        (3,) or (B, 3) float64: The corner with the smallest x, y, z, world, metres.
    """
    placement = np.asarray(placement, dtype=np.float64)
    lower = placement.copy()
    lower[..., :2] = placement[..., :2] - SIZE_M / 2.0
    lower[..., 2] = -BELOW_TABLE_M
    return lower


def voxel_centers(placement: np.ndarray) -> np.ndarray:
    """World coordinates of every voxel centre.

    Args:
        placement ((3,) float): The placement point, world, metres.

    Returns:
        (32, 32, 32, 3) float64: ``centers[i, j, k]`` is voxel (i, j, k)'s centre, metres.
    """
    lower = grid_lower(np.asarray(placement, dtype=np.float64).reshape(3))
    ticks = (np.arange(RESOLUTION) + 0.5) * VOXEL_M
    gx, gy, gz = np.meshgrid(ticks, ticks, ticks, indexing="ij")
    return np.stack([gx, gy, gz], axis=-1) + lower


def sample_coords(points, lower):
    """World points to `grid_sample` coordinates of the grid (torch).

    Args:
        points ((B, ..., 3) torch.Tensor): World points, metres.
        lower ((B, 3) torch.Tensor): Each sample's grid lower corner (`grid_lower`), metres.

    Returns:
        (B, ..., 3) torch.Tensor: Coordinates in [-1, 1] inside the cube, ordered (z, y, x)
        as `grid_sample` reads them for a ``(B, C, X, Y, Z)`` volume.
    """
    shape = (lower.shape[0],) + (1,) * (points.dim() - 2) + (3,)
    normalized = (points - lower.reshape(shape)) * (2.0 / SIZE_M) - 1.0
    return normalized.flip(-1)
