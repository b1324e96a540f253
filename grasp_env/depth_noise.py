"""Sensor room: a depth-noise model of real RGBD cameras, applied to observations (numpy, scipy).

A simulated depth image is exact; a RealSense's is not. `apply_depth_noise` corrupts a depth
image the way such sensors do, and `noisy_observation` does it to an observation dict, so the
critic, the planners and the mask-free segmentation can be trained and tested on what a real
camera hands over. It imports neither torch nor pybullet.

What `DepthNoise` models (each term can be switched off):

- **axial noise** along the optical axis, Gaussian with a standard deviation that grows with
  the square of the distance, as a stereo camera's depth error does (Intel's RMS-error model
  ``z**2 * subpixel / (focal_px * baseline)``);
- **holes at grazing angles**: where the surface normal, estimated from the depth image, turns
  away from the viewing ray, readings drop out, more often the more grazing the angle;
- **holes at depth edges** (discontinuities: an object's silhouette against the table or the
  background, a mug's rim in front of its inside), where stereo matching fails;
- optionally, **random dropout specks** (small round holes anywhere), a **lateral jitter**
  (each pixel reads a neighbour's depth, as GIGA's ``trans`` noise), a per-image **depth
  scale** and a smooth **correlated** offset field (Dex-Net's and GIGA's ``dex`` noise), and a
  **quantization** of the depth (a uint16 millimetre stream).

A hole reads the far plane: that is how VRGrasp-v0's observation marks "no reading" (its
background reads ``far``; `grasp_env.rgbd.observation_from_rgbd` maps a driver's 0 to ``far``
too), and what the critic, `agents.geometry` and `grasp_env.camera.backproject_depth` skip.

Determinism: every random number comes from the `numpy.random.Generator` passed in, drawn in
one fixed order whatever the knobs (`apply_depth_noise` lists it), so a generator in a given
state always gives the same noisy image, and switching one term off leaves the others' draws
as they were.

Use from a dataset generator (or anywhere an observation is made)::

    from grasp_env.depth_noise import DepthNoise, noisy_observation
    rng = np.random.default_rng(np.random.SeedSequence([master_seed, record_id, view]))
    obs = noisy_observation(obs, DepthNoise(), rng)   # a new dict; obs itself is unchanged

VRGrasp-v0 takes a `DepthNoise` as its ``depth_noise`` argument (and reset option).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from grasp_env.camera import intrinsic_cv, near_far
from grasp_env.validation import positive_int

__all__ = [
    "MASK_MODES",
    "NAMED_MODELS",
    "DepthNoise",
    "apply_depth_noise",
    "named_depth_noise",
    "noisy_observation",
]

MASK_MODES: tuple[str, ...] = ("keep", "valid")
"""What `noisy_observation` does with the mask: keep it, or clear it where a hole is."""
# Relative margin below `far` under which a depth counts as a reading (as grasp_env.camera).
_FAR_MARGIN = 1e-4


def _number(name: str, value: object, low: float = 0.0, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"DepthNoise.{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"DepthNoise.{name} must be in [{low}, {high}], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class DepthNoise:
    """How a depth image is corrupted (see the module doc); the defaults mimic a D435.

    Attributes:
        axial_sigma (float): Standard deviation of the axial noise at 1 m, metres; at depth
            ``z`` it is ``axial_sigma * z**2``. Defaults to 0.004: Intel's RMS-error model
            ``z**2 * subpixel / (focal_px * baseline)`` for a D435 (baseline 50 mm, 848 x 480
            depth at 87 degrees horizontal field of view, so about 447 px, subpixel 0.08) gives
            3.6 mm at 1 m, rounded up: 1 mm at 0.5 m.
        grazing_deg (tuple[float, float]): Angles between the surface normal and the viewing
            ray, degrees, between which the chance of a hole ramps linearly from 0 to 1 (0 <=
            first <= second <= 90). Defaults to (75, 88): a D435 still reads a table seen
            15 degrees above its plane, and loses surfaces seen nearly edge-on.
        edge_threshold (float): A depth step between neighbouring pixels larger than this many
            pixel footprints (``z / focal_px``, metres) is a depth edge, whatever the resolution;
            20 is a surface tilted 87 degrees away from the ray, so slanted planes are not edges
            but silhouettes are. Defaults to 20.
        edge_probability (float): Chance that a pixel on a depth edge (either side) is a hole.
            Defaults to 0.5 (ragged edges, as stereo matching leaves them).
        edge_width_px (int): Pixels within this many of an edge count as on it, >= 1. Defaults
            to 1.
        speck_probability (float): Chance that a pixel seeds a round dropout speck. Defaults to
            0 (off).
        speck_radius_px (int): Radius of a speck, pixels, >= 0 (0: the one pixel). Defaults
            to 1.
        lateral_sigma_px (float): Each pixel reads the depth of the pixel at a Gaussian offset
            of this standard deviation, pixels, rounded (GIGA's ``trans`` noise uses 1).
            Defaults to 0 (off).
        scale_sigma (float): The whole image's depth is multiplied by one factor of mean 1 and
            this standard deviation (Dex-Net and GIGA draw it from gamma(1000, 0.001): 0.0316).
            Defaults to 0 (off).
        correlated_sigma (float): Standard deviation of a smooth offset field, metres: Gaussian
            values on a grid `correlated_scale` pixels apart, interpolated bilinearly (GIGA's
            ``dex`` noise uses 0.005 at scale 4). Defaults to 0 (off).
        correlated_scale (int): Spacing of that grid, pixels, >= 1. Defaults to 4.
        quantization (float): Readings are rounded to multiples of this, metres (0.001 for a
            uint16 millimetre stream). Defaults to 0 (off).
    """

    axial_sigma: float = 0.004
    grazing_deg: tuple[float, float] = (75.0, 88.0)
    edge_threshold: float = 20.0
    edge_probability: float = 0.5
    edge_width_px: int = 1
    speck_probability: float = 0.0
    speck_radius_px: int = 1
    lateral_sigma_px: float = 0.0
    scale_sigma: float = 0.0
    correlated_sigma: float = 0.0
    correlated_scale: int = 4
    quantization: float = 0.0

    def __post_init__(self) -> None:
        for name, high in (
            ("axial_sigma", 1.0),
            ("edge_threshold", math.inf),
            ("edge_probability", 1.0),
            ("speck_probability", 1.0),
            ("lateral_sigma_px", 100.0),
            ("scale_sigma", 0.5),
            ("correlated_sigma", 1.0),
            ("quantization", 1.0),
        ):
            object.__setattr__(self, name, _number(name, getattr(self, name), 0.0, high))
        try:
            low, high = (float(v) for v in self.grazing_deg)
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"DepthNoise.grazing_deg must be a (start, full) pair of degrees, got "
                f"{self.grazing_deg!r}"
            ) from err
        if not (0.0 <= low <= high <= 90.0):
            raise ValueError(
                f"DepthNoise.grazing_deg must satisfy 0 <= start <= full <= 90 degrees, got "
                f"{self.grazing_deg!r}"
            )
        object.__setattr__(self, "grazing_deg", (low, high))
        positive_int("DepthNoise.edge_width_px", self.edge_width_px)
        positive_int("DepthNoise.speck_radius_px", self.speck_radius_px, minimum=0)
        positive_int("DepthNoise.correlated_scale", self.correlated_scale)

    @classmethod
    def giga(cls) -> DepthNoise:
        """GIGA's (and Dex-Net's) ``dex`` noise: a per-image scale and a smooth offset field.

        Gamma(1000, 0.001) scale (standard deviation 0.0316) and 5 mm Gaussian values 4 pixels
        apart, interpolated; no per-pixel noise and no holes. (GIGA adds the field to half of
        its images; here it is always added.)
        """
        return cls(
            axial_sigma=0.0,
            grazing_deg=(90.0, 90.0),
            edge_probability=0.0,
            scale_sigma=math.sqrt(1000.0) * 0.001,
            correlated_sigma=0.005,
            correlated_scale=4,
        )


NAMED_MODELS: tuple[str, ...] = ("none", "default", "giga")
"""The models `named_depth_noise` knows (the CLI's and the benchmarks' ``--depth-noise``)."""


def named_depth_noise(name: str) -> DepthNoise | None:
    """The depth-noise model called ``name`` (one of `NAMED_MODELS`).

    ``"none"`` is None, ``"default"`` `DepthNoise()` (RealSense-like), ``"giga"``
    `DepthNoise.giga`.

    Raises:
        ValueError: for a name not in `NAMED_MODELS`.
    """
    if name not in NAMED_MODELS:
        raise ValueError(f"depth noise must be one of {list(NAMED_MODELS)}, got {name!r}")
    return {"none": None, "default": DepthNoise(), "giga": DepthNoise.giga()}[name]


def _depth_image(depth: object) -> tuple[np.ndarray, tuple[int, ...]]:
    array = np.asarray(depth)
    shape = array.shape
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim != 2 or 0 in array.shape:
        raise ValueError(f"depth must have shape (H, W) or (H, W, 1), got shape {shape}")
    if not np.issubdtype(array.dtype, np.floating):
        raise ValueError(f"depth must be float metres, got {array.dtype}")
    return array.astype(np.float64), shape


def _edges(depth: np.ndarray, fx: float, fy: float, threshold: float) -> np.ndarray:
    """(H, W) bool: pixels whose 4-neighbour's depth steps more than `threshold` footprints."""
    edge = np.zeros(depth.shape, dtype=bool)
    for axis, focal in ((1, fx), (0, fy)):
        a = depth[:, :-1] if axis == 1 else depth[:-1]
        b = depth[:, 1:] if axis == 1 else depth[1:]
        step = np.abs(a - b) > threshold * np.minimum(a, b) / focal
        if axis == 1:
            edge[:, :-1] |= step
            edge[:, 1:] |= step
        else:
            edge[:-1] |= step
            edge[1:] |= step
    return edge


