"""Camera room: viewpoints, pybullet-compatible matrices and image conversions (pure numpy).

This module never imports pybullet. It computes the view and projection matrices that
``World.render`` (in ``grasp_env/sim/``) hands to ``getCameraImage``, and converts what comes
back (the OpenGL z-buffer, the segmentation) into observations and 3D points.

Conventions:

- ``view_matrix`` and ``projection_matrix`` are pybullet's: (16,) float32, OpenGL, flattened
  column-major, exactly what ``pybullet.computeViewMatrix`` and
  ``pybullet.computeProjectionMatrixFOV`` return. ``view_matrix_4x4`` and
  ``projection_matrix_4x4`` turn them into row-major (4, 4) arrays usable as ``M @ x``.
- The OpenGL camera frame (``*_gl``): x right, y up, the camera looks down -z.
  The OpenCV camera frame (``*_cv``): x right, y down, z forward (along the optical axis).
- Pixel coordinates ``(u, v)``: u to the right (column), v down (row), continuous, with the
  image covering ``[0, W] x [0, H]``; pixel ``(row i, column j)`` covers
  ``[j, j + 1) x [i, i + 1)`` and its centre is at ``(u, v) = (j + 0.5, i + 0.5)``. Hence the
  principal point of a centred frustum is ``(cx, cy) = (W / 2, H / 2)``. To use OpenCV's
  integer-centre convention subtract 0.5 from ``cx`` and ``cy``.
- The two renderers sample pixels at different places: OpenGL/EGL at the pixel centre,
  TinyRenderer at ``(j, i + 1)`` (measured on pybullet 3.2.7). ``render_projection_matrix``
  shifts the frustum handed to the renderer so that both sample the nominal camera at pixel
  centres; observations carry the nominal matrices. Rendering recipe::

      view, proj = camera_matrices(viewpoint, config)          # what the observation carries
      render_proj = render_projection_matrix(proj, config.width, config.height, config.renderer)
      rgb, zbuffer, seg = world.render(view, render_proj, config.width, config.height,
                                       config.renderer)
      depth = linearize_depth(zbuffer, config.near, config.far)

- Depth is metres along the optical axis (the OpenCV z, i.e. -z in the OpenGL camera frame),
  not the Euclidean distance to the eye. Background (z-buffer 1) becomes ``far``.
- Angles are degrees only where the name says so (``elevation_deg``, ``fov_deg``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from grasp_env.validation import config_from_mapping, positive_int

RENDERERS: tuple[str, ...] = ("tiny", "egl")
"""Renderer names ``World.render`` accepts: CPU TinyRenderer or the GPU EGL plugin."""

ELEVATIONS_DEG: tuple[float, ...] = (15.0, 30.0, 45.0, 60.0)
"""The paper's four camera elevations above the table plane, degrees."""
TRAIN_ELEVATIONS_DEG: tuple[float, ...] = (15.0, 45.0)
"""Elevations seen in training, degrees."""
NOVEL_ELEVATIONS_DEG: tuple[float, ...] = (30.0, 60.0)
"""Elevations held out as novel views, degrees."""

SAMPLE_OFFSETS: dict[str, tuple[float, float]] = {"tiny": (0.0, 1.0), "egl": (0.5, 0.5)}
"""Where each renderer samples pixel (row i, column j) of its frustum: at ``(j + du, i + dv)``."""

