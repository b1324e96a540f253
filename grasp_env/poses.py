"""Pose batches room: validation of (N, 7) world poses, xyz + quaternion xyzw (numpy, scipy).

Shared by the critic and the planners; it imports neither pybullet nor torch. Also the one
statement of the parallel jaw's symmetry: rolling the gripper by 180 degrees about its approach
axis swaps the fingers and gives the same grasp (`FINGER_SWAP`, `nearest_finger_swap`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["FINGER_SWAP", "nearest_finger_swap", "validate_poses"]

FINGER_SWAP = Rotation.from_euler("z", np.pi)
"""A 180-degree roll about the gripper's approach axis (z): the same grasp, fingers swapped."""


def nearest_finger_swap(rotations: Rotation, reference: Rotation) -> tuple[Rotation, np.ndarray]:
    """Each rotation or its finger-swapped twin, whichever lies closer to a reference.

    Args:
        rotations: N gripper rotations.
        reference: One rotation.

    Returns:
        The N rotations, each replaced by ``rotation * FINGER_SWAP`` where that is closer to
        `reference`, and (N,) their angles to `reference`, radians in [0, pi].
    """
    swapped = rotations * FINGER_SWAP
    direct_angle = (reference.inv() * rotations).magnitude()
    swapped_angle = (reference.inv() * swapped).magnitude()
    use = swapped_angle < direct_angle
    quats = np.where(use[:, None], swapped.as_quat(), rotations.as_quat())
    return Rotation.from_quat(quats), np.minimum(direct_angle, swapped_angle)


def validate_poses(poses, unit_tolerance: float | None = None) -> np.ndarray:
    """Check a batch of poses (the critic's and the planners' input).

    Args:
        poses: (N, 7) or (7,) xyz metres + quaternion xyzw.
        unit_tolerance: None normalizes every quaternion (a zero one is refused); a number
            requires quaternions of norm 1 within it instead.

    Returns:
        (N, 7) float64 (a fresh array), quaternions of unit norm.

    Raises:
        ValueError: For poses that are not numbers (a string, text entries, objects), the
            wrong shape, non-finite values, a zero quaternion, or (with `unit_tolerance`) a
            quaternion that is not unit, naming the first bad row. Every bad pose raises
            ValueError, as every bad pose of the env does (`grasp_env.envs.action`).
    """
    if isinstance(poses, (str, bytes)):
        raise ValueError(
            f"poses must be a numeric (N, 7) array (xyz metres + quaternion xyzw), got a "
            f"{type(poses).__name__}: {poses[:40]!r}"
        )
    try:
        arr = np.array(poses, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"poses must be a numeric (N, 7) array (xyz metres + quaternion xyzw), got "
            f"{type(poses).__name__}: {err}"
        ) from err
    if arr.shape == (7,):
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 7:
        raise ValueError(f"poses must be (N, 7): xyz metres + quaternion xyzw, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError("poses hold non-finite values")
    norms = np.linalg.norm(arr[:, 3:], axis=1)
    if unit_tolerance is not None:
        bad = np.flatnonzero(np.abs(norms - 1.0) > unit_tolerance)
        if len(bad):
            raise ValueError(
                f"poses[{bad[0]}] has a quaternion of norm {norms[bad[0]]:.4f}; quaternions "
                f"(xyzw) must be unit (within {unit_tolerance})"
            )
    elif np.any(norms < 1e-9):
        raise ValueError(f"poses[{int(np.argmin(norms))}] has a zero quaternion")
    arr[:, 3:] /= norms[:, None]
    return arr
