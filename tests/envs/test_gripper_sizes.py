"""VRGrasp-v0 with a 6 cm and a 15 cm gripper: URDF, joints and a grasp follow the config."""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from grasp_env.gripper import GripperConfig
from grasp_env.outcomes import OUTCOMES
from grasp_env.planning import mesh_grasp_candidates

OBJECT = "bottle_00"  # its neck fits the 6 cm gripper, its body the 15 cm one
MAX_TRIES = 10


@pytest.mark.parametrize("opening", [0.06, 0.15])
def test_env_runs_a_grasp_with_the_gripper_it_was_given(opening):
    config = GripperConfig(max_opening=opening)
    env = gym.make("VRGrasp-v0", gripper=config)
    try:
        env.reset(seed=0, options={"object": OBJECT})
        unwrapped = env.unwrapped
        assert unwrapped.gripper == config
        world, gripper = unwrapped.world, unwrapped.world.gripper
        client = world.client

        # The finger joints travel exactly one stroke each, and fully open the pads are
        # max_opening apart (measured between the fingers' inner faces).
        for joint in gripper.finger_joints:
            lower, upper = client.getJointInfo(gripper.body, joint)[8:10]
            assert (lower, upper) == pytest.approx((0.0, opening / 2.0), abs=1e-9)
        gripper.teleport(np.array([0.4, 0.4, 0.5]), np.array([0.0, 0.0, 0.0, 1.0]), opening)
        left, right = (client.getLinkState(gripper.body, j)[4] for j in gripper.finger_joints)
        gap = abs(right[1] - left[1]) - config.finger_thickness
        assert gap == pytest.approx(opening, abs=1e-6)
        assert gripper.opening() == pytest.approx(opening, abs=1e-9)

        env.reset(seed=0, options={"object": OBJECT})
        position, quaternion = unwrapped.object_pose()
        grasps = mesh_grasp_candidates(
            OBJECT, position, quaternion, np.random.default_rng(0), gripper=config
        )
        assert len(grasps) and grasps.widths.max() <= config.max_grasp_width
        outcomes = []
        for pos, quat in zip(grasps.positions, grasps.quaternions, strict=False):
            if world.pregrasp_collides(pos, quat):
                continue
            _, reward, terminated, _, info = env.step(unwrapped.pose_to_action(pos, quat))
            assert terminated and info["outcome"] in OUTCOMES
            assert 0.0 < info["preshape_opening"] <= opening + 1e-9
            assert info["opening_closed"] < opening
            outcomes.append(info["outcome"])
            if info["success"] or len(outcomes) == MAX_TRIES:
                break
            env.reset(seed=0, options={"object": OBJECT})
        assert "success" in outcomes, outcomes
        assert reward == 1.0
    finally:
        env.close()


def test_world_refuses_a_gripper_that_is_not_a_config():
    from grasp_env.sim import World

    with pytest.raises(TypeError, match="GripperConfig"):
        World(gripper={"max_opening": 0.06})
