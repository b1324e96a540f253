"""Grasp proposals for a placed object from its mesh, screened by the simulator's collision check.

Geometry from `grasp_env.grasps`, placed in the world with the object's settled pose; the
collision screen is a purely geometric query (no dynamics), the same one a trial starts with.
This is the analytic baseline the demo runs and the tests use to show each object is graspable.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_env.grasps import GraspSet, antipodal_pairs, grasps_from_pairs, transform_grasps
from grasp_env.gripper import GripperConfig
from grasp_env.objects import load_mesh

__all__ = [
    "depth_variants",
    "gripper_corners",
    "lift_off_table",
    "mesh_grasp_candidates",
    "rank_candidates",
]


def gripper_corners(config: GripperConfig) -> np.ndarray:
    """(8, 3) corners of the open gripper's bounding box in the gripper frame, metres."""
    half_x = max(config.finger_width, config.palm_width) / 2.0
    half_y = config.max_opening / 2.0 + config.finger_thickness + 0.002
    z_lo = config.palm_face_z - config.palm_depth
    z_hi = config.finger_length / 2.0
    return np.array(
        [[x, y, z] for x in (-half_x, half_x) for y in (-half_y, half_y) for z in (z_lo, z_hi)]
    )


def lift_off_table(
    grasps: GraspSet, config: GripperConfig | None = None, clearance: float = 0.003
) -> GraspSet:
    """Pull downward grasps back along their approach until the fingertips clear the table.

    The contacts stay on the pads; the table is the plane z = 0.

    A low rim (a plate's, 1.5-3 cm high) can only be pinched near the fingertips; the grasp
    frame sits at the pads' centre, so it moves up by up to half a pad length.

    Args:
        grasps: World-frame grasps.
        config: The gripper's geometry (default `GripperConfig()`).
        clearance: Height the lowest corner of the open gripper keeps above the table, metres.

    Returns:
        The adjusted grasps (those that cannot clear the table are left as they are).
    """
    config = config or GripperConfig()
    if len(grasps) == 0:
        return grasps
    rotations = Rotation.from_quat(grasps.quaternions)
    corners = gripper_corners(config)
    lowest = np.stack([rotations.apply(c)[:, 2] for c in corners], axis=1).min(axis=1)
    lowest = lowest + grasps.positions[:, 2]
    approach = grasps.approaches
    down = -approach[:, 2]
    need = np.clip(clearance - lowest, 0.0, None)
    # Moving back by d along -approach raises everything by d * down.
    shift = np.where(down > 0.2, need / np.maximum(down, 1e-9), 0.0)
    shift = np.minimum(shift, config.finger_length / 2.0 - 0.006)
    positions = grasps.positions - shift[:, None] * approach
    return GraspSet(positions, grasps.quaternions.copy(), grasps.widths.copy())


def depth_variants(grasps: GraspSet, steps: tuple[float, ...] = (0.0, 0.007, 0.014)) -> GraspSet:
    """Each grasp followed by copies pulled back further along its approach axis.

    Pulling back moves the contacts towards the fingertips: over a plate's well the inner
    finger then clears the floor. Order is kept (grasp 0's variants first, then grasp 1's).

    Args:
        grasps: World-frame grasps.
        steps: Pull-back distances, metres (keep them under half a pad length).

    Returns:
        len(steps) * len(grasps) grasps.
    """
    if len(grasps) == 0 or len(steps) == 0:
        return grasps
    approach = grasps.approaches
    steps_arr = np.asarray(steps, dtype=np.float64)
    positions = grasps.positions[:, None, :] - steps_arr[None, :, None] * approach[:, None, :]
    k = len(steps_arr)
    return GraspSet(
        positions.reshape(-1, 3),
        np.repeat(grasps.quaternions, k, axis=0),
        np.repeat(grasps.widths, k, axis=0),
    )


def mesh_grasp_candidates(
    object_name: str,
    position: np.ndarray,
    quaternion: np.ndarray,
    rng: np.random.Generator,
    n_samples: int = 1500,
    approaches_per_pair: int = 3,
    max_width: float | None = None,
    max_tilt_deg: float = 90.0,
    gripper: GripperConfig | None = None,
) -> GraspSet:
    """Antipodal grasps on an object placed at a pose, world frame, best first.

    Args:
        object_name: A built-in or registered object name.
        position: (3,) object frame origin in the world, metres.
        quaternion: (4,) object orientation, xyzw.
        rng: Randomness for sampling.
        n_samples: Surface points tried for antipodal partners.
        approaches_per_pair: Approach directions drawn around each closing axis.
        max_width: Widest section to grasp, metres. Defaults to the gripper's
            `GripperConfig.max_grasp_width` (0.095 for the default gripper).
        max_tilt_deg: Largest angle of the approach from straight down, degrees.
        gripper: The gripper's geometry. Defaults to `GripperConfig()`.

    Returns:
        World-frame candidates, sorted by `rank_candidates`, fingertips lifted clear of the
        table (`lift_off_table`), each followed by two pulled-back variants
        (`depth_variants`).
    """
    gripper = GripperConfig() if gripper is None else gripper
    max_width = gripper.max_grasp_width if max_width is None else max_width
    mesh = load_mesh(object_name)
    pairs = antipodal_pairs(mesh, rng, n_samples=n_samples, max_width=max_width)
    grasps = grasps_from_pairs(pairs, rng, approaches_per_pair, max_tilt_deg=max_tilt_deg)
    order = rank_candidates(grasps, mesh.center_mass)
    placed = transform_grasps(grasps[order], position, quaternion)
    return depth_variants(lift_off_table(placed, gripper))


def rank_candidates(grasps: GraspSet, center_of_mass: np.ndarray) -> np.ndarray:
    """Order grasps by a simple analytic quality.

    Prefers a horizontal closing axis (the jaws squeeze sideways, so gravity pulls along the
    pads, not out of them), an approach from above (the palm stays clear of the table), a
    grasp point near the centre of mass in plan view (little torque), and a thin section.

    Args:
        grasps: Candidates, object frame.
        center_of_mass: (3,) the object's centre of mass, object frame, metres.

    Returns:
        (N,) indices, best first.
    """
    if len(grasps) == 0:
        return np.zeros(0, dtype=np.int64)
    downward = -grasps.approaches[:, 2]  # 1 for straight down, 0 for horizontal
    level = 1.0 - np.abs(grasps.closing_axes[:, 2])  # 1 for a horizontal closing axis
    offset = np.linalg.norm(grasps.positions[:, :2] - np.asarray(center_of_mass)[:2], axis=1)
    score = 1.0 * level + 0.5 * downward - 2.0 * offset - 2.0 * grasps.widths
    return np.argsort(-score, kind="stable")
