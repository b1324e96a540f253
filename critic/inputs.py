"""The critic's input room: images, cameras, grasp poses and the lifted depth, as tensors (torch).

Learning-free conversions shared by the networks, training and the public critic, so each is
written once:

- `image_input`: RGB, depth and mask of the 64 x 64 views as the 5-channel network input;
- `camera_input`: the camera as 12 numbers (world-to-camera rotation, eye relative to the
  grid's placement point), which the encoders need because the grid does not move with it;
- `lift_depth`: the depth image back-projected into the grid (a truncated signed distance
  along each voxel's camera ray, the silhouette at the voxel's pixel, whether the voxel is in
  view), the observation's own geometry handed to the shape decoder;
- `pose_input`: a grasp pose as 18 numbers (camera frame and world frame);
- `crop_points`: the jaw-aligned sample points of the local shape feature, world frame.

Grasp rotations are (N, 3, 3) matrices whose columns are the gripper's x, y (closing) and z
(approach) axes in the world, computed from quaternions with scipy (`pose_rotations`).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial.transform import Rotation

from critic.grid import RESOLUTION, VOXEL_M
from critic.projection import _unflatten, camera_pose

__all__ = [
    "CROP_EXTENT_M",
    "CROP_SHAPE",
    "camera_input",
    "crop_points",
    "image_input",
    "lift_depth",
    "pose_input",
    "pose_rotations",
]

CROP_SHAPE: tuple[int, int, int] = (4, 8, 6)
"""Sample points of the local crop along the gripper's x, y (closing) and z (approach)."""
CROP_EXTENT_M: tuple[float, float, float] = (0.024, 0.12, 0.08)
"""Size of the jaw-aligned box, metres: the finger width, the open jaws plus their thickness,
and from 4.5 cm behind the pads' centre (the palm) to 3.5 cm beyond it."""
CROP_CENTER_Z_M: float = -0.005
"""Where along the approach axis the box is centred, gripper frame, metres."""
TRUNCATION_M: float = 0.02
"""Truncation of the lifted signed distance, metres."""


def pose_rotations(quaternion_xyzw: np.ndarray) -> np.ndarray:
    """Quaternions to rotation matrices (scipy).

    Args:
        quaternion_xyzw: (N, 4) unit quaternions, xyzw.

    Returns:
        (N, 3, 3) float32: columns are the gripper's x, y (closing), z (approach) axes, world.
    """
    return (
        Rotation.from_quat(np.asarray(quaternion_xyzw, np.float64)).as_matrix().astype(np.float32)
    )


def camera_input(view_matrix: torch.Tensor, placement: torch.Tensor) -> torch.Tensor:
    """The camera as the encoders see it.

    Args:
        view_matrix: (B, 16) float32, OpenGL, column-major.
        placement: (B, 3) float32, the grid's placement point, metres.

    Returns:
        (B, 12) float32: the world-to-camera rotation (9) and the eye relative to the
        placement point in units of 0.5 m (3).
    """
    eye, rotation = camera_pose(view_matrix)
    return torch.cat([rotation.flatten(-2), (eye - placement) / 0.5], dim=-1)


def image_input(
    rgb: torch.Tensor,
    depth: torch.Tensor,
    mask: torch.Tensor,
    view_matrix: torch.Tensor,
    placement: torch.Tensor,
) -> torch.Tensor:
    """The 5-channel image the encoders read.

    Args:
        rgb: (B, 3, h, w) uint8.
        depth: (B, h, w) float, metres along the optical axis.
        mask: (B, h, w) {0, 1}.
        view_matrix: (B, 16) float32, OpenGL, column-major.
        placement: (B, 3) float32, metres.

    Returns:
        (B, 5, h, w) float32: RGB in [-0.5, 0.5]; the object's depth relative to the
        placement point's depth, in units of 10 cm (0 off the object); the mask.
    """
    eye, rotation = camera_pose(view_matrix)
    centre_depth = -(rotation @ (placement - eye)[..., None])[..., 2, 0]  # optical-axis depth
    m = mask.to(torch.float32)
    rel = (depth.to(torch.float32) - centre_depth[:, None, None]) / 0.1
    return torch.cat([rgb.to(torch.float32) / 255.0 - 0.5, (rel * m)[:, None], m[:, None]], dim=1)


