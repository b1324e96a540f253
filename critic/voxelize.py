"""Ground-truth occupancy room: an object's true mesh voxelized into the critic's grid (numpy).

For evaluation and tests only (the critic itself never sees a mesh). The mesh is posed in the
world, its surface sampled densely into a grid `supersample` times finer than the target,
the enclosed interior filled (`scipy.ndimage.binary_fill_holes`), and each target voxel gets
the fraction of its fine cells that are occupied. Thin walls (4 mm in a 1 cm voxel) thus read
about 0.4; `TRUE_OCCUPIED` is the fraction above which evaluation counts a voxel as occupied.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial.transform import Rotation

from critic.grid import RESOLUTION, SIZE_M, grid_lower

__all__ = ["TRUE_OCCUPIED", "voxelize_mesh", "voxelize_object"]

TRUE_OCCUPIED: float = 0.25
"""A true voxel counts as occupied when at least this fraction of it is inside the object."""


def voxelize_mesh(
    mesh: trimesh.Trimesh,
    placement: np.ndarray,
    resolution: int = RESOLUTION,
    supersample: int = 4,
    surface_samples: int | None = None,
    seed: int = 0,
) -> np.ndarray:
    """Fractional occupancy of a world-frame mesh in the grid of a placement point.

    Args:
        mesh: The mesh, world frame, metres.
        placement: (3,) the placement point the grid is centred on, metres.
        resolution: Voxels per side of the 0.32 m cube (32 for the critic's grid; finer
            grids test the projection layer without quantization).
        supersample: Fine cells per voxel side.
        surface_samples: Surface points sampled to mark the fine cells; None: 24 per fine
            cell of surface area (gaps in the marked shell would stop the fill).
        seed: Seed of the surface sampling.

    Returns:
        (R, R, R) float32 in [0, 1], ``[i, j, k]`` along world x, y, z.
    """
    n = resolution * supersample
    pitch = SIZE_M / n
    lower = grid_lower(np.asarray(placement, np.float64).reshape(3))
    if surface_samples is None:
        surface_samples = int(min(max(24 * mesh.area / pitch**2, 100_000), 4_000_000))
    points, _ = trimesh.sample.sample_surface(mesh, surface_samples, seed=seed)
    index = np.floor((points - lower) / pitch).astype(np.int64)
    keep = np.all((index >= 0) & (index < n), axis=1)
    fine = np.zeros((n, n, n), bool)
    fine[tuple(index[keep].T)] = True
    fine = ndimage.binary_fill_holes(fine)
    shape = (resolution, supersample) * 3
    return fine.reshape(shape).mean(axis=(1, 3, 5)).astype(np.float32)


def voxelize_object(
    name: str, object_pose: np.ndarray, placement: np.ndarray, resolution: int = RESOLUTION
) -> np.ndarray:
    """`voxelize_mesh` of a catalogued object at a world pose.

    Args:
        name: Object name (``"mug_03"``).
        object_pose: (7,) its settled pose, world xyz metres + quaternion xyzw.
        placement: (3,) the grid's placement point, metres.
        resolution: Voxels per side.

    Returns:
        (R, R, R) float32 occupancy fractions.
    """
    from grasp_env import load_mesh

    mesh = load_mesh(name)
    pose = np.asarray(object_pose, np.float64)
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_quat(pose[3:]).as_matrix()
    transform[:3, 3] = pose[:3]
    mesh.apply_transform(transform)
    return voxelize_mesh(mesh, placement, resolution)