# Relative margin below `far` under which a depth counts as geometry rather than background;
# it absorbs the float32 round trip of `far` through the projection matrix.
_FAR_MARGIN = 1e-4

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraConfig:
    """Intrinsics, clipping planes, placement and renderer of the single-view RGBD camera.

    Attributes:
        width (int): Image width in pixels. Defaults to 128.
        height (int): Image height in pixels. Defaults to 128.
        fov_deg (float): Vertical field of view in degrees, in (0, 180). Defaults to 45.
        near (float): Near clipping plane in metres, > 0. Defaults to 0.1.
        far (float): Far clipping plane in metres, > near; background depth reads ``far``.
            Defaults to 2.5.
        distance (float): Distance from the eye to the aim point in metres, in (near, far).
            Defaults to 0.5.
        target_height (float): The aim point is the object's placement point raised by this
            much, metres. Defaults to 0.09.
        renderer (str): ``"tiny"`` (CPU TinyRenderer) or ``"egl"`` (GPU EGL plugin).
            Defaults to ``"tiny"``.
    """

    width: int = 128
    height: int = 128
    fov_deg: float = 45.0
    near: float = 0.1
    far: float = 2.5
    distance: float = 0.5
    target_height: float = 0.09
    renderer: str = "tiny"

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            object.__setattr__(
                self, name, positive_int(f"CameraConfig.{name}", getattr(self, name))
            )
        for name in ("fov_deg", "near", "far", "distance", "target_height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"CameraConfig.{name} must be a real number, got {value!r}")
            if not np.isfinite(value):
                raise ValueError(f"CameraConfig.{name} must be finite, got {value!r}")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(
                f"CameraConfig.fov_deg must be in (0, 180) degrees, got {self.fov_deg!r}"
            )
        if self.near <= 0.0:
            raise ValueError(f"CameraConfig.near must be > 0 metres, got {self.near!r}")
        if self.far <= self.near:
            raise ValueError(
                f"CameraConfig.far must be greater than near ({self.near!r}), got {self.far!r}"
            )
        if not self.near < self.distance < self.far:
            raise ValueError(
                f"CameraConfig.distance must be in (near, far) = ({self.near!r}, {self.far!r}) "
                f"metres, got {self.distance!r}"
            )
        if self.renderer not in RENDERERS:
            raise ValueError(
                f"CameraConfig.renderer must be one of {RENDERERS}, got {self.renderer!r}"
            )

    @property
    def aspect(self) -> float:
        """Width over height."""
        return self.width / self.height

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-serialisable dict (every field)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CameraConfig:
        """Rebuild a config from `to_dict`'s output; fields left out take their defaults.

        Args:
            data: Field names to values.

        Returns:
            The validated config.

        Raises:
            ValueError: If `data` is not a mapping, names an unknown field, or a value is
                invalid.
        """
        return config_from_mapping(cls, data)


@dataclass(frozen=True)
class Viewpoint:
    """Where the camera is: spherical coordinates about the point it looks at.

    Attributes:
        elevation_deg (float): Angle of the eye above the table plane (xy), degrees, in (-90, 90).
        azimuth_deg (float): Angle of the eye about +z, measured from +x, degrees.
        distance (float): Eye-to-target distance, metres, > 0.
        target (tuple[float, float, float]): The aim point, world frame, metres.
    """

    elevation_deg: float
    azimuth_deg: float
    distance: float
    target: tuple[float, float, float]

    def __post_init__(self) -> None:
        target = np.asarray(self.target, dtype=np.float64)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"Viewpoint.target must be 3 finite numbers, got {self.target!r}")
        object.__setattr__(self, "target", tuple(float(x) for x in target))
        for name in ("elevation_deg", "azimuth_deg", "distance"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ValueError(f"Viewpoint.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not -90.0 < self.elevation_deg < 90.0:
            # At +-90 the view direction is parallel to the +z up vector: no unique view matrix.
            raise ValueError(
                f"Viewpoint.elevation_deg must be in (-90, 90) degrees, got {self.elevation_deg!r}"
            )
        if self.distance <= 0.0:
            raise ValueError(f"Viewpoint.distance must be > 0 metres, got {self.distance!r}")

    @property
    def eye(self) -> np.ndarray:
        """(3,) float64: the eye position in the world frame, metres."""
        return eye_position(self.target, self.distance, self.elevation_deg, self.azimuth_deg)


def _vector(value: Sequence[float] | np.ndarray, name: str, size: int = 3) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def _flat16(matrix: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    # A (4, 4) input is refused: it is ambiguous whether it is row- or column-major.
    array = np.asarray(matrix, dtype=np.float64)
    if array.shape != (16,):
        raise ValueError(
            f"{name} must be pybullet's flat (16,) column-major matrix, got shape {array.shape}"
        )
    return array


def _depth_2d(depth: np.ndarray, name: str = "depth") -> np.ndarray:
    array = np.asarray(depth)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"{name} must have shape (H, W) or (H, W, 1), got shape {array.shape}")
    return array


def eye_position(
    target: Sequence[float] | np.ndarray,
    distance: float,
    elevation_deg: float,
    azimuth_deg: float,
) -> np.ndarray:
    """Eye position on a sphere about ``target``.

    Args:
        target ((3,) float): The aim point, world frame, metres.
        distance (float): Eye-to-target distance, metres.
        elevation_deg (float): Angle above the table plane (xy), degrees.
        azimuth_deg (float): Angle about +z measured from +x, degrees.

    Returns:
        (3,) float64: ``target + distance * (cos e cos a, cos e sin a, sin e)``, metres.
    """
    target = _vector(target, "target")
    elevation, azimuth = np.deg2rad(elevation_deg), np.deg2rad(azimuth_deg)
    direction = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    return target + float(distance) * direction


def look_at_view_matrix(
    eye: Sequence[float] | np.ndarray,
    target: Sequence[float] | np.ndarray,
    up: Sequence[float] | np.ndarray = (0.0, 0.0, 1.0),
) -> np.ndarray:
    """World-to-camera matrix of a camera at ``eye`` looking at ``target`` (gluLookAt).

    Equal to ``pybullet.computeViewMatrix(eye, target, up)``.

    Args:
        eye ((3,) float): Camera position, world frame, metres.
        target ((3,) float): Point the optical axis passes through, world frame, metres.
        up ((3,) float, optional): World direction that appears up in the image; must not be
            parallel to the view direction. Defaults to +z.

    Returns:
        (16,) float32: OpenGL view matrix, flattened column-major.

    Raises:
        ValueError: If eye equals target or the view direction is parallel to ``up``.
    """
    eye, target, up = _vector(eye, "eye"), _vector(target, "target"), _vector(up, "up")
    forward = target - eye
    if np.linalg.norm(forward) < 1e-12:
        raise ValueError(f"eye and target must differ, both are {eye}")
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, up)
    if np.linalg.norm(side) < 1e-9 * max(np.linalg.norm(up), 1e-300):
        raise ValueError(f"up {up} must not be parallel to the view direction {forward}")
    side /= np.linalg.norm(side)
    true_up = np.cross(side, forward)
    rows = np.eye(4)
    rows[0, :3], rows[1, :3], rows[2, :3] = side, true_up, -forward
    rows[:3, 3] = -rows[:3, :3] @ eye
    return rows.T.reshape(16).astype(np.float32)


def perspective_projection_matrix(
    fov_deg: float, aspect: float, near: float, far: float
) -> np.ndarray:
    """OpenGL perspective projection with a vertical field of view (gluPerspective).

    Equal to ``pybullet.computeProjectionMatrixFOV(fov_deg, aspect, near, far)``.

    Args:
        fov_deg (float): Vertical field of view, degrees, in (0, 180).
        aspect (float): Width over height, > 0.
        near (float): Near clipping plane, metres, > 0.
        far (float): Far clipping plane, metres, > near.

    Returns:
        (16,) float32: OpenGL projection matrix, flattened column-major.
    """
    if not 0.0 < fov_deg < 180.0:
        raise ValueError(f"fov_deg must be in (0, 180) degrees, got {fov_deg!r}")
    if not aspect > 0.0:
        raise ValueError(f"aspect must be > 0, got {aspect!r}")
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near!r}, far={far!r}")
    y_scale = 1.0 / np.tan(np.deg2rad(fov_deg) / 2.0)
    rows = np.zeros((4, 4))
    rows[0, 0] = y_scale / aspect
    rows[1, 1] = y_scale
    rows[2, 2] = (far + near) / (near - far)
    rows[2, 3] = 2.0 * far * near / (near - far)
    rows[3, 2] = -1.0
    return rows.T.reshape(16).astype(np.float32)


