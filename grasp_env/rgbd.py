"""Real-camera room: RGBD frames in OpenCV conventions to and from observations (numpy, scipy).

A RealSense (or any RGBD) driver hands over a colour image, a depth image in sensor units, a
3x3 intrinsic matrix ``K`` and, after calibration, the camera's pose in the world. This module
turns such a frame into exactly the observation dict VRGrasp-v0 returns, so the critic, the
planners and the heuristics take it unchanged, and turns an env observation back into such a
frame (`to_opencv`) for tests and examples. It imports neither torch nor pybullet.

Conventions (the env's are in `grasp_env.camera`):

- ``K`` is OpenCV's: ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in pixels, pixel ``(row i,
  column j)`` centred at ``(u, v) = (j, i)``. `grasp_env.camera` centres pixels at
  ``(j + 0.5, i + 0.5)``, so ``intrinsic_cv = K + 0.5`` in ``cx`` and ``cy``: a centred
  frustum has ``cx = (W - 1) / 2`` in ``K`` and ``W / 2`` in ``intrinsic_cv``.
- ``cam_to_world`` is the (4, 4) rigid pose of the OpenCV camera frame (x right, y down, z
  forward) in the world, ``x_world = T @ x_cam``, metres.
- Depth: integer depth (uint16 as drivers give it) is multiplied by ``depth_scale`` (metres per
  unit: 0.001 for millimetres, RealSense's ``depth_scale``); float depth is metres already and
  ``depth_scale`` is not applied to it (a float depth that reads like millimetres, median over
  `MAX_FLOAT_DEPTH` metres, is refused). 0, NaN and inf mean no reading. The observation's depth
  is float32 metres along the optical axis, with every pixel without a reading in ``[near,
  far)`` set to ``far``: that is how the env's background reads, and what the critic and
  `agents.geometry` treat as "nothing seen here".
- Without a mask, the object is what stands above the table (`segment_above_table`); in scene
  mode (``mode="scene"``) every region standing above it is a segment (`segment_scene`) and the
  frame becomes VRGraspClutter-v0's observation, with its ``segmentation``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from grasp_env.camera import (
    cam2world_cv,
    depth_to_points_cam,
    intrinsic_cv,
    near_far,
    projection_matrix_from_intrinsic,
    view_matrix_from_cam2world_cv,
)
from grasp_env.observation import check_observation
from grasp_env.validation import positive_int

__all__ = [
    "MAX_FLOAT_DEPTH",
    "MAX_SEGMENTS",
    "SEGMENTATION_MODES",
    "TablePlane",
    "TableSegmentation",
    "check_cam_to_world",
    "check_intrinsic",
    "fit_table_plane",
    "observation_from_rgbd",
    "segment_above_table",
    "segment_scene",
    "to_opencv",
]

MAX_FLOAT_DEPTH: float = 20.0
"""Float depth is metres; one whose median reading exceeds this (metres) is refused as mm."""
SEGMENTATION_MODES: tuple[str, ...] = ("object", "scene")
"""`observation_from_rgbd`'s modes: one object (VRGrasp-v0's observation) or every object on the
table (VRGraspClutter-v0's, with ``segmentation``)."""
MAX_SEGMENTS: int = 10
"""The most segments a scene-mode observation holds: VRGraspClutter-v0's object ids are 1..10
(``grasp_env.envs.clutter_rounds.MAX_OBJECTS``, not imported here: that package loads the
simulator)."""

# How far a rotation may be from orthonormal (max |R^T R - I|) and still count as rigid: it
# admits matrices stored with 6 decimals or computed in float32, not a scale or a shear.
_RIGID_TOLERANCE = 1e-4
# A point just beneath a candidate table plane is evidence against it (nothing stands under
# the table): it outweighs this many points on the plane. Above 1, so that a tilted plane through
# the table and a plate's floor loses to the table (measured on VRGrasp-v0's plates at 0.3 m).
_BENEATH_WEIGHT = 3.0
# Relative margin below `far` under which a depth counts as geometry (as grasp_env.camera).
_FAR_MARGIN = 1e-4


@dataclass(frozen=True)
class TableSegmentation:
    """How `segment_above_table` finds the table plane and the object on it.

    Attributes:
        plane_tolerance (float): Points within this distance of a plane are its inliers,
            metres. Defaults to 0.003 (3 mm: well above a simulated depth's error, about a
            RealSense D435's noise at 0.5-0.7 m).
        min_height (float): Points higher than this above the plane are the object, metres.
            Defaults to 0.005.
        min_blob_fraction (float): Connected regions of above-table pixels smaller than this
            fraction of the image are specks (noise, flying pixels) and ignored. Defaults to
            0.001 (16 pixels at 128 x 128, 307 at 640 x 480).
        min_table_fraction (float): The plane must hold at least this fraction of the pixels
            with a depth reading, or no table is found. Defaults to 0.2.
        below_band (float): Nothing stands just under a table: each point between
            ``plane_tolerance`` and this far below a candidate plane counts against it, three
            times as much as a point on it counts for it, so the floor of a plate filling the
            view loses to the table around it, metres. Defaults to 0.05 (a floor beyond the
            table's edge is further down and does not count).
        iterations (int): RANSAC hypotheses (planes through 3 random points). Defaults to 200.
        sample_size (int): Points each hypothesis is scored on (a random subset; the best
            plane is then refitted by least squares on all its inliers). Defaults to 4096.
        seed (int): Seed of the RANSAC's `numpy.random.Generator` (the fit is deterministic).
            Defaults to 0.
    """

    plane_tolerance: float = 0.003
    min_height: float = 0.005
    min_blob_fraction: float = 0.001
    min_table_fraction: float = 0.2
    below_band: float = 0.05
    iterations: int = 200
    sample_size: int = 4096
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "plane_tolerance",
            "min_height",
            "min_blob_fraction",
            "min_table_fraction",
            "below_band",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"TableSegmentation.{name} must be a number, got {value!r}")
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"TableSegmentation.{name} must be > 0, got {value!r}")
        for name in ("min_blob_fraction", "min_table_fraction"):
            if getattr(self, name) >= 1.0:
                raise ValueError(
                    f"TableSegmentation.{name} must be a fraction in (0, 1), "
                    f"got {getattr(self, name)!r}"
                )
        positive_int("TableSegmentation.iterations", self.iterations)
        positive_int("TableSegmentation.sample_size", self.sample_size, minimum=3)
        positive_int("TableSegmentation.seed", self.seed, minimum=0)


