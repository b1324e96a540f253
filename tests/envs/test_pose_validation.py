"""Every bad pose raises ValueError (strings too); a far-from-unit quaternion is warned about."""

import warnings

import numpy as np
import pytest

from grasp_env.envs.action import QUATERNION_TOLERANCE, QuaternionNormWarning, validate_pose
from grasp_env.poses import validate_poses

UNIT = np.array([0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize(
    ("position", "quaternion", "match"),
    [
        ("0 0 0.1", UNIT, "position must be 3 finite numbers, got a string"),
        ([0, 0, 0.1], "0 0 0 1", "quaternion \\(xyzw\\) must be 4 finite numbers, got a string"),
        ([0, 0, 0.1], ["a", "b", "c", "d"], "quaternion \\(xyzw\\) must be 4 finite numbers"),
        ([0, 0, 0.1], [{}, 0, 0, 1], "must be 4 finite numbers"),
    ],
)
def test_bad_poses_raise_value_errors(position, quaternion, match):
    with pytest.raises(ValueError, match=match):
        validate_pose(position, quaternion)


def test_a_nearly_unit_quaternion_is_normalized_silently():
    tilt = np.array([0.0, 0.6, 0.0, 0.8])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for scale in (1.0, 1 + 0.9 * QUATERNION_TOLERANCE, 1 - 0.9 * QUATERNION_TOLERANCE):
            _, q = validate_pose([0, 0, 0.1], scale * tilt)
            np.testing.assert_allclose(q, tilt, atol=1e-12)
        _, q = validate_pose([0, 0, 0.1], tilt.astype(np.float32))  # float32 rounding passes
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12


@pytest.mark.parametrize("scale", [5.0, 0.99, 1 + 2 * QUATERNION_TOLERANCE])
def test_a_far_from_unit_quaternion_is_normalized_with_a_warning(scale):
    tilt = np.array([0.0, 0.6, 0.0, 0.8])
    with pytest.warns(QuaternionNormWarning, match="off 1 by more than 0.001 was normalized"):
        _, q = validate_pose([0, 0, 0.1], scale * tilt)
    np.testing.assert_allclose(q, tilt, atol=1e-12)


@pytest.mark.parametrize("poses", ["0 0 0 0 0 0 1", b"0000000", [["a"] * 7], [[{}] * 7]])
def test_pose_batches_that_are_not_numbers_raise_value_errors(poses):
    with pytest.raises(ValueError, match="poses must be a numeric \\(N, 7\\) array"):
        validate_poses(poses)
