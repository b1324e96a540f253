"""Agents' geometry room: what an observation shows of the object, as points and normals.

Pure numpy on top of `grasp_env.camera` (no simulator, no torch). Planners and heuristic scorers
see the object only as the observation shows it: the depth pixels under the mask, back-projected
into the world (no ground truth). `ObjectCloud.from_observation` does that once; `CloudCache`
keeps the last one so a scorer asked many times about one observation pays for it once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from grasp_env.camera import (
    cam2world_cv,
    depth_to_points_cam,
    intrinsic_cv,
    near_far,
    project_points,
)
from grasp_env.observation import (
    GEOMETRY_KEYS,
    check_observation,
    observation_key,
    require_object,
)

__all__ = ["TABLE_HEIGHT", "CloudCache", "ObjectCloud", "clears_table", "depth_points"]

TABLE_HEIGHT: float = 0.0
"""The table top is the world plane z = 0 (VRGrasp-v0 places objects at z = 0), metres."""

# Neighbouring pixels further apart in depth than this belong to different surfaces (an edge),
# so no normal is estimated across them, metres.
_EDGE_JUMP = 0.01


def depth_points(
    depth: np.ndarray, view_matrix: np.ndarray, projection_matrix: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every pixel's back-projected world point, and where the depth shows a surface.

    Args:
        depth: (H, W) metres along the optical axis.
        view_matrix: (16,) OpenGL view matrix, column-major.
        projection_matrix: (16,) OpenGL projection matrix, column-major.

    Returns:
        points (H, W, 3) float64 world, metres; valid (H, W) bool: finite, positive and in
        front of the far plane (the background reads the far plane).
    """
    height, width = depth.shape
    _, far = near_far(projection_matrix)
    valid = np.isfinite(depth) & (depth > 0.0) & (depth < far * (1.0 - 1e-4))
    pose = cam2world_cv(view_matrix)
    grid = depth_to_points_cam(depth, intrinsic_cv(projection_matrix, width, height))
    return grid @ pose[:3, :3].T + pose[:3, 3], valid