@dataclass(frozen=True)
class TablePlane:
    """A fitted table plane ``normal . x + offset = 0``, its normal towards the camera.

    Attributes:
        normal (np.ndarray): (3,) float64 unit normal, world, pointing to the camera's side.
        offset (float): Metres; ``height(x) = normal . x + offset``.
        inlier_fraction (float): Fraction of the points within the tolerance of the plane.
        rms (float): Root-mean-square distance of those inliers to the plane, metres.
    """

    normal: np.ndarray
    offset: float
    inlier_fraction: float
    rms: float

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height above the plane, metres.

        Args:
            points: (..., 3) world points, metres.

        Returns:
            (...,) float64, positive on the camera's side.
        """
        return np.asarray(points, dtype=np.float64) @ self.normal + self.offset


def _matrix(value: object, name: str, shape: tuple[int, int]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a {shape} array of numbers, got {value!r}") from err
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def check_intrinsic(K: np.ndarray, width: int, height: int) -> np.ndarray:  # noqa: N803
    """Check an OpenCV intrinsic matrix for an image size.

    Args:
        K: (3, 3) ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels, integer pixel centres.
        width: Image width, pixels.
        height: Image height, pixels.

    Returns:
        (3, 3) float64: ``K``.

    Raises:
        ValueError: If ``K`` is not (3, 3) or holds NaN/inf, is singular, is not upper
            triangular with last row (0, 0, 1), has a focal length <= 0, or its principal point
            lies outside the image (a ``K`` of another resolution).
    """
    k = _matrix(K, "K", (3, 3))
    if abs(np.linalg.det(k)) < 1e-12:
        raise ValueError(f"K is singular (determinant {np.linalg.det(k):.3g}): {k.tolist()}")
    tolerance = 1e-9 * np.abs(k).max()
    if max(abs(k[1, 0]), abs(k[2, 0]), abs(k[2, 1])) > tolerance:
        raise ValueError(
            f"K must be upper triangular [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {k.tolist()}"
        )
    if abs(k[2, 2] - 1.0) > 1e-9:
        raise ValueError(f"K's last row must be (0, 0, 1), got {k[2].tolist()}")
    if k[0, 0] <= 0.0 or k[1, 1] <= 0.0:
        raise ValueError(f"K's focal lengths must be > 0 pixels, got fx={k[0, 0]}, fy={k[1, 1]}")
    cx, cy = k[0, 2], k[1, 2]
    if not (-0.5 <= cx <= width - 0.5 and -0.5 <= cy <= height - 0.5):
        raise ValueError(
            f"K's principal point (cx, cy) = ({cx}, {cy}) lies outside the {width} x {height} "
            "image: is K for another resolution?"
        )
    return k


def check_cam_to_world(cam_to_world: np.ndarray) -> np.ndarray:
    """Check a camera-to-world transform and return it exactly rigid.

    Args:
        cam_to_world: (4, 4) rigid transform of the OpenCV camera frame in the world, metres.

    Returns:
        (4, 4) float64: The transform with its rotation projected onto the nearest rotation
        (it differs from the input by at most about the tolerance, 1e-4).

    Raises:
        ValueError: If it is not (4, 4) or holds NaN/inf, its last row is not (0, 0, 0, 1), or
            its rotation block is not orthonormal with determinant +1 (a scale, a shear or a
            mirror).
    """
    pose = _matrix(cam_to_world, "cam_to_world", (4, 4))
    if np.abs(pose[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9:
        raise ValueError(
            f"cam_to_world must be a rigid transform with last row (0, 0, 0, 1), got "
            f"{pose[3].tolist()}"
        )
    rotation = pose[:3, :3]
    error = np.abs(rotation.T @ rotation - np.eye(3)).max()
    if error > _RIGID_TOLERANCE or np.linalg.det(rotation) <= 0.0:
        raise ValueError(
            "cam_to_world must be a rigid transform: its rotation block must be orthonormal "
            f"with determinant +1, got max |R^T R - I| = {error:.3g}, det "
            f"{np.linalg.det(rotation):.4g}"
        )
    u, _, vt = np.linalg.svd(rotation)
    out = pose.copy()
    out[:3, :3] = u @ vt
    return out


def _image_2d(value: object, name: str) -> np.ndarray:
    array = np.asarray(value)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim != 2 or 0 in array.shape:
        raise ValueError(f"{name} must have shape (H, W) or (H, W, 1), got {np.shape(value)}")
    return array


def _depth_metres(depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """Depth in metres, NaN where there is no reading (0, NaN, inf)."""
    if depth.dtype == np.bool_ or not np.issubdtype(depth.dtype, np.number):
        raise ValueError(f"depth must be integer sensor units or float metres, got {depth.dtype}")
    if np.issubdtype(depth.dtype, np.integer):
        if isinstance(depth_scale, bool) or not isinstance(depth_scale, (int, float, np.number)):
            raise ValueError(f"depth_scale must be metres per depth unit, got {depth_scale!r}")
        if not (np.isfinite(depth_scale) and depth_scale > 0.0):
            raise ValueError(f"depth_scale must be > 0 metres per unit, got {depth_scale!r}")
        if (depth < 0).any():
            raise ValueError(f"integer depth must be >= 0, got minimum {depth.min()}")
        metres = depth.astype(np.float64) * float(depth_scale)
    else:
        metres = depth.astype(np.float64)
        if (metres < 0.0).any():
            raise ValueError(f"float depth must be >= 0 metres, got minimum {np.nanmin(metres)}")
    metres[(metres == 0.0) | ~np.isfinite(metres)] = np.nan
    if np.issubdtype(depth.dtype, np.floating) and np.isfinite(metres).any():
        median = float(np.nanmedian(metres))
        if median > MAX_FLOAT_DEPTH:
            raise ValueError(
                f"float depth must be metres, but its median reading is {median:.4g}: pass "
                "integer depth with depth_scale (e.g. uint16 millimetres, depth_scale=0.001) "
                "or divide by 1000"
            )
    return metres


def fit_table_plane(
    points: np.ndarray, eye: np.ndarray, segmentation: TableSegmentation | None = None
) -> TablePlane:
    """Fit the table plane of a cloud by RANSAC, refined by least squares on its inliers.

    Each hypothesis (a plane through 3 random points, its normal turned towards ``eye``) scores
    the points within ``plane_tolerance`` of it less three times the points between that and
    ``below_band`` under it; the best one wins. The table is thus the largest plane with
    nothing just beneath it (a plate's floor, however large in view, has the table beneath).
    Nothing is assumed about where the table is or how it is tilted, only that the camera is
    above it and that it is the largest such plane in view (crop the frame if a floor or a
    wall fills more of it).

    Args:
        points: (N, 3) world points, metres (the frame's back-projected depth).
        eye: (3,) the camera position, world, metres.
        segmentation: Tolerances and RANSAC settings. Defaults to ``TableSegmentation()``.

    Returns:
        The plane.

    Raises:
        ValueError: If there are too few points, or no plane holds ``min_table_fraction`` of
            them ("no table plane could be fitted: ...").
    """
    seg = segmentation or TableSegmentation()
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got shape {pts.shape}")
    if len(pts) < 10:
        raise ValueError(
            f"no table plane could be fitted: only {len(pts)} pixels have a depth reading"
        )
    rng = np.random.default_rng(seg.seed)
    sample = pts[rng.choice(len(pts), size=min(seg.sample_size, len(pts)), replace=False)]
    triples = sample[rng.integers(0, len(sample), size=(seg.iterations, 3))]  # (I, 3, 3)
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    good = lengths > 1e-9
    best_count, best = -1, None
    eye = np.asarray(eye, dtype=np.float64)
    if good.any():
        normals = normals[good] / lengths[good, None]
        offsets = -np.einsum("ij,ij->i", normals, triples[good, 0])
        flip = np.where(normals @ eye + offsets < 0.0, -1.0, 1.0)
        normals, offsets = normals * flip[:, None], offsets * flip
        signed = sample @ normals.T + offsets  # (S, I), positive on the camera's side
        counts = (np.abs(signed) < seg.plane_tolerance).sum(axis=0)
        beneath = ((signed <= -seg.plane_tolerance) & (signed > -seg.below_band)).sum(axis=0)
        index = int(np.argmax(counts - _BENEATH_WEIGHT * beneath))
        best_count, best = int(counts[index]), (normals[index], offsets[index])
    if best is None or best_count < 3:
        raise ValueError("no table plane could be fitted: the depth points are degenerate")
    normal, offset = best
    for _ in range(3):  # least-squares refits on the inliers of the current plane
        inliers = pts[np.abs(pts @ normal + offset) < seg.plane_tolerance]
        if len(inliers) < 3:
            break
        centre = inliers.mean(axis=0)
        normal = np.linalg.svd(inliers - centre, full_matrices=False)[2][2]
        offset = -float(normal @ centre)
    distance = pts @ normal + offset
    inside = np.abs(distance) < seg.plane_tolerance
    fraction = float(inside.mean())
    if fraction < seg.min_table_fraction:
        raise ValueError(
            f"no table plane could be fitted: the best plane holds {100 * fraction:.1f} % of "
            f"the {len(pts)} depth points within {1000 * seg.plane_tolerance:g} mm, under "
            f"{100 * seg.min_table_fraction:g} %: does the frame show the table around the "
            "object?"
        )
    if normal @ eye + offset < 0.0:
        normal, offset = -normal, -offset
    rms = float(np.sqrt(np.mean(distance[inside] ** 2)))
    return TablePlane(normal.copy(), float(offset), fraction, rms)


@dataclass(frozen=True)
class _Regions:
    """The 8-connected regions of pixels above a fitted table plane."""

    labels: np.ndarray  # (H, W) int, scipy.ndimage.label's numbering, 0 off the regions
    kept: list[int]  # labels of the regions of min_pixels or more, largest first
    sizes: np.ndarray  # (count,) pixels of region 1, 2, ...
    min_pixels: int
    above: int  # pixels above the plane, specks included
    plane: TablePlane


def _regions_above_table(
    points: np.ndarray, valid: np.ndarray, eye: np.ndarray, seg: TableSegmentation
) -> _Regions:
    plane = fit_table_plane(points[valid], eye, seg)
    above = np.zeros(valid.shape, dtype=bool)
    above[valid] = plane.height(points[valid]) > seg.min_height
    labels, count = ndimage.label(above, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)[1:]
    min_pixels = max(1, int(np.ceil(seg.min_blob_fraction * valid.size)))
    # scipy numbers regions in raster order of their first pixel, so a stable sort by size
    # breaks ties by the first pixel (top row first, then leftmost).
    order = np.argsort(-sizes, kind="stable")
    kept = [int(label) + 1 for label in order if sizes[label] >= min_pixels]
    return _Regions(labels, kept, sizes, min_pixels, int(above.sum()), plane)


def segment_above_table(
    points: np.ndarray,
    valid: np.ndarray,
    eye: np.ndarray,
    segmentation: TableSegmentation | None = None,
) -> tuple[np.ndarray, TablePlane]:
    """The object's mask: the one connected region of pixels above the table plane.

    Fits the table (`fit_table_plane`) on the valid pixels, keeps those more than
    ``min_height`` above it, labels them into 8-connected regions in the image, drops regions
    under ``min_blob_fraction`` of the image, and expects exactly one region to remain.

    Args:
        points: (H, W, 3) world points of every pixel, metres (any value where not valid).
        valid: (H, W) bool, pixels with a depth reading.
        eye: (3,) the camera position, world, metres.
        segmentation: Tolerances. Defaults to ``TableSegmentation()``.

    Returns:
        ``(mask, plane)``: (H, W) bool, the object's pixels, and the fitted plane.

    Raises:
        ValueError: If no plane can be fitted, no object stands above it ("no object above
            the table plane: ..."), or several do ("found N objects above the table plane
            ...: crop the frame, pass mask= or mode='scene'").
    """
    seg = segmentation or TableSegmentation()
    regions = _regions_above_table(points, valid, eye, seg)
    blobs, sizes = regions.kept, regions.sizes
    if not blobs:
        raise ValueError(
            f"no object above the table plane: {regions.above} pixels stand more than "
            f"{1000 * seg.min_height:g} mm above it, in no region of {regions.min_pixels} "
            "pixels or more; is the object in view?"
        )
    if len(blobs) > 1:
        listed = ", ".join(str(int(sizes[b - 1])) for b in blobs[:6])
        raise ValueError(
            f"found {len(blobs)} objects above the table plane (regions of {listed} pixels): "
            "crop the frame, pass mask= or mode='scene'"
        )
    return regions.labels == blobs[0], regions.plane


def segment_scene(
    points: np.ndarray,
    valid: np.ndarray,
    eye: np.ndarray,
    segmentation: TableSegmentation | None = None,
) -> tuple[np.ndarray, TablePlane]:
    """Every object on the table: one segment per connected region above the table plane.

    Fits the table (`fit_table_plane`) on the valid pixels, keeps those more than
    ``min_height`` above it and labels them into 8-connected regions of the image grid. A
    region is one segment, whatever it holds: objects that touch, or that overlap in the image
    (one in front of another, seen from this camera), are one region and so one segment; a
    segment is "one or more objects", not an instance. Regions smaller than
    ``min_blob_fraction`` of the image (16 pixels at 128 x 128) are noise (specks, flying
    pixels) and dropped. An empty table gives no segment (all 0), not an error.

    Args:
        points: (H, W, 3) world points of every pixel, metres (any value where not valid).
        valid: (H, W) bool, pixels with a depth reading.
        eye: (3,) the camera position, world, metres.
        segmentation: Tolerances. Defaults to ``TableSegmentation()``.

    Returns:
        ``(labels, plane)``: (H, W) int32 segment ids 1..K, 0 on the table, the background
        and pixels without a reading, numbered by size (1 the largest in pixels; equal sizes
        in raster order of their first pixel: top row first, then leftmost); and the plane.

    Raises:
        ValueError: If no plane can be fitted, or more than `MAX_SEGMENTS` regions remain
            ("found N regions above the table plane ...").
    """
    regions = _regions_above_table(points, valid, eye, segmentation or TableSegmentation())
    if len(regions.kept) > MAX_SEGMENTS:
        listed = ", ".join(str(int(regions.sizes[b - 1])) for b in regions.kept[:12])
        raise ValueError(
            f"found {len(regions.kept)} regions above the table plane (of {listed} pixels), "
            f"more than VRGraspClutter-v0's {MAX_SEGMENTS} object ids: crop the frame, or "
            "raise TableSegmentation.min_blob_fraction if the small ones are noise"
        )
    relabel = np.zeros(len(regions.sizes) + 1, dtype=np.int32)
    relabel[regions.kept] = np.arange(1, len(regions.kept) + 1, dtype=np.int32)
    return relabel[regions.labels], regions.plane


def _touches_every_border(mask: np.ndarray) -> bool:
    return bool(mask[0].any() and mask[-1].any() and mask[:, 0].any() and mask[:, -1].any())


def _object_mask(
    mask: np.ndarray | None,
    points: np.ndarray,
    valid: np.ndarray,
    eye: np.ndarray,
    segmentation: TableSegmentation | None,
) -> np.ndarray:
    """Object mode: (H, W) bool, the given mask or the one object above the table."""
    if mask is None:
        object_mask, _ = segment_above_table(points, valid, eye, segmentation)
    else:
        object_mask = mask != 0
        if not object_mask.any():
            raise ValueError("mask is empty: the object is out of view")
        if not (object_mask & valid).any():
            raise ValueError("no pixel under the mask has a depth reading in [near, far)")
    if _touches_every_border(object_mask):
        raise ValueError(
            "the object fills the frame (its mask touches all four image borders): move the "
            "camera back or widen the view"
        )
    return object_mask


def _scene_labels(
    labels: np.ndarray | None,
    points: np.ndarray,
    valid: np.ndarray,
    eye: np.ndarray,
    segmentation: TableSegmentation | None,
) -> np.ndarray:
    """Scene mode: (H, W) int32 segment ids, the given label image or `segment_scene`'s."""
    if labels is None:
        ids, _ = segment_scene(points, valid, eye, segmentation)
    else:
        if labels.dtype != np.bool_ and not np.issubdtype(labels.dtype, np.integer):
            raise ValueError(
                "in mode='scene', mask is a label image: integer segment ids, 0 for table and "
                f"background, got dtype {labels.dtype}"
            )
        low, high = int(labels.min()), int(labels.max())
        if low < 0 or high > MAX_SEGMENTS:
            raise ValueError(
                f"in mode='scene', mask's segment ids must be in 0..{MAX_SEGMENTS} "
                f"(VRGraspClutter-v0's object ids), got {low}..{high}"
            )
        ids = labels.astype(np.int32)
        blind = [int(i) for i in np.unique(ids[ids > 0]) if not (valid & (ids == i)).any()]
        if blind:
            raise ValueError(f"no pixel of segment(s) {blind} has a depth reading in [near, far)")
    for i in np.unique(ids[ids > 0]):
        if _touches_every_border(ids == i):
            raise ValueError(
                f"segment {int(i)} fills the frame (it touches all four image borders): move "
                "the camera back or widen the view"
            )
    return ids


def observation_from_rgbd(
    rgb: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,  # noqa: N803
    cam_to_world: np.ndarray,
    depth_scale: float = 0.001,
    mask: np.ndarray | None = None,
    near: float = 0.1,
    far: float = 2.5,
    segmentation: TableSegmentation | None = None,
    mode: str = "object",
) -> dict[str, np.ndarray]:
    """Build VRGrasp-v0's (or VRGraspClutter-v0's) observation dict from an OpenCV frame.

    Object mode (``mode="object"``, the default) expects one object on the table and returns
    VRGrasp-v0's observation: its ``mask`` is the one connected region standing above the
    fitted table plane (`segment_above_table`), and a frame with several raises.

    Scene mode (``mode="scene"``) returns VRGraspClutter-v0's observation, for a table with any
    number of objects: ``segmentation`` holds one segment per connected region of pixels
    above the table plane (`segment_scene`) and ``mask`` is 1 on any segment. What a segment
    is, exactly:

    - A segment is a connected region (8-connected on the image grid) of pixels more than
      ``segmentation.min_height`` (5 mm) above the table plane. It is not an instance: objects
      that touch merge into one segment, and so do objects that overlap in the image (one in
      front of another, seen from this camera) even if apart on the table. A planner that
      picks a segment may thus get several objects.
    - Regions smaller than ``segmentation.min_blob_fraction`` of the image (0.1 %: 16 pixels
      at 128 x 128, 307 at 640 x 480) are noise (specks, flying pixels) and dropped; their
      pixels read 0 in ``segmentation`` and ``mask``.
    - Segment ids are 1..K by size, 1 the largest in pixels (equal sizes in raster order of
      their first pixel: top row first, then leftmost); 0 is the table, the background and
      every pixel without a reading. The ids are this frame's: unlike the env's, they do not
      follow an object from one frame to the next.
    - At most `MAX_SEGMENTS` (10, the env's object ids) segments; more raise. An empty table
      gives an all-zero ``segmentation`` (the env's observation once a round is cleared).
    - ``mask=`` in scene mode is a label image of your own (integer ids 0..10, 0 for table and
      background), kept as it is: pass an instance segmentation to split what touches.

    Args:
        rgb: (H, W, 3) uint8 colour image, RGB order (convert OpenCV's BGR first).
        depth: (H, W) or (H, W, 1) depth along the optical axis: integer sensor units (uint16
            as RealSense hands it over) scaled by ``depth_scale``, or float metres (not
            scaled). 0, NaN and inf mean no reading.
        K: (3, 3) OpenCV intrinsics ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels, pixel
            centres at integer coordinates.
        cam_to_world: (4, 4) rigid pose of the OpenCV camera frame (x right, y down, z forward)
            in the world, metres.
        depth_scale: Metres per unit of integer depth. Defaults to 0.001 (millimetres).
        mask: (H, W) or (H, W, 1). Object mode: nonzero on the object. Scene mode: integer
            segment ids 0..`MAX_SEGMENTS`. Defaults to None: segmented above the table plane.
        near: Near clipping plane of the observation's projection matrix, metres; readings
            closer count as no reading. Defaults to 0.1 (the env's).
        far: Far clipping plane, metres; readings at or beyond it, and pixels without a
            reading, read ``far``. Defaults to 2.5 (the env's).
        segmentation: Tolerances of the mask-free segmentation. Defaults to
            ``TableSegmentation()``.
        mode: One of `SEGMENTATION_MODES`: ``"object"`` or ``"scene"``. Defaults to
            ``"object"``.

    Returns:
        The observation: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W, 1) float32 metres,
        ``mask`` (H, W, 1) uint8 0/1, ``view_matrix`` and ``projection_matrix`` (16,) float32,
        pybullet/OpenGL column-major; in scene mode also ``segmentation`` (H, W, 1) int32
        segment ids, 0 for table and background.

    Raises:
        ValueError: If an input is malformed (shapes, dtypes, sizes that differ, an unknown
            mode, a scene-mode label image that is not integer ids 0..10), ``K`` or
            ``cam_to_world`` is degenerate, no pixel has a depth reading in ``[near, far)``,
            the mask (or a segment) is empty of depth readings, the object (or a segment)
            fills the frame (touches all four borders), or the segmentation finds no table;
            in object mode also if the mask is empty or the segmentation finds no object or
            several; in scene mode if it finds more than `MAX_SEGMENTS` regions.
    """
    if not isinstance(mode, str) or mode not in SEGMENTATION_MODES:
        raise ValueError(f"mode must be one of {SEGMENTATION_MODES}, got {mode!r}")
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    depth = _image_2d(depth, "depth")
    sizes = {"rgb": rgb.shape[:2], "depth": depth.shape}
    if mask is not None:
        mask = _image_2d(mask, "mask")
        sizes["mask"] = mask.shape
    if len(set(sizes.values())) > 1:
        raise ValueError(f"rgb, depth and mask must share one (H, W) size, got {sizes}")
    height, width = depth.shape
    for name, value in (("near", near), ("far", far)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
            raise ValueError(f"{name} must be metres, got {value!r}")
    if not (np.isfinite(far) and 0.0 < near < far):
        raise ValueError(f"need 0 < near < far metres, got near={near!r}, far={far!r}")
    k = check_intrinsic(K, width, height)
    pose = check_cam_to_world(cam_to_world)

    metres = _depth_metres(depth, depth_scale)
    far_read = far * (1.0 - _FAR_MARGIN)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(metres) & (metres >= near) & (metres < far_read)
    if not valid.any():
        raise ValueError(
            f"depth has no valid reading: every pixel is 0, NaN, inf or outside [near, far) = "
            f"[{near}, {far}) metres (is depth_scale right? got {depth_scale!r})"
        )
    intrinsic = k.copy()
    intrinsic[0, 2] += 0.5  # OpenCV's integer pixel centres -> grasp_env.camera's half-pixel
    intrinsic[1, 2] += 0.5
    points = depth_to_points_cam(np.where(valid, metres, 0.0), intrinsic)
    points = points @ pose[:3, :3].T + pose[:3, 3]
    extra: dict[str, np.ndarray] = {}
    if mode == "object":
        object_mask = _object_mask(mask, points, valid, pose[:3, 3], segmentation)
    else:
        ids = _scene_labels(mask, points, valid, pose[:3, 3], segmentation)
        object_mask = ids > 0
        extra["segmentation"] = ids[:, :, None]
    return {
        "rgb": rgb.copy(),
        "depth": np.where(valid, metres, far).astype(np.float32)[:, :, None],
        "mask": object_mask.astype(np.uint8)[:, :, None],
        **extra,
        "view_matrix": view_matrix_from_cam2world_cv(pose),
        "projection_matrix": projection_matrix_from_intrinsic(intrinsic, width, height, near, far),
    }


def to_opencv(
    observation: Mapping, depth_scale: float = 0.001
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """An observation as an RGBD driver hands a frame over (the inverse of the above).

    Args:
        observation: VRGrasp-v0's observation dict.
        depth_scale: Metres per depth unit. Defaults to 0.001 (millimetres).

    Returns:
        ``(rgb, depth, K, cam_to_world)``: (H, W, 3) uint8; (H, W) uint16 depth in units of
        ``depth_scale``, rounded, 0 where the observation shows background (at ``far``) or the
        depth does not fit in uint16; (3, 3) float64 OpenCV ``K`` (integer pixel centres);
        (4, 4) float64 OpenCV camera-to-world. The observation's near and far planes are
        ``grasp_env.camera.near_far(observation["projection_matrix"])``.
    """
    obs = check_observation(observation)
    if not (np.isfinite(depth_scale) and depth_scale > 0.0):
        raise ValueError(f"depth_scale must be > 0 metres per unit, got {depth_scale!r}")
    depth, proj = obs["depth"], obs["projection_matrix"]
    height, width = depth.shape
    _, far = near_far(proj)
    units = np.round(depth / depth_scale)
    no_reading = (depth >= far * (1.0 - _FAR_MARGIN)) | (units > np.iinfo(np.uint16).max)
    depth_units = np.where(no_reading, 0, units).astype(np.uint16)
    k = intrinsic_cv(proj, width, height)
    k[0, 2] -= 0.5
    k[1, 2] -= 0.5
    return obs["rgb"].copy(), depth_units, k, cam2world_cv(obs["view_matrix"])
