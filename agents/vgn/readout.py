"""Grasps read off VGN's output volumes: smoothed, masked to the surface, suppressed, ranked.

The steps follow VGN's paper: the quality volume is smoothed with a Gaussian (grasp quality
changes smoothly in space; a lone high voxel is noise), voxels far from any seen surface are
masked out (a grasp's centre lies in or near an object, never in open air or deep in what the
view cannot see), a voxel is kept only where it is the largest within a small neighbourhood
(one grasp per place), and those at or above a threshold are returned best first. Below the
threshold there is no grasp: the planner says so (`agents.scoring.NoGraspFound`), and a
clutter round ends, as VGN's does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from agents.vgn.tsdf import TSDF

__all__ = ["ReadoutConfig", "VolumeGrasps", "read_grasps"]


@dataclass(frozen=True)
class ReadoutConfig:
    """How grasps are read off the volumes.

    Attributes:
        threshold: Smallest smoothed quality a grasp may have, in [0, 1].
        smoothing_sigma: The Gaussian's standard deviation, voxels (0: none).
        surface_band: A voxel is near a surface when it was seen with a TSDF value in
            (-1, surface_band): behind a surface within the truncation, or in front of one by
            less than ``surface_band`` truncations.
        surface_dilation: Voxels within this many voxels of one near a surface count as near.
        suppression: Side of the neighbourhood a kept voxel must be the largest in, voxels.
        min_height: Lowest grasp centre, metres above the table plane.
        max_grasps: Most grasps returned.
    """

    threshold: float = 0.9
    smoothing_sigma: float = 1.0
    surface_band: float = 0.5
    surface_dilation: int = 2
    suppression: int = 4
    min_height: float = 0.0
    max_grasps: int = 32

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError(f"threshold must be in [0, 1], got {self.threshold}")
        if self.smoothing_sigma < 0 or self.surface_dilation < 0:
            raise ValueError(
                "smoothing_sigma and surface_dilation must be at least 0, got "
                f"{self.smoothing_sigma}, {self.surface_dilation}"
            )
        if not -1.0 < self.surface_band <= 1.0:
            raise ValueError(f"surface_band must be in (-1, 1], got {self.surface_band}")
        if int(self.suppression) < 1 or int(self.max_grasps) < 1:
            raise ValueError(
                f"suppression and max_grasps must be at least 1, got {self.suppression}, "
                f"{self.max_grasps}"
            )


@dataclass(frozen=True)
class VolumeGrasps:
    """Grasps read off the volumes, best first (K of them, K may be 0).

    Attributes:
        positions: (K, 3) grasp centres (the gripper frame's origin), world, metres.
        quaternions: (K, 4) gripper orientations, xyzw, world.
        widths: (K,) predicted openings, metres.
        scores: (K,) smoothed qualities, in [threshold, 1].
        voxels: (K, 3) their voxel indices.
    """

    positions: np.ndarray
    quaternions: np.ndarray
    widths: np.ndarray
    scores: np.ndarray
    voxels: np.ndarray

    def __len__(self) -> int:
        return int(len(self.scores))

    def poses(self) -> np.ndarray:
        """(K, 7) world xyz + quaternion xyzw."""
        return np.concatenate([self.positions, self.quaternions], axis=1)


def near_surface(tsdf: TSDF, config: ReadoutConfig) -> np.ndarray:
    """(R, R, R) bool: the voxels a grasp centre may lie in (`ReadoutConfig.surface_band`)."""
    band = tsdf.observed & (tsdf.values > -1.0) & (tsdf.values < config.surface_band)
    if config.surface_dilation > 0:
        band = ndimage.binary_dilation(band, iterations=int(config.surface_dilation))
    diagonal = np.repeat(np.arange(tsdf.resolution)[:, None], 3, axis=1)  # voxels (k, k, k)
    heights = tsdf.center_of(diagonal)[:, 2]  # layer k's centre height
    return band & (heights >= config.min_height)[None, None, :]


def read_grasps(
    quality: np.ndarray,
    rotation: np.ndarray,
    width: np.ndarray,
    tsdf: TSDF,
    config: ReadoutConfig | None = None,
) -> VolumeGrasps:
    """The grasps of one scene's volumes (module doc).

    Args:
        quality: (R, R, R) predicted quality in [0, 1].
        rotation: (4, R, R, R) predicted unit quaternions, xyzw.
        width: (R, R, R) predicted openings, metres.
        tsdf: The volume they were predicted from.
        config: The readout; defaults to `ReadoutConfig()`.

    Returns:
        The grasps at or above the threshold, best first, at most ``config.max_grasps``.
    """
    config = config or ReadoutConfig()
    shape = tsdf.values.shape
    if quality.shape != shape or width.shape != shape or rotation.shape != (4, *shape):
        raise ValueError(
            f"volumes must be quality {shape}, rotation {(4, *shape)}, width {shape}; got "
            f"{quality.shape}, {rotation.shape}, {width.shape}"
        )
    smoothed = np.asarray(quality, dtype=np.float64)
    if config.smoothing_sigma > 0:
        smoothed = ndimage.gaussian_filter(smoothed, sigma=config.smoothing_sigma, mode="nearest")
    smoothed = np.where(near_surface(tsdf, config), smoothed, 0.0)
    peaks = smoothed == ndimage.maximum_filter(smoothed, size=int(config.suppression))
    keep = peaks & (smoothed >= config.threshold) & (smoothed > 0)
    voxels = np.argwhere(keep)
    scores = smoothed[keep]
    order = np.lexsort((voxels[:, 2], voxels[:, 1], voxels[:, 0], -scores))  # ties: by index
    order = order[: int(config.max_grasps)]
    voxels, scores = voxels[order], scores[order]
    i, j, k = voxels.T
    quaternions = np.asarray(rotation, dtype=np.float64)[:, i, j, k].T.reshape(-1, 4)
    norms = np.linalg.norm(quaternions, axis=1, keepdims=True)
    quaternions = quaternions / np.where(norms > 0, norms, 1.0)
    return VolumeGrasps(
        positions=tsdf.center_of(voxels),
        quaternions=quaternions,
        widths=np.asarray(width, dtype=np.float64)[i, j, k],
        scores=scores,
        voxels=voxels.reshape(-1, 3),
    )