def make_viewpoint(
    placement: Sequence[float] | np.ndarray,
    config: CameraConfig,
    elevation_deg: float,
    azimuth_deg: float,
) -> Viewpoint:
    """The viewpoint that aims ``config.target_height`` above an object's placement point.

    Args:
        placement ((3,) float): The object's placement point on the table, world, metres.
        config (CameraConfig): Supplies ``distance`` and ``target_height``.
        elevation_deg (float): Elevation above the table plane, degrees.
        azimuth_deg (float): Azimuth about +z from +x, degrees.

    Returns:
        Viewpoint: At ``config.distance`` from ``placement + (0, 0, config.target_height)``.
    """
    aim = _vector(placement, "placement") + np.array([0.0, 0.0, config.target_height])
    return Viewpoint(float(elevation_deg), float(azimuth_deg), config.distance, tuple(aim))


def random_viewpoint(
    rng: np.random.Generator,
    placement: Sequence[float] | np.ndarray,
    config: CameraConfig,
    elevation_deg: float | Sequence[float] | None = None,
) -> Viewpoint:
    """Draw a viewpoint about an object: a listed elevation and a uniform azimuth.

    Draws, in this order, the elevation index (only when choosing from a sequence) with
    ``rng.integers`` and the azimuth with ``rng.uniform(0, 360)``.

    Args:
        rng (numpy.random.Generator): The only source of randomness.
        placement ((3,) float): The object's placement point on the table, world, metres;
            the camera aims ``config.target_height`` above it.
        config (CameraConfig): Supplies ``distance`` and ``target_height``.
        elevation_deg (float | Sequence[float] | None, optional): A fixed elevation in degrees,
            a sequence to choose from uniformly (e.g. ``TRAIN_ELEVATIONS_DEG``), or None for
            ``ELEVATIONS_DEG``. Defaults to None.

    Returns:
        Viewpoint: The drawn viewpoint.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if elevation_deg is None:
        elevation_deg = ELEVATIONS_DEG
    if isinstance(elevation_deg, (int, float, np.number)):
        elevation = float(elevation_deg)
    else:
        choices = tuple(float(e) for e in elevation_deg)
        if not choices:
            raise ValueError("elevation_deg must be a number or a non-empty sequence, got []")
        elevation = choices[int(rng.integers(len(choices)))]
    azimuth = float(rng.uniform(0.0, 360.0))
    return make_viewpoint(placement, config, elevation, azimuth)


def camera_matrices(viewpoint: Viewpoint, config: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """The two matrices ``World.render`` takes for a viewpoint and a camera.

    Args:
        viewpoint (Viewpoint): Eye and aim point.
        config (CameraConfig): Image size, field of view and clipping planes.

    Returns:
        tuple[np.ndarray, np.ndarray]: ``(view_matrix, projection_matrix)``, each (16,) float32,
        OpenGL column-major, as pybullet's ``getCameraImage`` expects.
    """
    view = look_at_view_matrix(viewpoint.eye, viewpoint.target)
    projection = perspective_projection_matrix(
        config.fov_deg, config.aspect, config.near, config.far
    )
    return view, projection


def view_matrix_4x4(view_matrix: Sequence[float] | np.ndarray) -> np.ndarray:
    """Unflatten a pybullet view matrix.

    Args:
        view_matrix ((16,) float): OpenGL view matrix, flattened column-major.

    Returns:
        (4, 4) float64: Row-major world-to-OpenGL-camera transform, ``x_cam = M @ x_world``.
    """
    return _flat16(view_matrix, "view_matrix").reshape(4, 4).T.copy()


def projection_matrix_4x4(projection_matrix: Sequence[float] | np.ndarray) -> np.ndarray:
    """Unflatten a pybullet projection matrix.

    Args:
        projection_matrix ((16,) float): OpenGL projection matrix, flattened column-major.

    Returns:
        (4, 4) float64: Row-major OpenGL-camera-to-clip transform, ``x_clip = P @ x_cam``.
    """
    return _flat16(projection_matrix, "projection_matrix").reshape(4, 4).T.copy()


def render_projection_matrix(
    projection_matrix: Sequence[float] | np.ndarray, width: int, height: int, renderer: str
) -> np.ndarray:
    """The projection matrix to render with so that every pixel samples its centre.

    pybullet's renderers disagree on where in a pixel they sample (``SAMPLE_OFFSETS``);
    TinyRenderer's offset of half a pixel in u and v moves back-projected points by about
    2 mm at 0.75 m and 128 px. This shifts the frustum (the ``P[0, 2]``, ``P[1, 2]`` terms) so
    that pixel ``(i, j)`` of the render shows the nominal camera's ray through
    ``(j + 0.5, i + 0.5)``. Depth (rows 2 and 3) is unchanged. Use the result only for the
    render call; geometry (``intrinsic_cv``, ``backproject_depth``) and observations use the
    nominal matrix.

    Args:
        projection_matrix ((16,) float): Nominal OpenGL projection matrix, column-major.
        width (int): Image width, pixels.
        height (int): Image height, pixels.
        renderer (str): One of ``RENDERERS``.

    Returns:
        (16,) float32: The matrix to pass to ``World.render``, column-major.
    """
    if renderer not in RENDERERS:
        raise ValueError(f"renderer must be one of {RENDERERS}, got {renderer!r}")
    positive_int("width", width)
    positive_int("height", height)
    du, dv = (offset - 0.5 for offset in SAMPLE_OFFSETS[renderer])
    proj = projection_matrix_4x4(projection_matrix)
    # Render coordinates u' = u + du, v' = v + dv; with w = -z_gl = -row 3 of P:
    proj[0] += (2.0 * du / width) * proj[3]
    proj[1] -= (2.0 * dv / height) * proj[3]
    return proj.T.reshape(16).astype(np.float32)


def near_far(projection_matrix: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """Recover the clipping planes from a perspective projection matrix.

    Args:
        projection_matrix ((16,) float): OpenGL projection matrix, flattened column-major.

    Returns:
        tuple[float, float]: ``(near, far)`` in metres (float32 round-off included).
    """
    proj = projection_matrix_4x4(projection_matrix)
    a, b = proj[2, 2], proj[2, 3]
    return float(b / (a - 1.0)), float(b / (a + 1.0))


def cam2world_gl(view_matrix: Sequence[float] | np.ndarray) -> np.ndarray:
    """Pose of the OpenGL camera frame (x right, y up, looking down -z) in the world.

    Args:
        view_matrix ((16,) float): OpenGL view matrix, flattened column-major.

    Returns:
        (4, 4) float64: Homogeneous transform, ``x_world = T @ x_cam_gl``.
    """
    return np.linalg.inv(view_matrix_4x4(view_matrix))


def cam2world_cv(view_matrix: Sequence[float] | np.ndarray) -> np.ndarray:
    """Pose of the OpenCV camera frame (x right, y down, z forward) in the world.

    Args:
        view_matrix ((16,) float): OpenGL view matrix, flattened column-major.

    Returns:
        (4, 4) float64: Homogeneous transform, ``x_world = T @ x_cam_cv``; its third column
        is the optical axis in the world.
    """
    return cam2world_gl(view_matrix) @ _GL_TO_CV


def intrinsic_cv(
    projection_matrix: Sequence[float] | np.ndarray, width: int, height: int
) -> np.ndarray:
    """OpenCV-style pinhole intrinsics of a pybullet projection at a given image size.

    Pixel convention: continuous ``(u, v)`` with pixel ``(row i, column j)`` centred at
    ``(j + 0.5, i + 0.5)``, so a centred frustum has ``cx = width / 2, cy = height / 2``.
    Subtract 0.5 from ``cx, cy`` for OpenCV's integer-centre convention.

    Args:
        projection_matrix ((16,) float): OpenGL projection matrix, flattened column-major.
        width (int): Image width, pixels.
        height (int): Image height, pixels.

    Returns:
        (3, 3) float64: ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels; maps OpenCV camera
        coordinates to ``(u, v) * z``.

    Raises:
        ValueError: If the matrix is not a pinhole perspective projection, or has a zero focal
            length (singular intrinsics).
    """
    positive_int("width", width)
    positive_int("height", height)
    proj = projection_matrix_4x4(projection_matrix)
    if not np.isclose(proj[3, 2], -1.0) or np.any(proj[3, [0, 1, 3]] != 0.0) or proj[1, 0] != 0:
        raise ValueError(f"projection_matrix is not an OpenGL pinhole perspective matrix: {proj}")
    if abs(proj[0, 0]) < 1e-12 or abs(proj[1, 1]) < 1e-12:
        raise ValueError(
            "projection_matrix has a zero focal length (P[0][0] = "
            f"{proj[0, 0]:g}, P[1][1] = {proj[1, 1]:g}), so its intrinsics K are singular: "
            "expected a pinhole projection with fx, fy > 0"
        )
    # x_ndc = P00 x/z + P01 y_gl/z - P02 with z = -z_gl; u = W/2 (1 + x_ndc), v = H/2 (1 - y_ndc).
    half_w, half_h = width / 2.0, height / 2.0
    return np.array(
        [
            [half_w * proj[0, 0], -half_w * proj[0, 1], half_w * (1.0 - proj[0, 2])],
            [0.0, half_h * proj[1, 1], half_h * (1.0 + proj[1, 2])],
            [0.0, 0.0, 1.0],
        ]
    )


def linearize_depth(zbuffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric depth from pybullet's OpenGL z-buffer.

    ``depth = far * near / (far - (far - near) * z)``; z is clipped to [0, 1] first, so the
    background (z = 1) reads exactly ``far``, a finite value that suits float32 observations.

    Args:
        zbuffer ((H, W) or (H, W, 1) float): Non-linear depth in [0, 1] from ``getCameraImage``.
        near (float): Near clipping plane used for the render, metres.
        far (float): Far clipping plane used for the render, metres.

    Returns:
        (H, W) float32: Depth along the optical axis, metres, in [near, far].
    """
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near!r}, far={far!r}")
    z = np.clip(_depth_2d(zbuffer, "zbuffer").astype(np.float64), 0.0, 1.0)
    return (far * near / (far - (far - near) * z)).astype(np.float32)


