"""The critic's input room: observations, cameras and grasp poses as network inputs (torch).

Learning-free conversions shared by the networks, training and the public critic, each written
once. Per view (`view_batch`, once per image):

- `prepare_views`: the camera's 128 x 128 images reduced to the networks' 64 x 64;
- `image_input`: RGB, depth and mask as the 5-channel network input;
- `camera_input`: the camera as 12 numbers (world-to-camera rotation, eye relative to the
  grid's placement point), which the encoders need because the grid does not move with it;
- `lift_depth`: the depth image back-projected into the grid (a truncated signed distance
  along each voxel's camera ray, the silhouette at the voxel's pixel, whether the voxel is in
  view), the observation's own geometry handed to the shape decoder.

Per pose (the outcome networks call these themselves, `critic.models`):

- `pose_input`: a grasp pose as 18 numbers (camera frame and world frame);
- `crop_points`: the jaw-aligned sample points of the local shape feature, world frame, in a
  box (`CropBox`) sized from the gripper the critic is trained for.

Camera geometry comes from `critic.camera`, the grid from `critic.grid`. Grasp rotations are
(N, 3, 3) matrices whose columns are the gripper's x, y (closing) and z (approach) axes in the
world, computed from quaternions with scipy (`pose_rotations`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial.transform import Rotation

from critic.camera import camera_pose, project_points
from critic.grid import RESOLUTION, VOXEL_M, grid_lower, placement_from_view, sample_coords
from grasp_env.gripper import GripperConfig

__all__ = [
    "CROP_SHAPE",
    "IMAGE_SIZE",
    "PIXEL_OFFSET",
    "PIXEL_STRIDE",
    "CropBox",
    "camera_input",
    "crop_coords",
    "crop_points",
    "encoder_input",
    "image_input",
    "lift_depth",
    "pose_input",
    "pose_rotations",
    "prepare_views",
    "view_batch",
]

IMAGE_SIZE: int = 64
"""Side of the images the critic's networks see, pixels."""
PIXEL_STRIDE: int = 2
"""Subsampling of the camera's 128 x 128 views to `IMAGE_SIZE` (depth and mask)."""
PIXEL_OFFSET: int = 1
"""Which pixel of each 2 x 2 block depth and mask keep (see `critic.projection`)."""
CROP_SHAPE: tuple[int, int, int] = (4, 8, 6)
"""Sample points of the local crop along the gripper's x, y (closing) and z (approach)."""
TRUNCATION_M: float = 0.02
"""Truncation of the lifted signed distance, metres."""
CROP_SIDE_MARGIN_M: float = 0.001
"""How far the local crop reaches past each side of the fingers in every shipped critic (and
every file written before `critic.models.OutcomeConfig.crop_side_margin_m` existed), metres."""


@dataclass(frozen=True)
class CropBox:
    """The jaw-aligned box, in the gripper frame, where the local shape feature is sampled.

    Attributes:
        extent_m: Its size along the gripper's x (finger width), y (closing) and z
            (approach), metres.
        center_z_m: Where along the approach axis it is centred, gripper frame, metres.
    """

    extent_m: tuple[float, float, float]
    center_z_m: float

    @classmethod
    def for_gripper(
        cls, gripper: GripperConfig, side_margin_m: float = CROP_SIDE_MARGIN_M
    ) -> CropBox:
        """The box around a gripper's closing region.

        Across the fingers: the finger width and ``side_margin_m`` either side (1 mm by
        default). Along the closing axis: the open jaws and 5 mm beyond each finger's inner
        face. Along the approach: from the back of the palm to 1 cm beyond the fingertips, so
        the box sees what the palm would touch and what lies just past the pads.
        """
        back = -(gripper.finger_length / 2.0 + gripper.palm_depth)
        front = gripper.finger_length / 2.0 + 0.01
        extent = (
            gripper.finger_width + 2.0 * side_margin_m,
            gripper.max_opening + 0.01,
            front - back,
        )
        return cls(
            extent_m=tuple(round(e, 6) for e in extent),
            center_z_m=round((front + back) / 2.0, 6),
        )