def _checked(observation: Mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    obs = check_observation(observation, GEOMETRY_KEYS)
    return obs["depth"], obs["mask"], obs["view_matrix"], obs["projection_matrix"]


def clears_table(
    poses: np.ndarray,
    corners: np.ndarray,
    clearance: float = 0.002,
    approach_clearance: float = 0.05,
) -> np.ndarray:
    """Whether the open gripper stays above the table at each pose and on its way there.

    The gripper arrives along its approach axis, so its bounding box must clear the table at
    the pose and ``approach_clearance`` back along the approach.

    Args:
        poses: (N, 7) world poses, xyz metres + quaternion xyzw.
        corners: (8, 3) the open gripper's bounding-box corners in its own frame, metres
            (`grasp_env.planning.gripper_corners`).
        clearance: Smallest gap to the table top, metres.
        approach_clearance: How far back along the approach the box must clear too, metres.

    Returns:
        (N,) bool.
    """
    from scipy.spatial.transform import Rotation

    matrices = Rotation.from_quat(poses[:, 3:]).as_matrix()  # (N, 3, 3)
    corners_z = np.einsum("nj,cj->nc", matrices[:, 2, :], corners)  # world z offsets
    lowest = poses[:, 2] + corners_z.min(axis=1)
    back = lowest - approach_clearance * matrices[:, 2, 2]
    floor = TABLE_HEIGHT + clearance
    return (lowest >= floor) & (back >= floor)


@dataclass(frozen=True)
class ObjectCloud:
    """The object as one observation shows it.

    Attributes:
        points: (M, 3) float64 world points under the mask, metres, in row-major pixel order.
        normals: (M, 3) float64 unit surface normals, world, oriented towards the camera;
            zero where no normal could be estimated (at depth edges and the mask's border).
        has_normal: (M,) bool, where `normals` is valid.
        eye: (3,) float64 the camera position, world, metres.
        depth: (H, W) float64 the observation's depth, metres along the optical axis.
        mask: (H, W) bool, where the depth shows the object.
        view_matrix: (16,) float64 OpenGL view matrix, column-major.
        projection_matrix: (16,) float64 OpenGL projection matrix, column-major.
    """

    points: np.ndarray
    normals: np.ndarray
    has_normal: np.ndarray
    eye: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    view_matrix: np.ndarray
    projection_matrix: np.ndarray

    @property
    def lower(self) -> np.ndarray:
        """(3,) the points' lower bounding-box corner, world, metres."""
        return self.points.min(axis=0)

    @property
    def upper(self) -> np.ndarray:
        """(3,) the points' upper bounding-box corner, world, metres."""
        return self.points.max(axis=0)

    @property
    def rays(self) -> np.ndarray:
        """(M, 3) unit viewing directions, from the camera through each point."""
        d = self.points - self.eye
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @classmethod
    def from_observation(cls, observation: Mapping) -> ObjectCloud:
        """Back-project the masked depth and estimate normals from neighbouring pixels.

        The normal at a pixel is the cross product of the central differences of the
        back-projected points along the image rows and columns; it is left undefined where a
        neighbour is off the mask, beyond the far plane, or more than 1 cm away in depth.

        Args:
            observation: VRGrasp-v0's observation dict (depth (H, W, 1) float32 metres, mask
                (H, W, 1) uint8, view_matrix (16,), projection_matrix (16,)).

        Returns:
            The object's cloud.

        Raises:
            ValueError: If the observation is malformed or its mask shows no object.
            TypeError: If it is not a mapping.
        """
        depth, mask, view, proj = _checked(observation)
        grid, valid = depth_points(depth, view, proj)  # (H, W, 3) world
        valid &= mask
        if not valid.any():
            require_object(observation)  # says why: no depth, an empty mask, nothing under it
            raise ValueError("the observation's mask shows no object: there is nothing to grasp")
        normals, has_normal = _grid_normals(grid, depth, valid)
        eye = cam2world_cv(view)[:3, 3]
        n = normals[valid]
        facing = np.einsum("ij,ij->i", n, eye - grid[valid])
        n = np.where(facing[:, None] < 0.0, -n, n)
        return cls(grid[valid], n, has_normal[valid], eye.copy(), depth, valid, view, proj)

    def occluded(self, points: np.ndarray, tolerance: float = 0.005) -> np.ndarray:
        """Which world points lie hidden behind the object's visible surface.

        A point is hidden (possibly inside the object) if it projects onto an object pixel and
        lies more than ``tolerance`` behind the depth seen there.

        Args:
            points: (..., 3) world points, metres.
            tolerance: Depth slack, metres.

        Returns:
            (...,) bool.
        """
        pts = np.asarray(points, dtype=np.float64)
        flat = pts.reshape(-1, 3)
        height, width = self.depth.shape
        uv, z = project_points(flat, self.view_matrix, self.projection_matrix, width, height)
        col = np.floor(uv[:, 0]).astype(np.int64)
        row = np.floor(uv[:, 1]).astype(np.int64)
        inside = (z > 0) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
        col, row = np.where(inside, col, 0), np.where(inside, row, 0)
        hidden = inside & self.mask[row, col] & (z > self.depth[row, col] + tolerance)
        return hidden.reshape(pts.shape[:-1])


def _grid_normals(
    grid: np.ndarray, depth: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normals of an organized cloud (H, W, 3) from central differences; (H, W, 3), (H, W)."""
    normals = np.zeros_like(grid)
    ok = np.zeros(valid.shape, dtype=bool)
    inner = (slice(1, -1), slice(1, -1))
    du = grid[1:-1, 2:] - grid[1:-1, :-2]
    dv = grid[2:, 1:-1] - grid[:-2, 1:-1]
    neighbours = (
        valid[1:-1, 2:] & valid[1:-1, :-2] & valid[2:, 1:-1] & valid[:-2, 1:-1] & valid[inner]
    )
    centre = depth[inner]
    for other in (depth[1:-1, 2:], depth[1:-1, :-2], depth[2:, 1:-1], depth[:-2, 1:-1]):
        neighbours &= np.abs(other - centre) < _EDGE_JUMP
    cross = np.cross(du, dv)
    norm = np.linalg.norm(cross, axis=-1)
    good = neighbours & (norm > 1e-12)
    normals[inner] = np.where(good[..., None], cross / np.maximum(norm, 1e-12)[..., None], 0.0)
    ok[inner] = good
    return normals, ok


class CloudCache:
    """The `ObjectCloud` of the last observation seen (keyed by its depth, mask and matrices)."""

    def __init__(self) -> None:
        self._key: bytes | None = None
        self._cloud: ObjectCloud | None = None

    def get(self, observation: Mapping) -> ObjectCloud:
        """The observation's cloud, computed once per distinct observation."""
        key = observation_key(check_observation(observation, GEOMETRY_KEYS), GEOMETRY_KEYS)
        if key != self._key or self._cloud is None:
            self._cloud = ObjectCloud.from_observation(observation)
            self._key = key
        return self._cloud
