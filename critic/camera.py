"""The critic's camera room: pybullet/OpenGL camera matrices as torch geometry (torch).

The one home of the camera's pose math in the critic. The input builders (`critic.inputs`)
and the projection layer (`critic.projection`) both read cameras through it:

- `gl_matrices`: flattened column-major OpenGL matrices to (4, 4) row-major ones;
- `camera_pose`: a view matrix's eye and world-to-camera rotation;
- `project_points`: world points to continuous pixel coordinates and optical-axis depth;
- `camera_rays`: per-pixel ray directions of an image, scaled to unit optical-axis depth.

Conventions: OpenGL cameras look down their -z axis; pixel ``(u, v)`` counts columns from the
left and rows from the top of a ``width x height`` image, pixel centres at half-integers.
"""

from __future__ import annotations

import torch

__all__ = ["camera_pose", "gl_matrices", "camera_rays", "project_points"]


def gl_matrices(matrix: torch.Tensor) -> torch.Tensor:
    """(..., 16) column-major OpenGL matrices -> (..., 4, 4) row-major."""
    return matrix.reshape(*matrix.shape[:-1], 4, 4).transpose(-1, -2)


def camera_pose(view_matrix: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eyes and rotations of pybullet cameras.

    Args:
        view_matrix: (..., 16) float, OpenGL view matrices, column-major.

    Returns:
        eye: (..., 3) camera centres, world, metres.
        rotation: (..., 3, 3) world-to-OpenGL-camera rotations.
    """
    view = gl_matrices(view_matrix)
    rotation = view[..., :3, :3]
    eye = -(rotation.transpose(-1, -2) @ view[..., :3, 3:4])[..., 0]
    return eye, rotation


def project_points(
    points: torch.Tensor,
    view_matrix: torch.Tensor,
    projection_matrix: torch.Tensor,
    width: int,
    height: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """World points to the pixels they fall on.

    Args:
        points: (B, P, 3) world points, metres.
        view_matrix: (B, 16) float32, OpenGL, column-major.
        projection_matrix: (B, 16) float32, same.
        width: Image width, pixels.
        height: Image height, pixels.

    Returns:
        u: (B, P) continuous column coordinate (0 at the image's left edge).
        v: (B, P) continuous row coordinate (0 at the top edge).
        depth: (B, P) depth along the optical axis, metres (at least 1e-4).
    """
    view = gl_matrices(view_matrix)
    proj = gl_matrices(projection_matrix)
    cam = points @ view[:, :3, :3].transpose(1, 2) + view[:, None, :3, 3]
    depth = -cam[..., 2].clamp(max=-1e-4)
    x_ndc = (proj[:, None, 0, 0] * cam[..., 0] + proj[:, None, 0, 2] * cam[..., 2]) / depth
    y_ndc = (proj[:, None, 1, 1] * cam[..., 1] + proj[:, None, 1, 2] * cam[..., 2]) / depth
    return (x_ndc + 1.0) * 0.5 * width, (1.0 - y_ndc) * 0.5 * height, depth


def camera_rays(
    view_matrix: torch.Tensor,
    projection_matrix: torch.Tensor,
    width: int,
    height: int,
    stride: int = 1,
    offset: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Eyes and per-pixel ray directions of pybullet cameras.

    Args:
        view_matrix: (..., 16) float, OpenGL view matrices, column-major.
        projection_matrix: (..., 16) float, OpenGL projection matrices, column-major.
        width: Width of the camera's image, pixels.
        height: Height of the camera's image, pixels.
        stride: Keep every stride-th pixel in each direction.
        offset: Which pixel of each stride x stride block; None: ``stride // 2``.

    Returns:
        eye: (..., 3) camera centres, world, metres.
        direction: (..., h, w, 3) ray directions, world, scaled so that a step of 1 along a
        ray is 1 m of depth along the optical axis; ``h = height // stride``.
    """
    eye, rotation = camera_pose(view_matrix.to(torch.float64))  # rotation: world -> GL camera
    proj = gl_matrices(projection_matrix.to(torch.float64))
    start = stride // 2 if offset is None else offset
    rows = torch.arange(height // stride, dtype=torch.float64) * stride + start + 0.5
    cols = torch.arange(width // stride, dtype=torch.float64) * stride + start + 0.5
    v, u = torch.meshgrid(rows, cols, indexing="ij")
    x_ndc, y_ndc = 2.0 * u / width - 1.0, 1.0 - 2.0 * v / height
    # A GL-camera point at depth 1 (z = -1) lands on NDC ((P00 x - P02) , (P11 y - P12)).
    p00, p02 = proj[..., 0, 0, None, None], proj[..., 0, 2, None, None]
    p11, p12 = proj[..., 1, 1, None, None], proj[..., 1, 2, None, None]
    x_cam = (x_ndc + p02) / p00
    y_cam = (y_ndc + p12) / p11
    d_cam = torch.stack([x_cam, y_cam, -torch.ones_like(x_cam)], dim=-1)  # (..., h, w, 3)
    direction = torch.einsum("...ij,...hwj->...hwi", rotation.transpose(-1, -2), d_cam)
    dtype = view_matrix.dtype if view_matrix.is_floating_point() else torch.float32
    return eye.to(dtype), direction.to(dtype)