def segmentation_mask(segmentation: np.ndarray, body_id: int) -> np.ndarray:
    """The observation mask of one body.

    Args:
        segmentation ((H, W) int): Body ids per pixel from ``getCameraImage`` (-1 background).
        body_id (int): The body to keep.

    Returns:
        (H, W, 1) uint8: 1 where the pixel shows ``body_id``, else 0.
    """
    seg = _depth_2d(segmentation, "segmentation")
    return (seg == body_id).astype(np.uint8)[:, :, None]


def depth_to_points_cam(depth: np.ndarray, intrinsic: np.ndarray) -> np.ndarray:
    """Back-project every pixel centre into the OpenCV camera frame.

    Args:
        depth ((H, W) or (H, W, 1) float): Depth along the optical axis, metres.
        intrinsic ((3, 3) float): ``intrinsic_cv`` of the camera at this image size
            (pixel centres at ``j + 0.5, i + 0.5``).

    Returns:
        (H, W, 3) float64: Points ``(x right, y down, z forward)`` in metres.
    """
    depth = _depth_2d(depth).astype(np.float64)
    intrinsic = np.asarray(intrinsic, dtype=np.float64)
    if intrinsic.shape != (3, 3):
        raise ValueError(f"intrinsic must have shape (3, 3), got shape {intrinsic.shape}")
    height, width = depth.shape
    v, u = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    pixels = np.stack([u, v, np.ones_like(u)], axis=-1)
    rays = pixels @ np.linalg.inv(intrinsic).T  # (H, W, 3) with z = 1
    return rays * depth[:, :, None]


