"""The critic's view room: an observation from any camera, as the critic's own camera sees it.

The critic was trained on one camera (its card records it: resolution, field of view, distance,
and how far above the object's placement point it aims). An observation from another camera is
resampled into that camera before anything else reads it (numpy, learning-free):

- a **virtual camera** at the real camera's eye, turned to look at the aim point (the
  placement point raised by the trained camera's aim height) and zoomed so that the object
  spans the angle it would at the trained distance: its focal length scales with the real
  distance over the trained one. Turning and zooming a camera about its eye changes no
  occlusion, so every virtual pixel is a real pixel's ray: resampling is exact up to the
  pixel grid (nearest real pixel for depth and mask, a small box filter for colour);
- **depth** is converted from the real optical axis to the virtual one along the same ray;
  real background reads the trained camera's far plane with no mask, as in training;
- virtual pixels **outside the real image** (a real camera with a narrower view than the
  trained one) show the table, the plane z = 0 the critic's grid stands on, where their ray
  meets it and the frame's nearest edge shows table too (in the median colour of the real
  table pixels), and background elsewhere: what the trained camera would have seen there
  unless the object reaches out of the frame.

Where the placement point comes from (`aim`): ``"view"`` finds it where the optical axis meets
the plane at the aim height (`critic.grid.placement_from_view`, correct for cameras aimed like
the trained one); ``"content"`` takes the centre of the horizontal bounding box of the object's
back-projected points, so a camera aimed anywhere works; ``"auto"`` takes the view's point
unless it lies more than `AUTO_TOLERANCE_M` from the content's, then the content's (exact where
the camera is aimed like the trained one, robust where it is not; the critics' default,
`critic.api.scoring_aim`). (The bounding box, not the centroid: the visible points lie on the
side facing the camera, and their centroid is pulled towards it; the bounding box still misses
the hidden far side, so the content's point lies nearer the camera than the true one, most for
a large object seen from low down.) ``python benchmarks/camera_grid.py`` measures what each aim
costs. At the trained camera with ``aim="view"`` (and with ``"auto"`` wherever it keeps the
view's point, nearly every observation from a camera aimed like the trained one:
``python experiments/aim_agreement.py`` counts them) the virtual camera is the real one and the
observation passes through untouched (bit for bit).

The rest of the critic then reads the virtual observation as it reads a training view.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from critic.grid import placement_from_view
from grasp_env.camera import (
    CameraConfig,
    backproject_depth,
    cam2world_cv,
    intrinsic_cv,
    look_at_view_matrix,
    near_far,
    perspective_projection_matrix,
)
from grasp_env.observation import CheckedObservation, check_observation, require_object

__all__ = [
    "AIMS",
    "AUTO_TOLERANCE_M",
    "aim_gap",
    "aim_offset",
    "content_placement",
    "to_critic_camera",
    "virtual_camera",
]

AIMS: tuple[str, ...] = ("view", "content", "auto")
"""Where the virtual camera aims (see the module doc)."""
AUTO_TOLERANCE_M = 0.03
"""``aim="auto"`` keeps the view's placement point while it lies within this far of the
content's (horizontally, metres). Why this size: at the trained camera the view's point is
exact and the content's is off by a few millimetres, rarely by more than this (the content's
bounding box misses the object's hidden side), so ``"auto"`` almost never leaves the exact
point there; while a camera aimed a few centimetres off the trained height moves the view's
point by that offset over the tangent of the elevation (about 15 cm for 4 cm at 15 degrees),
well past it. A tolerance twice as large keeps more of those misplacements; the measurements
of both and their commands are in the experiments index (``experiments/README.md``) and
``python experiments/aim_agreement.py``."""
_FAR_MARGIN = 1e-4  # depth within this fraction of the far plane is background
_MATRIX_TOLERANCE = 1e-6  # matrices this close count as the trained camera's


def _placement(obs: dict[str, np.ndarray], camera: CameraConfig, aim: str) -> np.ndarray:
    """The placement point an aim finds, from checked arrays (`check_observation`'s)."""
    if aim == "content":
        return _content_placement(obs)
    if aim == "view":
        return _view_placement(obs, camera)
    view, content = _view_placement(obs, camera), _content_placement(obs)  # "auto"
    return view if _horizontal_gap(view, content) <= AUTO_TOLERANCE_M else content


def _view_placement(obs: dict[str, np.ndarray], camera: CameraConfig) -> np.ndarray:
    return placement_from_view(obs["view_matrix"], camera.target_height)


def _horizontal_gap(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm((np.asarray(a) - np.asarray(b))[:2]))


def aim_offset(observation: Mapping, camera: CameraConfig) -> np.ndarray:
    """Where the content aim's placement point lies from the view aim's: (2,) world x, y, metres.

    ``camera`` is the critic's trained one, whose aim height the view aim assumes.

    Raises:
        ValueError: for a malformed observation or one that shows no object.
    """
    obs = check_observation(observation)
    return np.asarray(_content_placement(obs) - _view_placement(obs, camera))[:2]


def aim_gap(observation: Mapping, camera: CameraConfig) -> float:
    """How far apart the view aim's and the content aim's placement points lie, metres.

    What ``aim="auto"`` compares with `AUTO_TOLERANCE_M`: the length of `aim_offset`.

    Raises:
        ValueError: for a malformed observation or one that shows no object.
    """
    return float(np.linalg.norm(aim_offset(observation, camera)))


def content_placement(observation: Mapping) -> np.ndarray:
    """The placement point ``aim="content"`` finds: the visible points' bounding-box centre.

    Args:
        observation: An observation dict (any camera).

    Returns:
        (3,) float64: the centre of the horizontal bounding box of the object's back-projected
        points, on the table (z = 0), world, metres.

    Raises:
        ValueError: for a malformed observation or one that shows no object.
    """
    return _content_placement(check_observation(observation))


def _content_placement(obs: dict[str, np.ndarray]) -> np.ndarray:
    """`content_placement` of checked arrays (`check_observation`'s), not checked again."""
    points = backproject_depth(
        obs["depth"], obs["view_matrix"], obs["projection_matrix"], obs["mask"]
    )
    if not len(points):
        require_object(obs)  # says why: no depth reading, an empty mask, nothing under it
        raise ValueError(
            "the observation shows no object (its mask holds no pixel in front of the far "
            "plane), so there is nothing to aim the critic's camera at"
        )
    low, high = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    return np.array([*(low + high) / 2.0, 0.0])


def virtual_camera(
    view_matrix: np.ndarray, placement: np.ndarray, camera: CameraConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The trained camera's view of a placement point from a real camera's eye.

    Args:
        view_matrix: (16,) the real camera's OpenGL view matrix, column-major.
        placement: (3,) the object's placement point, world, metres.
        camera: The camera the critic was trained with.

    Returns:
        The virtual camera's view and projection matrices, (16,) float32 each.

    Raises:
        ValueError: for an eye at the aim point or straight above it.
    """
    eye = cam2world_cv(view_matrix)[:3, 3]
    target = np.asarray(placement, np.float64) + np.array([0.0, 0.0, camera.target_height])
    distance = float(np.linalg.norm(target - eye))
    if distance < 1e-6:
        raise ValueError(f"the camera's eye {eye} is at the point it should look at")
    half = math.atan(math.tan(math.radians(camera.fov_deg) / 2.0) * camera.distance / distance)
    view = look_at_view_matrix(eye, target)
    projection = perspective_projection_matrix(
        math.degrees(2.0 * half), camera.aspect, camera.near, camera.far
    )
    return view, projection


def _sample_rgb(rgb: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear colour at continuous pixel coordinates (pixel centres at +0.5), edge-clamped."""
    h, w = rgb.shape[:2]
    x = np.clip(u - 0.5, 0.0, w - 1.0)
    y = np.clip(v - 0.5, 0.0, h - 1.0)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    image = rgb.astype(np.float64)
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def to_critic_camera(
    observation: Mapping, camera: CameraConfig, aim: str = "view"
) -> Mapping[str, np.ndarray]:
    """Resample an observation from any camera into the critic's trained camera.

    Args:
        observation: An observation dict (VRGrasp-v0's layout, any resolution and camera).
        camera: The camera the critic was trained with (`critic.GraspCritic.camera`).
        aim: ``"view"``, ``"content"`` or ``"auto"``: where the placement point comes from.

    Returns:
        The observation as the trained camera sees it: rgb (H, W, 3) uint8, depth (H, W, 1)
        float32 metres, mask (H, W, 1) uint8, view_matrix and projection_matrix (16,)
        float32, with H, W the trained camera's. At the trained camera with ``aim="view"``:
        the input's arrays, unchanged (a `grasp_env.observation.CheckedObservation` is
        returned as it is, checked).

    Raises:
        ValueError: for a malformed observation, an unknown `aim`, an observation that shows
            no object (with ``aim="content"`` or ``"auto"``; `require_object` says
            why), a projection matrix with singular intrinsics, or a camera looking straight
            down. (With ``aim="view"`` an observation without an object passes through as it
            is; `critic.GraspCritic` refuses it before scoring.)
    """
    if aim not in AIMS:
        raise ValueError(f"aim must be one of {AIMS}, got {aim!r}")
    obs = check_observation(observation)
    view, projection = virtual_camera(obs["view_matrix"], _placement(obs, camera, aim), camera)
    h, w = obs["depth"].shape
    same = (
        (h, w) == (camera.height, camera.width)
        and np.allclose(view, obs["view_matrix"], atol=_MATRIX_TOLERANCE, rtol=0.0)
        and np.allclose(projection, obs["projection_matrix"], atol=_MATRIX_TOLERANCE, rtol=0.0)
    )
    if same:
        if isinstance(observation, CheckedObservation):
            return observation
        return {k: np.asarray(observation[k]) for k in obs}
    return _resample(obs, view, projection, camera)


def _outside_view(
    obs: dict[str, np.ndarray],
    view: np.ndarray,
    virtual_k: np.ndarray,
    camera: CameraConfig,
    real_far: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the virtual camera sees where the real one does not: the table plane z = 0.

    Returns:
        The virtual depth of each pixel's ray where it meets z = 0 (inf above the horizon),
        (H, W); the median colour of the real image's table pixels (not the object, not
        background) and of its background pixels, (3,) each (the table's where it has none).
    """
    pose = cam2world_cv(view)
    u, v = np.meshgrid(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
    pixels = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(virtual_k).T
    down = (pixels @ pose[:3, :3].T)[..., 2]  # world z of each ray per unit virtual depth
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(down < -1e-9, -pose[2, 3] / down, np.inf)
    background = obs["depth"] >= real_far * (1.0 - _FAR_MARGIN)
    table = ~background & ~obs["mask"]
    table_colour = np.median(obs["rgb"][table], axis=0) if table.any() else np.zeros(3)
    background_colour = (
        np.median(obs["rgb"][background], axis=0) if background.any() else table_colour
    )
    return depth, table_colour, background_colour


def _resample(
    obs: dict[str, np.ndarray], view: np.ndarray, projection: np.ndarray, camera: CameraConfig
) -> dict[str, np.ndarray]:
    """Every virtual pixel's ray, looked up in the real image (see the module doc)."""
    h, w = obs["depth"].shape
    real_k = intrinsic_cv(obs["projection_matrix"], w, h)
    real_r = cam2world_cv(obs["view_matrix"])[:3, :3]
    _, real_far = near_far(obs["projection_matrix"])
    virtual_k = intrinsic_cv(projection, camera.width, camera.height)
    virtual_r = cam2world_cv(view)[:3, :3]
    # How many real pixels one virtual pixel spans: colour is averaged over s x s samples.
    s = int(np.clip(math.ceil(real_k[1, 1] / virtual_k[1, 1]), 1, 4))
    offsets = (np.arange(s) + 0.5) / s
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))

    def rays(du: float, dv: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pixels = np.stack([u + du, v + dv, np.ones_like(u, dtype=np.float64)], axis=-1)
        in_virtual = pixels @ np.linalg.inv(virtual_k).T  # virtual camera frame, z = 1
        in_real = in_virtual @ (real_r.T @ virtual_r).T  # the same rays, real camera frame
        z = in_real[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (in_real / z[..., None]) @ real_k.T
        return uv[..., 0], uv[..., 1], z

    ru, rv, z = rays(0.5, 0.5)
    col, row = np.floor(ru).astype(np.int64), np.floor(rv).astype(np.int64)
    inside = (z > 0) & (col >= 0) & (col < w) & (row >= 0) & (row < h)
    col, row = np.clip(col, 0, w - 1), np.clip(row, 0, h - 1)
    real_depth = obs["depth"][row, col]
    seen = inside & (real_depth < real_far * (1.0 - _FAR_MARGIN))
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(seen, real_depth / z, camera.far)  # along the virtual optical axis
    table_depth, table_colour, background_colour = _outside_view(
        obs, view, virtual_k, camera, real_far
    )
    # Beyond the frame the table goes on where the frame's nearest edge shows table.
    table_depth = np.where(real_depth < real_far * (1.0 - _FAR_MARGIN), table_depth, np.inf)
    depth = np.where(inside, depth, table_depth)
    depth = np.minimum(depth, camera.far)
    mask = inside & obs["mask"][row, col] & (depth < camera.far)
    colour = np.zeros((camera.height, camera.width, 3))
    for dv in offsets:
        for du in offsets:
            su, sv, _ = rays(du, dv)
            colour += _sample_rgb(obs["rgb"], su, sv)
    outside = np.where((table_depth < camera.far)[..., None], table_colour, background_colour)
    colour = np.where(inside[..., None], colour / (s * s), outside)
    return {
        "rgb": np.clip(np.rint(colour), 0, 255).astype(np.uint8),
        "depth": depth.astype(np.float32)[..., None],
        "mask": mask.astype(np.uint8)[..., None],
        "view_matrix": np.asarray(view, np.float32),
        "projection_matrix": np.asarray(projection, np.float32),
    }