def prepare_views(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, ...]:
    """Reduce the camera's 128 x 128 views to what the critic sees (`IMAGE_SIZE`).

    Args:
        rgb: (V, H, W, 3) uint8.
        depth: (V, H, W) float32 metres.
        mask: (V, H, W) uint8 or bool.

    Returns:
        rgb (V, 3, h, w) uint8 (2 x 2 means), depth (V, h, w) float16 and mask (V, h, w) uint8
        (pixel ``(2i + 1, 2j + 1)`` of the original), ``h = H // 2``.

    Raises:
        ValueError: for images whose size is not twice `IMAGE_SIZE`.
    """
    if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.shape[1:3] != (2 * IMAGE_SIZE,) * 2:
        raise ValueError(
            f"views must be (V, {2 * IMAGE_SIZE}, {2 * IMAGE_SIZE}, 3) RGB, got {rgb.shape}"
        )
    v, h, w, _ = rgb.shape
    small = rgb.reshape(v, h // 2, 2, w // 2, 2, 3).astype(np.float32).mean((2, 4))
    rgb_small = np.rint(small).astype(np.uint8).transpose(0, 3, 1, 2)
    depth_small = depth[:, PIXEL_OFFSET::PIXEL_STRIDE, PIXEL_OFFSET::PIXEL_STRIDE]
    mask_small = mask[:, PIXEL_OFFSET::PIXEL_STRIDE, PIXEL_OFFSET::PIXEL_STRIDE]
    return (
        np.ascontiguousarray(rgb_small),
        np.ascontiguousarray(depth_small.astype(np.float16)),
        np.ascontiguousarray((mask_small > 0).astype(np.uint8)),
    )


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


def encoder_input(
    rgb: torch.Tensor, depth: torch.Tensor, mask: torch.Tensor, view_matrix: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The image encoders' two inputs from a batch of camera frames, all in torch.

    What `prepare_views` then `view_batch` give as ``"image"`` and ``"camera"``, without the
    lifted depth (the shape network's input, the costly part), for a batch already in torch
    (an RL policy's features: `agents.rl.CriticEncoderFeatures`). Equal to theirs: rgb is
    averaged over 2 x 2 blocks and rounded, depth and mask keep pixel ``(2 i + 1, 2 j + 1)``,
    depth goes through float16 as the dataset stores it.

    Args:
        rgb: (B, 3, 2 * IMAGE_SIZE, 2 * IMAGE_SIZE) values in [0, 255] (uint8 or float).
        depth: (B, 2 * IMAGE_SIZE, 2 * IMAGE_SIZE) metres.
        mask: (B, 2 * IMAGE_SIZE, 2 * IMAGE_SIZE), nonzero on the object.
        view_matrix: (B, 16), the camera's OpenGL view matrix, column-major.

    Returns:
        image (B, 5, IMAGE_SIZE, IMAGE_SIZE) and camera (B, 12), float32 (`image_input`,
        `camera_input`), on the inputs' device.

    Raises:
        ValueError: For images of another size, or a camera whose optical axis is (nearly)
            parallel to the table.
    """
    side = 2 * IMAGE_SIZE
    if rgb.ndim != 4 or tuple(rgb.shape[1:]) != (3, side, side):
        raise ValueError(f"rgb must be (B, 3, {side}, {side}), got {tuple(rgb.shape)}")
    for name, image in (("depth", depth), ("mask", mask)):
        if tuple(image.shape) != (rgb.shape[0], side, side):
            raise ValueError(f"{name} must be ({rgb.shape[0]}, {side}, {side}), got {image.shape}")
    small = torch.round(F.avg_pool2d(rgb.to(torch.float32), PIXEL_STRIDE))
    pixels = (slice(None), slice(PIXEL_OFFSET, None, PIXEL_STRIDE))
    depth_small = depth[pixels + pixels[1:]].to(torch.float16).to(torch.float32)
    mask_small = (mask[pixels + pixels[1:]] > 0).to(torch.float32)
    view = view_matrix.to(torch.float32)
    placement_np = placement_from_view(view.detach().cpu().numpy().astype(np.float64))
    placement = torch.from_numpy(placement_np.reshape(-1, 3).astype(np.float32)).to(view.device)
    return (
        image_input(small, depth_small, mask_small, view, placement),
        camera_input(view, placement),
    )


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
    u, v, z = project_points(
        points,
        view_matrix.to(torch.float32),
        projection_matrix.to(torch.float32),
        width,
        height,
    )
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


def crop_points(position: torch.Tensor, rotation: torch.Tensor, box: CropBox) -> torch.Tensor:
    """World coordinates of the local crop's sample points.

    Args:
        position: (..., 3) gripper origin, world, metres.
        rotation: (..., 3, 3) gripper axes as columns, world.
        box: The crop's box in the gripper frame.

    Returns:
        (..., 4, 8, 6, 3) float32: cell centres of the jaw-aligned box (`CROP_SHAPE` cells),
        world, metres.
    """
    axes = []
    for n, extent in zip(CROP_SHAPE, box.extent_m, strict=True):
        axes.append(((torch.arange(n, dtype=torch.float32) + 0.5) / n - 0.5) * extent)
    gx, gy, gz = torch.meshgrid(*axes, indexing="ij")
    local = torch.stack([gx, gy, gz + box.center_z_m], dim=-1)  # (4, 8, 6, 3) gripper frame
    world = torch.einsum("...ij,abcj->...abci", rotation, local)
    return world + position[..., None, None, None, :]


def crop_coords(
    position: torch.Tensor, rotation: torch.Tensor, box: CropBox, lower: torch.Tensor
) -> torch.Tensor:
    """The crop's sample points as `grid_sample` coordinates of each view's grid.

    Args:
        position: (B, N, 3) gripper origins, world, metres.
        rotation: (B, N, 3, 3) gripper axes as columns, world.
        box: The crop's box in the gripper frame.
        lower: (B, 3) each view's grid lower corner, metres.

    Returns:
        (B, N, 4, 8, 6, 3) coordinates in [-1, 1] inside the grid (`critic.grid.sample_coords`).
    """
    points = crop_points(position, rotation, box)
    b = position.shape[0]
    return sample_coords(points.reshape(b, -1, 3), lower).reshape(points.shape)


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
