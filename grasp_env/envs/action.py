"""The action parametrization of VRGrasp-v0: a 6-DoF pre-grasp pose in a normalized box.

Pure math (numpy + scipy), shared by the environment, the dataset and the agents.

An action is six numbers in [-1, 1]:

| index | meaning | range |
|---|---|---|
| 0, 1, 2 | gripper position in the workspace box around the placement point | box edges |
| 3 | approach azimuth: the compass direction the gripper comes from | [-180, 180) degrees |
| 4 | approach polar angle: 0 straight down, 0.5 horizontal, 1 straight up | [0, 180] degrees |
| 5 | roll about the approach axis | [-90, 90) degrees |

Why this orientation parametrization: every point of the box is a valid, distinct grasp, the
coordinates mean what a person means by a grasp ("from which direction, with the jaws turned
how"), and the parallel jaw's symmetry (rolling by 180 degrees swaps the fingers and gives the
same grasp) is folded out, so roll needs only half a turn and there is no wrap-around seam in
it. A rotation vector or a quaternion would cover SO(3) twice or need renormalizing, and its
box corners would mean nothing. The one singularity is at polar 0 and 180 (straight down or up),
where azimuth and roll describe the same turn; `pose_to_action` then puts everything in roll.

The orientation is R = Rz(azimuth) Ry(180 deg - polar) Rz(roll) (intrinsic), which maps the
gripper's +z (approach) to (cos az sin pol, sin az sin pol, -cos pol).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "QUATERNION_TOLERANCE",
    "QuaternionNormWarning",
    "Workspace",
    "action_to_pose",
    "pose_to_action",
    "validate_action",
    "validate_pose",
]

QUATERNION_TOLERANCE = 1e-3
"""How far from 1 a pose's quaternion norm may be (`validate_pose`): within it the quaternion is
normalized silently, beyond it normalized with a `QuaternionNormWarning`. The critic's
``score`` uses the same tolerance (and refuses)."""


class QuaternionNormWarning(UserWarning):
    """A pose's quaternion was far from unit and was normalized (`validate_pose`)."""


@dataclass(frozen=True)
class Workspace:
    """The box of gripper positions an action can reach, relative to the placement point.

    Attributes:
        half_extent_xy: Half side of the box in x and y, metres.
        z_min: Lowest gripper height above the table, metres.
        z_max: Highest gripper height above the table, metres.
    """

    half_extent_xy: float = 0.18
    z_min: float = 0.0
    z_max: float = 0.34

    def __post_init__(self) -> None:
        if not (math.isfinite(self.half_extent_xy) and self.half_extent_xy > 0):
            raise ValueError(f"Workspace.half_extent_xy must be > 0, got {self.half_extent_xy}")
        if not (
            math.isfinite(self.z_min) and math.isfinite(self.z_max) and self.z_max > self.z_min
        ):
            raise ValueError(
                f"Workspace needs z_max > z_min, got z_min={self.z_min}, z_max={self.z_max}"
            )

    def bounds(self, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(low (3,), high (3,)) world-frame corners of the box for a placement point."""
        origin = np.asarray(origin, dtype=np.float64)
        h = self.half_extent_xy
        low = np.array([origin[0] - h, origin[1] - h, origin[2] + self.z_min])
        high = np.array([origin[0] + h, origin[1] + h, origin[2] + self.z_max])
        return low, high


def validate_action(action: np.ndarray) -> np.ndarray:
    """Check an action and return it as a (6,) float64 array.

    Raises:
        ValueError: If it is not six finite numbers within [-1, 1].
    """
    try:
        arr = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"action must be 6 numbers in [-1, 1], got {action!r}") from err
    if arr.shape != (6,):
        raise ValueError(f"action must have shape (6,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"action must be finite (no NaN or inf), got {arr.tolist()}")
    if np.any(np.abs(arr) > 1.0 + 1e-6):
        raise ValueError(f"action entries must lie in [-1, 1], got {arr.tolist()}")
    return np.clip(arr, -1.0, 1.0)


def _numbers(name: str, value: object, size: int) -> np.ndarray:
    """``value`` as float64, or a ValueError saying what was expected (strings included)."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be {size} finite numbers, got a string {value!r}")
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}: {err}") from err


