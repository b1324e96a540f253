import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp_env.envs.action import Workspace, action_to_pose, pose_to_action, validate_action

ORIGIN = np.array([0.01, -0.02, 0.0])
WS = Workspace()


def _same_grasp(q1, q2, atol=1e-6):
    """Equal orientation, or equal up to the gripper's 180-degree roll symmetry."""
    r1, r2 = Rotation.from_quat(q1), Rotation.from_quat(q2)
    flip = Rotation.from_euler("z", math.pi)
    return (r1.inv() * r2).magnitude() < atol or (r1.inv() * r2 * flip).magnitude() < atol


def test_round_trip_random_actions():
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1, 1, size=(500, 6)):
        pos, quat = action_to_pose(a, ORIGIN, WS)
        b = pose_to_action(pos, quat, ORIGIN, WS)
        np.testing.assert_allclose(b[:3], a[:3], atol=1e-6)
        pos2, quat2 = action_to_pose(b, ORIGIN, WS)
        np.testing.assert_allclose(pos2, pos, atol=1e-6)
        assert _same_grasp(quat, quat2, atol=1e-5)


def test_round_trip_at_the_poles():
    for polar in (-1.0, 1.0):
        for az, roll in ((0.3, 0.2), (-0.7, 0.9), (1.0, -1.0)):
            a = np.array([0.0, 0.0, 0.0, az, polar, roll])
            pos, quat = action_to_pose(a, ORIGIN, WS)
            b = pose_to_action(pos, quat, ORIGIN, WS)
            _, quat2 = action_to_pose(b, ORIGIN, WS)
            assert _same_grasp(quat, quat2, atol=1e-5)


def test_orientation_meaning():
    # polar -1 (0 degrees) is straight down: the approach axis (+z of the gripper) points to -Z.
    _, quat = action_to_pose(np.array([0, 0, 0, 0.25, -1, 0]), ORIGIN, WS)
    np.testing.assert_allclose(Rotation.from_quat(quat).apply([0, 0, 1]), [0, 0, -1], atol=1e-9)
    # polar 0 (90 degrees), azimuth 0: horizontal approach along +x.
    _, quat = action_to_pose(np.array([0, 0, 0, 0.0, 0.0, 0]), ORIGIN, WS)
    np.testing.assert_allclose(Rotation.from_quat(quat).apply([0, 0, 1]), [1, 0, 0], atol=1e-9)


def test_position_corners_map_to_the_box():
    low, high = WS.bounds(ORIGIN)
    pos, _ = action_to_pose(-np.ones(6), ORIGIN, WS)
    np.testing.assert_allclose(pos, low)
    pos, _ = action_to_pose(np.ones(6), ORIGIN, WS)
    np.testing.assert_allclose(pos, high)
    np.testing.assert_allclose(high - low, [0.36, 0.36, 0.34])


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.full(6, np.nan), "finite"),
        (np.array([0, 0, 0, np.inf, 0, 0]), "finite"),
        (np.zeros(5), "shape"),
        (np.zeros((2, 6)), "shape"),
        (np.array([0, 0, 1.5, 0, 0, 0]), r"\[-1, 1\]"),
        ("grasp", "6 numbers"),
    ],
)
def test_bad_actions_raise(bad, message):
    with pytest.raises(ValueError, match=message):
        validate_action(bad)


def test_pose_outside_workspace_raises():
    with pytest.raises(ValueError, match="outside the workspace"):
        pose_to_action(np.array([1.0, 0, 0.1]), np.array([0, 0, 0, 1.0]), ORIGIN, WS)
    with pytest.raises(ValueError, match="zero"):
        pose_to_action(np.array([0.0, 0, 0.1]), np.zeros(4), ORIGIN, WS)


def test_workspace_validation():
    with pytest.raises(ValueError, match="half_extent_xy"):
        Workspace(half_extent_xy=-1)
    with pytest.raises(ValueError, match="z_max > z_min"):
        Workspace(z_min=0.2, z_max=0.1)
