"""Grasp proposals around the object an observation shows, and the box planners keep poses in.

Pure numpy + scipy. A proposal's centre is a back-projected object point pushed a little
further along the camera ray (into the object, behind its visible surface); its approach
comes either from above (tilted up to `max_top_tilt` from straight down) or from the side
(near horizontal), from a uniform compass direction, with a uniform roll about the approach
axis. Orientations use VRGrasp-v0's action convention (`grasp_env.envs.action`):
``R = Rz(azimuth) Ry(pi - polar) Rz(roll)`` maps the gripper's +z (approach) to
``(cos az sin polar, sin az sin polar, -cos polar)``; polar 0 is straight down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from agents.geometry import TABLE_HEIGHT, ObjectCloud
from grasp_env.validation import positive_int

__all__ = [
    "ProposalConfig",
    "approach_polar",
    "clip_positions",
    "feasible",
    "orientation",
    "position_bounds",
    "sample_proposals",
]


@dataclass(frozen=True)
class ProposalConfig:
    """Where proposals are drawn and where planners keep poses.

    Attributes:
        top_fraction: Share of proposals approaching from above (the rest from the side).
            Defaults to 0.5.
        max_top_tilt: Largest tilt of a top approach from straight down, radians.
            Defaults to 0.5 (about 29 degrees).
        side_polar_range: (low, high) polar angle of side approaches, radians (pi / 2 is
            horizontal). Defaults to (1.2, 1.6) (about 69 to 92 degrees).
        max_depth_offset: Centres are pushed up to this far along the camera ray behind the
            visible surface, metres. Defaults to 0.04.
        object_margin: Poses stay within the object points' bounding box grown by this much,
            metres. Defaults to 0.03.
        min_height: Lowest gripper origin above the table top, metres. Defaults to 0.01.
        max_polar: Steepest approach planners keep, polar angle from straight down, radians.
            Defaults to 1.55 (89 degrees): 99 % of the training dataset's grasps approach at
            most 88.7 degrees from straight down (the steepest, 116 degrees), so the critics
            have barely seen what happens below the horizontal.
    """

    top_fraction: float = 0.5
    max_top_tilt: float = 0.5
    side_polar_range: tuple[float, float] = (1.2, 1.6)
    max_depth_offset: float = 0.04
    object_margin: float = 0.03
    min_height: float = 0.01
    max_polar: float = 1.55

    def __post_init__(self) -> None:
        if not 0.0 <= self.top_fraction <= 1.0:
            raise ValueError(f"top_fraction must be in [0, 1], got {self.top_fraction!r}")
        if not 0.0 <= self.max_top_tilt <= math.pi / 2:
            raise ValueError(
                f"max_top_tilt must be in [0, pi/2] radians, got {self.max_top_tilt!r}"
            )
        low, high = self.side_polar_range
        if not 0.0 <= low <= high <= math.pi:
            raise ValueError(
                f"side_polar_range must be (low, high) radians with 0 <= low <= high <= pi, "
                f"got {self.side_polar_range!r}"
            )
        if not 0.0 < self.max_polar <= math.pi:
            raise ValueError(f"max_polar must be in (0, pi] radians, got {self.max_polar!r}")
        for name in (
            "max_depth_offset",
            "object_margin",
            "min_height",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0 metres, got {value!r}")


def orientation(azimuth: np.ndarray, polar: np.ndarray, roll: np.ndarray) -> Rotation:
    """Gripper rotations from approach azimuth, polar angle and roll (radians, (N,) each)."""
    angles = np.stack([azimuth, math.pi - np.asarray(polar), roll], axis=-1)
    return Rotation.from_euler("ZYZ", angles)


def position_bounds(cloud: ObjectCloud, config: ProposalConfig) -> tuple[np.ndarray, np.ndarray]:
    """(lower (3,), upper (3,)) world box planners keep gripper positions in, metres."""
    lower = cloud.lower - config.object_margin
    upper = cloud.upper + config.object_margin
    lower[2] = max(lower[2], TABLE_HEIGHT + config.min_height)
    upper[2] = max(upper[2], lower[2])
    return lower, upper


def approach_polar(quaternions: np.ndarray) -> np.ndarray:
    """(N,) polar angle of each pose's approach (+z) from straight down, radians."""
    approach_z = Rotation.from_quat(quaternions).apply([0.0, 0.0, 1.0])[:, 2]
    return np.arccos(np.clip(-approach_z, -1.0, 1.0))


def feasible(poses: np.ndarray, config: ProposalConfig) -> np.ndarray:
    """(N,) whether poses are ones a planner may choose: not approaching from below.

    A box check of the open gripper against the table is not used here: the open gripper
    spans 13 cm, and such a check rejects 98 % of the training dataset's successful plate
    grasps (their fingers slide along the table as they close;
    ``python experiments/planner_diagnostics.py``).

    Args:
        poses: (N, 7) world poses, xyz metres + quaternion xyzw.
        config: `max_polar`.
    """
    return approach_polar(poses[:, 3:]) <= config.max_polar


def clip_positions(positions: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Clip (N, 3) positions into a `position_bounds` box."""
    return np.clip(positions, bounds[0], bounds[1])


def sample_proposals(
    cloud: ObjectCloud, n: int, rng: np.random.Generator, config: ProposalConfig
) -> np.ndarray:
    """Draw grasp poses around the object's visible points.

    Draws, in this order: the points, the depth offsets, top-or-side, azimuths, top tilts,
    side polar angles, rolls.

    Args:
        cloud: The object as the observation shows it.
        n: Number of poses, >= 1.
        rng: The only source of randomness.
        config: Proposal distribution and bounds.

    Returns:
        (n, 7) float64 world poses, xyz metres + quaternion xyzw.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    positive_int("n", n)
    index = rng.integers(len(cloud.points), size=n)
    offset = rng.uniform(0.0, config.max_depth_offset, size=n)
    centres = cloud.points[index] + offset[:, None] * cloud.rays[index]
    top = rng.random(n) < config.top_fraction
    azimuth = rng.uniform(-math.pi, math.pi, size=n)
    tilt = rng.uniform(0.0, config.max_top_tilt, size=n)
    side = rng.uniform(*config.side_polar_range, size=n)
    roll = rng.uniform(-math.pi / 2, math.pi / 2, size=n)
    rotations = orientation(azimuth, np.where(top, tilt, side), roll)
    positions = clip_positions(centres, position_bounds(cloud, config))
    return np.concatenate([positions, rotations.as_quat()], axis=1)
