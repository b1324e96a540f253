"""Pieces the VRGrasp envs share: observation-space bounds, reset-option checks, copies.

Pure numpy and Gymnasium spaces (no simulator); `VRGrasp-v0` and `VRGraspClutter-v0` both
build their observation spaces and read their angle options through these.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from grasp_env.camera import CameraConfig, CameraRanges, perspective_projection_matrix

__all__ = [
    "copy_observation",
    "image_spaces",
    "option_angle",
    "projection_matrix_space",
    "view_matrix_space",
]


def image_spaces(camera: CameraConfig) -> dict[str, spaces.Box]:
    """The ``rgb``, ``depth`` and ``mask`` observation spaces of a camera's images."""
    h, w = camera.height, camera.width
    return {
        "rgb": spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8),
        "depth": spaces.Box(0.0, camera.far, shape=(h, w, 1), dtype=np.float32),
        "mask": spaces.Box(0, 1, shape=(h, w, 1), dtype=np.uint8),
    }


def view_matrix_space(
    camera: CameraConfig, jitter: float, ranges: CameraRanges | None = None
) -> spaces.Box:
    """Bounds of a look-at view matrix.

    Rotation entries lie in [-1, 1]; the translation column is no longer than the eye's
    distance from the world origin (camera distance + aim point), with `ranges` the largest
    distance, aim height and aim offset they allow.
    """
    if ranges is None:
        reach = camera.distance + camera.target_height + math.sqrt(2.0) * jitter + 1e-3
    else:
        height = max(abs(h) for h in ranges.target_height)
        horizontal = math.sqrt(2.0) * (jitter + ranges.aim_offset)
        reach = ranges.distance[1] + math.hypot(height, horizontal) + 1e-3
    high = np.ones(16, dtype=np.float32)
    high[12:15] = reach  # column-major: the translation is entries 12, 13, 14
    low = -high
    # The last row is (0, 0, 0, 1); a little slack keeps gymnasium from flagging equal bounds.
    for index, value in ((3, 0.0), (7, 0.0), (11, 0.0), (15, 1.0)):
        low[index], high[index] = value - 1e-3, value + 1e-3
    return spaces.Box(low, high, dtype=np.float32)


def projection_matrix_space(camera: CameraConfig, ranges: CameraRanges | None = None) -> spaces.Box:
    """A Box tightly around the projection matrices of the camera (or of its fov range).

    Only the two focal entries (0 and 5, column-major) depend on the field of view; they
    shrink as it widens.
    """
    fovs = (camera.fov_deg,) if ranges is None else ranges.fov_deg
    projs = [
        np.asarray(
            perspective_projection_matrix(fov, camera.aspect, camera.near, camera.far),
            dtype=np.float32,
        )
        for fov in fovs
    ]
    low, high = np.minimum.reduce(projs), np.maximum.reduce(projs)
    return spaces.Box(
        low - 1e-3 * (np.abs(low) + 1.0), high + 1e-3 * (np.abs(high) + 1.0), dtype=np.float32
    )


def option_angle(options: dict, key: str, default: float, low: float, high: float) -> float:
    """The reset option `key` in degrees within [low, high], or `default` when it is absent."""
    if options.get(key) is None:
        return float(default)
    try:
        value = float(options[key])
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"option {key!r} must be a number of degrees, got {options[key]!r}"
        ) from err
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"option {key!r} must be degrees in [{low}, {high}], got {value}")
    return value


def copy_observation(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A copy of an observation dict whose arrays the caller may keep and modify."""
    return {key: value.copy() for key, value in obs.items()}
