"""Perturbation augmentation: noisy copies of a demonstration grasp (pure numpy and scipy).

Perturbed grasps cycle through the preset's scales (small to large), so every demonstration
gets near misses and clear failures in fixed proportions; within a scale the noise is Gaussian
in position (per coordinate) and in the rotation angle about a uniformly random axis, applied in
the gripper frame (`grasp_env.labels.perturb_poses`). The realised magnitudes are returned so
each record carries them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_env.grasps import GraspSet
from grasp_env.labels import perturb_poses
from grasp_env.validation import positive_int

__all__ = ["Perturbations", "perturb_demo"]


@dataclass(frozen=True)
class Perturbations:
    """Perturbed copies of one grasp.

    Attributes:
        poses: (N, 7) world xyz (metres) + quaternion xyzw.
        position_m: (N,) distance moved, metres.
        angle_deg: (N,) rotation angle from the original orientation, degrees.
        scale: (N,) index into the preset's `perturbation_scales`.
    """

    poses: np.ndarray
    position_m: np.ndarray
    angle_deg: np.ndarray
    scale: np.ndarray


def perturb_demo(
    pose: np.ndarray,
    rng: np.random.Generator,
    scales: tuple[tuple[float, float], ...],
    n: int,
    start: int = 0,
) -> Perturbations:
    """Draw n perturbations of one pose, cycling through the scales.

    Args:
        pose: (7,) world xyz + quaternion xyzw of the demonstration grasp.
        rng: Randomness.
        scales: ((position_sigma_m, angle_sigma_deg), ...).
        n: How many.
        start: Index of the first draw in the cycle (draw i uses scale (start + i) % len).

    Returns:
        The perturbed poses and their magnitudes.
    """
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (7,):
        raise ValueError(f"pose must have shape (7,), got {pose.shape}")
    n = positive_int("n", n, minimum=0)
    scale = (start + np.arange(n)) % len(scales)
    poses = np.zeros((n, 7))
    for i, k in enumerate(scale):
        one = GraspSet(pose[None, :3], pose[None, 3:], np.zeros(1))
        noisy = perturb_poses(one, rng, scales[k][0], scales[k][1])
        poses[i, :3], poses[i, 3:] = noisy.positions[0], noisy.quaternions[0]
    position_m = np.linalg.norm(poses[:, :3] - pose[:3], axis=1)
    delta = Rotation.from_quat(poses[:, 3:]) * Rotation.from_quat(pose[3:]).inv() if n else None
    angle_deg = np.degrees(delta.magnitude()) if n else np.zeros(0)
    return Perturbations(
        poses, position_m, np.asarray(angle_deg, dtype=np.float64), scale.astype(np.uint8)
    )