def _voxel_grid_points(lower: torch.Tensor) -> torch.Tensor:
    ticks = (torch.arange(RESOLUTION, dtype=torch.float32) + 0.5) * VOXEL_M
    gx, gy, gz = torch.meshgrid(ticks, ticks, ticks, indexing="ij")
    centres = torch.stack([gx, gy, gz], dim=-1)  # (X, Y, Z, 3)
    return centres[None] + lower[:, None, None, None, :]


def lift_depth(
    depth: torch.Tensor,
    mask: torch.Tensor,
    view_matrix: torch.Tensor,
    projection_matrix: torch.Tensor,
    lower: torch.Tensor,
    width: int,
    height: int,
    stride: int = 2,
    offset: int = 1,
) -> torch.Tensor:
    """Back-project a depth image into the grid: what the view says about every voxel.

    Args:
        depth: (B, h, w) float, metres, pixels ``stride * i + offset`` of the camera's image.
        mask: (B, h, w) {0, 1}, same pixels.
        view_matrix: (B, 16) float32, OpenGL, column-major.
        projection_matrix: (B, 16) float32, same.
        lower: (B, 3) float32, the grid's lower corner, metres.
        width: Width of the camera's full image, pixels.
        height: Height of the camera's full image, pixels.
        stride: Subsampling of `depth` in the full image.
        offset: Which pixel of each block `depth` keeps.

    Returns:
        (B, 3, 32, 32, 32) float32: the voxel's depth minus the observed depth at its pixel,
        over `TRUNCATION_M`, clamped to [-1, 1] (-1: seen to be empty, about 0: on the seen
        surface, 1: hidden behind it); the mask at its pixel; 1 where the voxel is in view.
    """
    b = depth.shape[0]
    points = _voxel_grid_points(lower.to(torch.float32)).reshape(b, -1, 3)
    view = _unflatten(view_matrix.to(torch.float32))
    proj = _unflatten(projection_matrix.to(torch.float32))
    cam = points @ view[:, :3, :3].transpose(1, 2) + view[:, None, :3, 3]
    z = -cam[..., 2].clamp(max=-1e-4)  # depth along the optical axis
    x_ndc = (proj[:, None, 0, 0] * cam[..., 0] + proj[:, None, 0, 2] * cam[..., 2]) / z
    y_ndc = (proj[:, None, 1, 1] * cam[..., 1] + proj[:, None, 1, 2] * cam[..., 2]) / z
    u = (x_ndc + 1.0) * 0.5 * width  # continuous pixel coordinates of the full image
    v = (1.0 - y_ndc) * 0.5 * height
    h, w = depth.shape[1:]
    # Array pixel j holds full-image pixel stride * j + offset, centred at stride * j + offset
    # + 0.5; grid_sample's (align_corners=False) normalized coordinate of array pixel j's
    # centre is (j + 0.5) * 2 / w - 1.
    gx = ((u - offset - 0.5) / stride + 0.5) * (2.0 / w) - 1.0
    gy = ((v - offset - 0.5) / stride + 0.5) * (2.0 / h) - 1.0
    coords = torch.stack([gx, gy], dim=-1)[:, :, None, :]  # (B, P, 1, 2)
    images = torch.stack([depth.to(torch.float32), mask.to(torch.float32)], dim=1)
    sampled = F.grid_sample(images, coords, mode="nearest", align_corners=False)[..., 0]
    seen_depth, seen_mask = sampled[:, 0], sampled[:, 1]
    in_view = ((gx.abs() <= 1.0) & (gy.abs() <= 1.0)).to(torch.float32)
    sdf = ((z - seen_depth) / TRUNCATION_M).clamp(-1.0, 1.0) * in_view + (1.0 - in_view)
    lifted = torch.stack([sdf, seen_mask * in_view, in_view], dim=1)
    return lifted.reshape(b, 3, RESOLUTION, RESOLUTION, RESOLUTION)