def _grazing_angle(
    depth: np.ndarray, valid: np.ndarray, edge: np.ndarray, intrinsic: np.ndarray
) -> np.ndarray:
    """(H, W) degrees between the depth image's normal and the viewing ray (0 where unknown)."""
    h, w = depth.shape
    v, u = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(intrinsic).T
    points = rays * depth[..., None]  # (H, W, 3) camera frame, metres
    smooth = valid & ~edge
    angle = np.zeros((h, w))
    inner = (slice(1, -1), slice(1, -1))
    du = points[1:-1, 2:] - points[1:-1, :-2]
    dv = points[2:, 1:-1] - points[:-2, 1:-1]
    ok = smooth[inner] & smooth[1:-1, 2:] & smooth[1:-1, :-2] & smooth[2:, 1:-1]
    ok &= smooth[:-2, 1:-1]
    normal = np.cross(du, dv)
    length = np.linalg.norm(normal, axis=-1) * np.linalg.norm(rays[inner], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cosine = np.abs(np.einsum("ijk,ijk->ij", normal, rays[inner])) / length
    good = ok & (length > 0.0)
    angle[inner] = np.where(good, np.degrees(np.arccos(np.clip(cosine, 0.0, 1.0))), 0.0)
    return angle


def _correlated_field(coarse: np.ndarray, scale: int, h: int, w: int) -> np.ndarray:
    """Bilinear interpolation of a coarse grid, `scale` pixels apart, at every pixel."""
    rows = (np.arange(h) + 0.5) / scale
    cols = (np.arange(w) + 0.5) / scale
    grid_r, grid_c = np.meshgrid(rows, cols, indexing="ij")
    return ndimage.map_coordinates(coarse, [grid_r, grid_c], order=1, mode="nearest")


def _hole_value(depth: np.ndarray, far: float, far_read: float) -> float:
    """What no reading reads: the image's own background value, else the far plane.

    (A float32 projection matrix gives the far plane a few ulps off the renderer's.)
    """
    background = depth[depth >= far_read]
    return float(background.max()) if background.size else far


def apply_depth_noise(
    depth: np.ndarray,
    projection_matrix: np.ndarray,
    noise: DepthNoise,
    rng: np.random.Generator,
) -> np.ndarray:
    """Corrupt a depth image as a real RGBD sensor would (see the module doc).

    The steps, in order: the lateral jitter (each pixel takes the depth of a pixel at a
    rounded Gaussian offset, background included, so silhouettes fray); depth edges and
    grazing angles found on that image; holes drawn at edges (`edge_probability`), at grazing
    angles (the ramp of `grazing_deg`) and as specks; the depth scaled, offset by the
    correlated field, the axial noise added (``axial_sigma * z**2``) and quantized; holes and
    readings pushed out of ``[near, far)`` set to ``far``. Pixels that read ``far`` on input
    (background) stay ``far``.

    Random draws, always all of them and in this order, whatever the knobs: the lateral
    offsets (2, H, W) standard normal, the axial noise (H, W) standard normal, the holes (H, W)
    uniform, the speck seeds (H, W) uniform, the scale (one standard normal), the correlated
    grid (ceil(H / s) + 1, ceil(W / s) + 1) standard normal with ``s = correlated_scale``.

    Args:
        depth: (H, W) or (H, W, 1) float depth along the optical axis, metres, background at
            the far plane (VRGrasp-v0's ``obs["depth"]``).
        projection_matrix: (16,) the image's OpenGL projection matrix, column-major (its
            intrinsics give the normals and the pixel footprint; its far plane the background).
        noise: The noise model.
        rng: The only source of randomness.

    Returns:
        The noisy depth, the shape and dtype of `depth`, metres; holes read what the input's
        background reads (the far plane where it has none).

    Raises:
        TypeError: If `noise` is not a `DepthNoise` or `rng` not a `numpy.random.Generator`.
        ValueError: If `depth` is not a float (H, W) image, holds NaN, inf or negative values,
            or `projection_matrix` is not a pinhole projection.
    """
    if not isinstance(noise, DepthNoise):
        raise TypeError(f"noise must be a DepthNoise, got {type(noise).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    clean, shape = _depth_image(depth)
    if not np.isfinite(clean).all() or (clean < 0.0).any():
        raise ValueError("depth must be finite metres >= 0 (no reading reads the far plane)")
    h, w = clean.shape
    intrinsic = intrinsic_cv(projection_matrix, w, h)
    near, far = near_far(projection_matrix)
    far_read = far * (1.0 - _FAR_MARGIN)

    lateral = rng.standard_normal((2, h, w))
    axial = rng.standard_normal((h, w))
    hole_draw = rng.random((h, w))
    speck_draw = rng.random((h, w))
    scale = float(rng.standard_normal())
    s = noise.correlated_scale
    coarse = rng.standard_normal((math.ceil(h / s) + 1, math.ceil(w / s) + 1))

    if noise.lateral_sigma_px > 0.0:
        rows, cols = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
        rows = np.clip(np.rint(rows + noise.lateral_sigma_px * lateral[0]), 0, h - 1)
        cols = np.clip(np.rint(cols + noise.lateral_sigma_px * lateral[1]), 0, w - 1)
        clean = clean[rows.astype(np.int64), cols.astype(np.int64)]
    valid = (clean > 0.0) & (clean < far_read)
    edge = _edges(clean, intrinsic[0, 0], intrinsic[1, 1], noise.edge_threshold)
    if noise.edge_width_px > 1:
        edge = ndimage.binary_dilation(edge, iterations=noise.edge_width_px - 1)
    probability = np.where(edge, noise.edge_probability, 0.0)
    start, full = noise.grazing_deg
    if start < 90.0:
        angle = _grazing_angle(clean, valid, edge, intrinsic)
        if full > start:
            ramp = np.clip((angle - start) / (full - start), 0.0, 1.0)
        else:
            ramp = (angle >= start).astype(np.float64)
        probability = np.maximum(probability, np.where(angle > 0.0, ramp, 0.0))
    holes = hole_draw < probability
    if noise.speck_probability > 0.0:
        seeds = speck_draw < noise.speck_probability
        r = noise.speck_radius_px
        if r > 0:
            y, x = np.mgrid[-r : r + 1, -r : r + 1]
            seeds = ndimage.binary_dilation(seeds, structure=x**2 + y**2 <= r * r)
        holes |= seeds

    noisy = clean * (1.0 + noise.scale_sigma * scale)
    if noise.correlated_sigma > 0.0:
        noisy = noisy + noise.correlated_sigma * _correlated_field(coarse, s, h, w)
    noisy = noisy + noise.axial_sigma * clean**2 * axial
    if noise.quantization > 0.0:
        noisy = np.rint(noisy / noise.quantization) * noise.quantization
    keep = valid & ~holes & (noisy >= near) & (noisy < far_read)
    out = np.where(keep, noisy, _hole_value(clean, far, far_read)).astype(np.asarray(depth).dtype)
    return out.reshape(shape)


def noisy_observation(
    observation: Mapping,
    noise: DepthNoise,
    rng: np.random.Generator,
    mask: str = "keep",
) -> dict[str, np.ndarray]:
    """A new observation whose depth is `apply_depth_noise`'s; the other arrays are copies.

    Args:
        observation: VRGrasp-v0's observation dict (depth (H, W, 1) float32 metres, mask,
            projection_matrix (16,), ...); it is not modified.
        noise: The noise model.
        rng: The only source of randomness.
        mask: ``"keep"`` (default): the mask stays the renderer's silhouette, holes included,
            as an instance segmentation of the colour image would give it (a hole under the
            mask reads ``far``, which every reader of masked depth skips); ``"valid"``: the
            mask is cleared where the noisy depth has no reading, as a segmentation of the
            depth image would give it.

    Returns:
        The observation, every key of the input, the depth noisy.

    Raises:
        ValueError: For an unknown `mask`, or a missing or malformed depth or projection
            matrix.
    """
    if mask not in MASK_MODES:
        raise ValueError(f"mask must be one of {MASK_MODES}, got {mask!r}")
    if not isinstance(observation, Mapping):
        raise TypeError(f"observation must be a dict, got {type(observation).__name__}")
    missing = [k for k in ("depth", "projection_matrix") if k not in observation]
    if missing:
        raise ValueError(f"observation lacks {missing}; pass VRGrasp-v0's observation dict")
    out = {key: np.array(value, copy=True) for key, value in observation.items()}
    out["depth"] = apply_depth_noise(out["depth"], out["projection_matrix"], noise, rng)
    if mask == "valid" and "mask" in out:
        _, far = near_far(out["projection_matrix"])
        seen = (np.asarray(out["depth"]) < far * (1.0 - _FAR_MARGIN)).reshape(out["mask"].shape)
        out["mask"] = np.where(seen, out["mask"], 0).astype(out["mask"].dtype)
    return out