def validate_pose(position: np.ndarray, quaternion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check a pose and return it as float64 arrays with a unit quaternion.

    A quaternion whose norm is within `QUATERNION_TOLERANCE` of 1 (float32 rounding, a
    quaternion typed to a few digits) is normalized silently; any other non-zero one is
    normalized with a `QuaternionNormWarning`: a x5 quaternion is most likely a bug upstream
    (the critic's ``score`` refuses one), but a random draw normalized on purpose stays valid.

    Args:
        position: (3,) metres.
        quaternion: (4,) xyzw, any non-zero length (unit within `QUATERNION_TOLERANCE` to
            pass without a word).

    Returns:
        position (3,) and the normalized quaternion (4,).

    Raises:
        ValueError: If either is not numbers (a string too), malformed, not finite, or the
            quaternion is zero.
    """
    position = _numbers("position", position, 3)
    quaternion = _numbers("quaternion (xyzw)", quaternion, 4)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise ValueError(f"position must be 3 finite numbers, got {position!r}")
    if quaternion.shape != (4,) or not np.all(np.isfinite(quaternion)):
        raise ValueError(f"quaternion must be 4 finite numbers (xyzw), got {quaternion!r}")
    norm = np.linalg.norm(quaternion)
    if norm < 1e-9:
        raise ValueError("quaternion must not be zero")
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        warnings.warn(
            f"a pose's quaternion (xyzw) of norm off 1 by more than {QUATERNION_TOLERANCE:g} "
            "was normalized; pass unit quaternions (scipy's Rotation.as_quat() gives them) or "
            "normalize on purpose",
            QuaternionNormWarning,
            stacklevel=3,
        )
    return position, quaternion / norm


def action_to_pose(
    action: np.ndarray, origin: np.ndarray, workspace: Workspace
) -> tuple[np.ndarray, np.ndarray]:
    """Decode an action into a world-frame gripper pose.

    Args:
        action: (6,) in [-1, 1].
        origin: (3,) the placement point on the table, world, metres.
        workspace: The reachable box.

    Returns:
        position (3,) metres and quaternion (4,) xyzw, world frame.
    """
    a = validate_action(action)
    low, high = workspace.bounds(origin)
    position = low + (a[:3] + 1.0) * 0.5 * (high - low)
    azimuth = a[3] * math.pi
    polar = (a[4] + 1.0) * 0.5 * math.pi
    roll = a[5] * 0.5 * math.pi
    rotation = Rotation.from_euler("ZYZ", [azimuth, math.pi - polar, roll])
    return position, rotation.as_quat()


def pose_to_action(
    position: np.ndarray, quaternion: np.ndarray, origin: np.ndarray, workspace: Workspace
) -> np.ndarray:
    """Encode a world-frame gripper pose as an action (the inverse of `action_to_pose`).

    The roll is folded into [-90, 90) degrees using the gripper's symmetry, so decoding the
    result may give the pose rolled by 180 degrees about its approach axis (the same grasp with
    the fingers swapped).

    Args:
        position: (3,) gripper position, world, metres.
        quaternion: (4,) xyzw.
        origin: (3,) the placement point, world, metres.
        workspace: The reachable box.

    Returns:
        (6,) float32 action in [-1, 1].

    Raises:
        ValueError: If the position lies outside the workspace box or the input is malformed.
    """
    position, quaternion = validate_pose(position, quaternion)
    low, high = workspace.bounds(origin)
    if np.any(position < low - 1e-9) or np.any(position > high + 1e-9):
        raise ValueError(
            f"position {position.round(4).tolist()} lies outside the workspace box "
            f"[{low.round(4).tolist()}, {high.round(4).tolist()}]"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gimbal lock at polar 0/180 is handled below
        azimuth, beta, roll = Rotation.from_quat(quaternion).as_euler("ZYZ")
    polar = math.pi - beta
    if polar < 1e-6 or polar > math.pi - 1e-6:
        # Straight down/up: azimuth and roll describe the same turn; keep it all in roll.
        roll = roll - azimuth if polar < 1e-6 else roll + azimuth
        azimuth = 0.0
    roll = (roll + 0.5 * math.pi) % math.pi - 0.5 * math.pi
    azimuth = (azimuth + math.pi) % (2.0 * math.pi) - math.pi
    pos_a = 2.0 * (position - low) / (high - low) - 1.0
    action = np.array(
        [*pos_a, azimuth / math.pi, 2.0 * polar / math.pi - 1.0, roll / (0.5 * math.pi)]
    )
    return np.clip(action, -1.0, 1.0).astype(np.float32)