def pose_input(
    position: torch.Tensor,
    rotation: torch.Tensor,
    view_matrix: torch.Tensor,
    placement: torch.Tensor,
) -> torch.Tensor:
    """A grasp pose as the outcome networks read it.

    Args:
        position: (B, N, 3) gripper origin, world, metres.
        rotation: (B, N, 3, 3) gripper axes as columns, world.
        view_matrix: (B, 16) float32, the camera of each row.
        placement: (B, 3) float32, the grid's placement point, metres.

    Returns:
        (B, N, 18) float32: position in the OpenGL camera frame relative to the placement
        point's image (units of 10 cm), the closing and approach axes in the camera frame;
        position relative to the placement point (units of 10 cm), closing and approach axes
        in the world.
    """
    eye, cam_r = camera_pose(view_matrix)
    rel = position - placement[:, None, :]
    rel_cam = rel @ cam_r.transpose(1, 2)
    axes_world = rotation[..., :, 1:].transpose(-1, -2).flatten(-2)  # y then z, (B, N, 6)
    axes_cam = (cam_r[:, None] @ rotation[..., :, 1:]).transpose(-1, -2).flatten(-2)
    return torch.cat([rel_cam / 0.1, axes_cam, rel / 0.1, axes_world], dim=-1)


def crop_points(position: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """World coordinates of the local crop's sample points.

    Args:
        position: (..., 3) gripper origin, world, metres.
        rotation: (..., 3, 3) gripper axes as columns, world.

    Returns:
        (..., 4, 8, 6, 3) float32: cell centres of the jaw-aligned box (`CROP_SHAPE`,
        `CROP_EXTENT_M`), world, metres.
    """
    axes = []
    for n, extent in zip(CROP_SHAPE, CROP_EXTENT_M, strict=True):
        axes.append(((torch.arange(n, dtype=torch.float32) + 0.5) / n - 0.5) * extent)
    gx, gy, gz = torch.meshgrid(*axes, indexing="ij")
    local = torch.stack([gx, gy, gz + CROP_CENTER_Z_M], dim=-1)  # (4, 8, 6, 3) gripper frame
    world = torch.einsum("...ij,abcj->...abci", rotation, local)
    return world + position[..., None, None, None, :]


def view_batch(
    rgb: torch.Tensor,
    depth: torch.Tensor,
    mask: torch.Tensor,
    view_matrix: torch.Tensor,
    projection_matrix: torch.Tensor,
    width: int,
    height: int,
) -> dict[str, torch.Tensor]:
    """Everything the networks need from a batch of 64 x 64 views, computed once per view.

    Args:
        rgb: (B, 3, 64, 64) uint8.
        depth: (B, 64, 64) float, metres (pixels ``2 i + 1`` of the camera's image).
        mask: (B, 64, 64) {0, 1}.
        view_matrix: (B, 16) float32, the camera's OpenGL view matrix.
        projection_matrix: (B, 16) float32.
        width: The camera's full image width, pixels.
        height: The camera's full image height, pixels.

    Returns:
        {"image": (B, 5, 64, 64), "camera": (B, 12), "lifted": (B, 3, 32, 32, 32),
        "placement": (B, 3), "lower": (B, 3), "view_matrix": (B, 16)}, float32.
    """
    from critic.grid import grid_lower, placement_from_view

    view_matrix = view_matrix.to(torch.float32)
    placement_np = placement_from_view(view_matrix.numpy().astype(np.float64))
    placement = torch.from_numpy(placement_np.reshape(-1, 3).astype(np.float32))
    lower = torch.from_numpy(grid_lower(placement_np).reshape(-1, 3).astype(np.float32))
    return {
        "image": image_input(rgb, depth, mask, view_matrix, placement),
        "camera": camera_input(view_matrix, placement),
        "lifted": lift_depth(depth, mask, view_matrix, projection_matrix, lower, width, height),
        "placement": placement,
        "lower": lower,
        "view_matrix": view_matrix,
    }


def pose_batch(
    position: torch.Tensor,
    rotation: torch.Tensor,
    views: dict[str, torch.Tensor],
    with_crop: bool = True,
) -> dict[str, torch.Tensor]:
    """The per-pose inputs of the outcome networks.

    Args:
        position: (B, N, 3) gripper origins, world, metres.
        rotation: (B, N, 3, 3) gripper axes as columns, world (`pose_rotations`).
        views: `view_batch` of the B views the poses are scored from.
        with_crop: Also the crop coordinates (only the geometry-aware network reads them).

    Returns:
        {"pose": (B, N, 18), "crop": (B, N, 4, 8, 6, 3) `grid_sample` coordinates}.
    """
    from critic.grid import sample_coords

    pose = pose_input(position, rotation, views["view_matrix"], views["placement"])
    if not with_crop:
        return {"pose": pose}
    points = crop_points(position, rotation)
    b = position.shape[0]
    crop = sample_coords(points.reshape(b, -1, 3), views["lower"]).reshape(points.shape)
    return {"pose": pose, "crop": crop}
