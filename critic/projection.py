"""The projection layer room: voxels + camera -> silhouette and depth, learning-free (torch).

Differentiable and batched over samples and views; no parameters. For every pixel the layer
casts the camera ray, clips it to the grid's cube (`critic.grid`), samples the occupancy
trilinearly at `n_samples` evenly spaced depths with one batched
`torch.nn.functional.grid_sample`, and returns

- the silhouette: the maximum occupancy along the ray (as Perspective Transformer Nets do);
- the depth: the expected depth of the first hit, ``sum_k p_k * prod_{j<k} (1 - p_j) * s_k``,
  with the probability of no hit placed at the ray's exit from the cube.

Depth is metres along the optical axis, as in the observations. Rays are parametrized by that
depth (a direction whose optical-axis component is 1), so no conversion is needed.

Which pixels: the nominal camera's pixel centres of a ``width x height`` image, subsampled with
``stride``: output pixel (i, j) is input pixel ``(stride * i + stride // 2, stride * j +
stride // 2)`` (or ``offset`` in place of ``stride // 2``), so a target image subsampled
the same way (`subsample`) lines up exactly.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from critic.camera import camera_rays
from critic.grid import SIZE_M, grid_lower, sample_coords

__all__ = ["project", "render_agreement", "subsample"]


def _clip_to_cube(
    eye: torch.Tensor, direction: torch.Tensor, lower: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Entry and exit depths of rays through the axis-aligned cube (slab method).

    eye (B, V, 1, 1, 3), direction (B, V, h, w, 3), lower (B, 1, 1, 1, 3) -> (B, V, h, w) each;
    rays that miss get entry == exit.
    """
    safe = torch.where(direction.abs() < 1e-9, torch.full_like(direction, 1e-9), direction)
    t1 = (lower - eye) / safe
    t2 = (lower + SIZE_M - eye) / safe
    entry = torch.minimum(t1, t2).amax(dim=-1).clamp(min=0.0)
    exit_ = torch.maximum(t1, t2).amin(dim=-1)
    return entry, torch.maximum(exit_, entry)


def project(
    occupancy: torch.Tensor,
    lower: torch.Tensor,
    view_matrix: torch.Tensor,
    projection_matrix: torch.Tensor,
    width: int,
    height: int,
    stride: int = 4,
    offset: int | None = None,
    n_samples: int = 64,
    background_depth: float | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Render silhouettes and depth maps of occupancy grids from pybullet cameras.

    Args:
        occupancy: (B, 1, 32, 32, 32) float in [0, 1], the grid of `critic.grid` as
            ``(B, C, X, Y, Z)``.
        lower: (B, 3) float, each grid's lower corner (`critic.grid.grid_lower`), metres.
        view_matrix: (B, V, 16) float, OpenGL view matrices (column-major).
        projection_matrix: (B, V, 16) float, OpenGL projection matrices (column-major).
        width: Width of the cameras' images, pixels.
        height: Height of the cameras' images, pixels.
        stride: Pixel subsampling (see the module doc).
        offset: Which pixel of each stride x stride block; None: ``stride // 2``.
        n_samples: Occupancy samples along each ray inside the cube.
        background_depth: Depth where a ray hits nothing, metres; None: where it leaves the
            cube.

    Returns:
        silhouette: (B, V, h, w) in [0, 1], ``h = height // stride``.
        depth: (B, V, h, w) expected first-hit depth along the optical axis, metres.

    Raises:
        ValueError: for inputs of the wrong shape.
    """
    if occupancy.dim() != 5 or occupancy.shape[1] != 1:
        raise ValueError(f"occupancy must be (B, 1, X, Y, Z), got {tuple(occupancy.shape)}")
    b = occupancy.shape[0]
    if view_matrix.shape[:1] != (b,) or view_matrix.shape[-1] != 16 or view_matrix.dim() != 3:
        raise ValueError(f"view_matrix must be (B={b}, V, 16), got {tuple(view_matrix.shape)}")
    if projection_matrix.shape != view_matrix.shape:
        raise ValueError(
            f"projection_matrix must match view_matrix {tuple(view_matrix.shape)}, "
            f"got {tuple(projection_matrix.shape)}"
        )
    if lower.shape != (b, 3):
        raise ValueError(f"lower must be (B={b}, 3), got {tuple(lower.shape)}")
    eye, direction = camera_rays(view_matrix, projection_matrix, width, height, stride, offset)
    eye = eye.to(occupancy.dtype)[:, :, None, None, :]
    direction = direction.to(occupancy.dtype)
    lower5 = lower.to(occupancy.dtype)[:, None, None, None, :]
    entry, exit_ = _clip_to_cube(eye, direction, lower5)
    steps = (torch.arange(n_samples, dtype=occupancy.dtype) + 0.5) / n_samples
    depths = entry[..., None] + (exit_ - entry)[..., None] * steps  # (B, V, h, w, N)
    points = eye[..., None, :] + direction[..., None, :] * depths[..., None]
    _, v, h, w, n, _ = points.shape
    coords = sample_coords(points.reshape(b, v * h * w, n, 1, 3), lower.to(occupancy.dtype))
    values = F.grid_sample(occupancy, coords, mode="bilinear", align_corners=False)
    values = values.reshape(b, v, h, w, n)
    hit = (exit_ > entry)[..., None]
    values = values * hit
    silhouette = values.amax(dim=-1)
    through = torch.cumprod(1.0 - values, dim=-1)
    before = torch.cat([torch.ones_like(through[..., :1]), through[..., :-1]], dim=-1)
    first_hit = values * before
    miss_depth = exit_ if background_depth is None else torch.full_like(exit_, background_depth)
    depth = (first_hit * depths).sum(-1) + through[..., -1] * miss_depth
    return silhouette, depth


def subsample(image: torch.Tensor, stride: int, offset: int | None = None) -> torch.Tensor:
    """Keep the pixels the projection layer renders at `stride` and `offset`.

    Args:
        image: (..., H, W) any dtype.
        stride: The subsampling of `project`.
        offset: Its offset; None: ``stride // 2``.

    Returns:
        (..., H // stride, W // stride): pixel ``(stride * i + offset, stride * j + offset)``
        of the input at (i, j).
    """
    start = stride // 2 if offset is None else offset
    return image[..., start::stride, start::stride]


def render_agreement(
    occupancy: np.ndarray, observation: dict, placement: np.ndarray, n_samples: int = 256
) -> tuple[float, float]:
    """How well a grid, projected through this layer, matches a rendered observation.

    Args:
        occupancy: (32, 32, 32) or any (R, R, R) probabilities on the grid at ``placement``.
        observation: VRGrasp-v0's observation dict (its full-size depth, mask and matrices).
        placement: (3,) the grid's placement point, world, metres.
        n_samples: Ray samples per pixel.

    Returns:
        Silhouette IoU (projected > 0.5 against the mask) and the median foreground depth
        error where both show the object, metres.
    """
    h, w = observation["mask"].shape[:2]
    sil, depth = project(
        torch.tensor(occupancy[None, None]),
        torch.tensor(grid_lower(placement)[None], dtype=torch.float32),
        torch.tensor(observation["view_matrix"][None, None]),
        torch.tensor(observation["projection_matrix"][None, None]),
        w,
        h,
        stride=1,
        n_samples=n_samples,
    )
    pred = sil[0, 0].numpy() > 0.5
    mask = observation["mask"][..., 0] > 0
    both = pred & mask
    err = np.median(np.abs(depth[0, 0].numpy()[both] - observation["depth"][..., 0][both]))
    return float(both.sum() / (pred | mask).sum()), float(err)