def backproject_depth(
    depth: np.ndarray,
    view_matrix: Sequence[float] | np.ndarray,
    projection_matrix: Sequence[float] | np.ndarray,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """World points seen by the camera, from a depth image.

    Keeps the pixels where ``mask`` is nonzero and the depth is in front of the far plane
    (background excluded), in row-major pixel order (as ``np.nonzero`` lists them).

    Args:
        depth ((H, W) or (H, W, 1) float): Depth along the optical axis, metres
            (``linearize_depth`` output).
        view_matrix ((16,) float): OpenGL view matrix of the render, column-major.
        projection_matrix ((16,) float): OpenGL projection matrix of the render, column-major.
        mask ((H, W) or (H, W, 1), optional): Pixels to keep where nonzero. Defaults to all.

    Returns:
        (N, 3) float64: World points, metres.
    """
    depth = _depth_2d(depth)
    height, width = depth.shape
    _, far = near_far(projection_matrix)
    keep = np.isfinite(depth) & (depth > 0.0) & (depth < far * (1.0 - _FAR_MARGIN))
    if mask is not None:
        mask = _depth_2d(mask, "mask")
        if mask.shape != depth.shape:
            raise ValueError(f"mask must match depth {depth.shape}, got shape {mask.shape}")
        keep &= mask != 0
    points_cam = depth_to_points_cam(depth, intrinsic_cv(projection_matrix, width, height))[keep]
    pose = cam2world_cv(view_matrix)
    return points_cam @ pose[:3, :3].T + pose[:3, 3]


def project_points(
    points_world: np.ndarray,
    view_matrix: Sequence[float] | np.ndarray,
    projection_matrix: Sequence[float] | np.ndarray,
    width: int,
    height: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Project world points to pixel coordinates (the inverse of ``backproject_depth``).

    Args:
        points_world ((N, 3) float): World points, metres.
        view_matrix ((16,) float): OpenGL view matrix, column-major.
        projection_matrix ((16,) float): OpenGL projection matrix, column-major.
        width (int): Image width, pixels.
        height (int): Image height, pixels.

    Returns:
        tuple[np.ndarray, np.ndarray]: ``(uv, depth)``: ``uv`` (N, 2) float64 pixel
        coordinates (u right, v down, pixel centres at ``+0.5``), ``depth`` (N,) float64 metres
        along the optical axis (negative behind the camera, where ``uv`` is meaningless).
    """
    points = np.asarray(points_world, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points_world must have shape (N, 3), got shape {points.shape}")
    positive_int("width", width)
    positive_int("height", height)
    homogeneous = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    eye = homogeneous @ view_matrix_4x4(view_matrix).T
    clip = eye @ projection_matrix_4x4(projection_matrix).T
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[:, :2] / clip[:, 3:4]
    uv = np.stack([(ndc[:, 0] + 1.0) * width / 2.0, (1.0 - ndc[:, 1]) * height / 2.0], axis=1)
    return uv, -eye[:, 2]


def projection_matrix_from_intrinsic(
    intrinsic: Sequence[Sequence[float]] | np.ndarray,
    width: int,
    height: int,
    near: float,
    far: float,
) -> np.ndarray:
    """The OpenGL projection matrix of pinhole intrinsics (the inverse of ``intrinsic_cv``).

    Pixel convention: this module's, pixel ``(row i, column j)`` centred at
    ``(j + 0.5, i + 0.5)``; an OpenCV ``K`` (integer pixel centres) needs 0.5 added to ``cx``
    and ``cy`` first (``grasp_env.rgbd`` does that). For a centred ``intrinsic`` of focal length
    ``height / (2 tan(fov / 2))`` the result equals ``perspective_projection_matrix``.

    Args:
        intrinsic ((3, 3) float): ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels (unchecked:
            validate user input first, e.g. with ``grasp_env.rgbd.check_intrinsic``).
        width (int): Image width, pixels.
        height (int): Image height, pixels.
        near (float): Near clipping plane, metres, > 0.
        far (float): Far clipping plane, metres, > near.

    Returns:
        (16,) float32: OpenGL projection matrix, flattened column-major.
    """
    positive_int("width", width)
    positive_int("height", height)
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near!r}, far={far!r}")
    k = np.asarray(intrinsic, dtype=np.float64)
    if k.shape != (3, 3):
        raise ValueError(f"intrinsic must have shape (3, 3), got shape {k.shape}")
    fx, skew, cx, fy, cy = k[0, 0], k[0, 1], k[0, 2], k[1, 1], k[1, 2]
    rows = np.zeros((4, 4))
    # Inverts intrinsic_cv: fx = W/2 P00, s = -W/2 P01, cx = W/2 (1 - P02), fy = H/2 P11,
    # cy = H/2 (1 + P12).
    rows[0, 0] = 2.0 * fx / width
    rows[0, 1] = -2.0 * skew / width
    rows[0, 2] = 1.0 - 2.0 * cx / width
    rows[1, 1] = 2.0 * fy / height
    rows[1, 2] = 2.0 * cy / height - 1.0
    rows[2, 2] = (far + near) / (near - far)
    rows[2, 3] = 2.0 * far * near / (near - far)
    rows[3, 2] = -1.0
    return rows.T.reshape(16).astype(np.float32)


def view_matrix_from_cam2world_cv(cam_to_world: np.ndarray) -> np.ndarray:
    """The OpenGL view matrix of an OpenCV camera pose (the inverse of ``cam2world_cv``).

    Args:
        cam_to_world ((4, 4) float): Rigid transform of the OpenCV camera frame (x right, y
            down, z forward) in the world, ``x_world = T @ x_cam_cv``, metres (unchecked:
            validate user input first, e.g. with ``grasp_env.rgbd.check_cam_to_world``).

    Returns:
        (16,) float32: OpenGL view matrix (world to OpenGL camera), flattened column-major.
    """
    pose = np.asarray(cam_to_world, dtype=np.float64)
    if pose.shape != (4, 4):
        raise ValueError(f"cam_to_world must have shape (4, 4), got shape {pose.shape}")
    gl_pose = pose @ _GL_TO_CV  # _GL_TO_CV is its own inverse
    rotation, translation = gl_pose[:3, :3], gl_pose[:3, 3]
    rows = np.eye(4)
    rows[:3, :3] = rotation.T
    rows[:3, 3] = -rotation.T @ translation
    return rows.T.reshape(16).astype(np.float32)


def _range(name: str, value: Sequence[float], low: float, high: float) -> tuple[float, float]:
    """A ``(lo, hi)`` pair of finite numbers with ``low <= lo <= hi <= high``."""
    try:
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"CameraRanges.{name} must be a (low, high) pair, got {value!r}") from err
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ValueError(
            f"CameraRanges.{name} must be finite with low <= high, got ({lo!r}, {hi!r})"
        )
    if lo < low or hi > high:
        raise ValueError(f"CameraRanges.{name} must lie in [{low}, {high}], got ({lo!r}, {hi!r})")
    return lo, hi


@dataclass(frozen=True)
class CameraRanges:
    """Ranges a randomized camera is drawn from, uniformly, once per episode.

    VRGrasp-v0 takes one as ``camera_ranges``. The defaults are the range the critic should
    accept (issue 14): distance 0.3-1.0 m, fov 30-80 degrees, elevation 10-80 degrees. The
    resolution, clipping planes and renderer are not drawn: they stay the env's
    ``CameraConfig``'s, so the observation's shapes never change. A range with equal ends fixes
    that value.

    Attributes:
        distance (tuple[float, float]): Eye-to-aim distance, metres, ``0 < low``. Defaults to
            (0.3, 1.0).
        fov_deg (tuple[float, float]): Vertical field of view, degrees, in (0, 180). Defaults to
            (30, 80).
        elevation_deg (tuple[float, float]): Eye elevation above the table plane, degrees, in
            [-89, 89.9]. Defaults to (10, 80).
        azimuth_deg (tuple[float, float]): Eye azimuth about +z from +x, degrees. Defaults to
            (0, 360).
        target_height (tuple[float, float]): Height of the aim point above the placement point,
            metres, in [-1, 1]. Defaults to (0.05, 0.15).
        aim_offset (float): The aim point also moves horizontally off the placement point by up
            to this much in x and in y (each uniform in ``[-aim_offset, aim_offset]``), metres,
            in [0, 1]. Defaults to 0.
    """

    distance: tuple[float, float] = (0.3, 1.0)
    fov_deg: tuple[float, float] = (30.0, 80.0)
    elevation_deg: tuple[float, float] = (10.0, 80.0)
    azimuth_deg: tuple[float, float] = (0.0, 360.0)
    target_height: tuple[float, float] = (0.05, 0.15)
    aim_offset: float = 0.0

    def __post_init__(self) -> None:
        bounds = {
            "distance": (1e-6, np.inf),
            "fov_deg": (1e-6, 180.0 - 1e-6),
            "elevation_deg": (-89.0, 89.9),
            "azimuth_deg": (-720.0, 720.0),
            "target_height": (-1.0, 1.0),
        }
        for name, (low, high) in bounds.items():
            object.__setattr__(self, name, _range(name, getattr(self, name), low, high))
        offset = self.aim_offset
        if isinstance(offset, bool) or not isinstance(offset, (int, float, np.number)):
            raise ValueError(f"CameraRanges.aim_offset must be metres, got {offset!r}")
        if not (np.isfinite(offset) and 0.0 <= offset <= 1.0):
            raise ValueError(f"CameraRanges.aim_offset must be in [0, 1] metres, got {offset!r}")
        object.__setattr__(self, "aim_offset", float(offset))

    def check_camera(self, camera: CameraConfig) -> None:
        """Check that a camera's distance, field of view and aim height lie in these ranges.

        Args:
            camera (CameraConfig): The camera to check.

        Raises:
            ValueError: Naming the first field outside its range.
        """
        for name in ("distance", "fov_deg", "target_height"):
            lo, hi = getattr(self, name)
            value = getattr(camera, name)
            if not lo - 1e-9 <= value <= hi + 1e-9:
                raise ValueError(
                    f"camera {name} {value!r} is outside the camera ranges' [{lo}, {hi}]"
                )

    def draw(
        self, rng: np.random.Generator, base: CameraConfig
    ) -> tuple[CameraConfig, float, float, np.ndarray]:
        """Draw one camera.

        Always draws seven numbers, in this order, each with ``rng.uniform``: distance, field
        of view, elevation, azimuth, aim height, aim offset x, aim offset y (so a seed means
        the same camera whatever the ranges' widths).

        Args:
            rng (numpy.random.Generator): The only source of randomness.
            base (CameraConfig): Supplies resolution, clipping planes and renderer.

        Returns:
            tuple: ``(camera, elevation_deg, azimuth_deg, aim_offset)``: the ``CameraConfig``
            (``base`` with the drawn distance, fov and aim height), the elevation and azimuth in
            degrees, and the (2,) float64 horizontal aim offset in metres.

        Raises:
            ValueError: If a drawn distance is not within ``base``'s (near, far).
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        distance, fov, elevation, azimuth, height = (
            float(rng.uniform(*getattr(self, name)))
            for name in ("distance", "fov_deg", "elevation_deg", "azimuth_deg", "target_height")
        )
        offset = rng.uniform(-self.aim_offset, self.aim_offset, size=2)
        camera = replace(base, distance=distance, fov_deg=fov, target_height=height)
        return camera, elevation, azimuth, offset

    def to_dict(self) -> dict[str, Any]:
        """The ranges as a JSON-serialisable dict (every field; pairs as lists)."""
        return {key: list(v) if isinstance(v, tuple) else v for key, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CameraRanges:
        """Rebuild ranges from `to_dict`'s output; fields left out take their defaults.

        Args:
            data: Field names to values.

        Returns:
            The validated ranges.

        Raises:
            ValueError: If `data` is not a mapping, names an unknown field, or a value is
                invalid.
        """
        return config_from_mapping(cls, data)
