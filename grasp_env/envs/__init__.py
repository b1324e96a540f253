"""Gymnasium environments of VRGrasp, one versioned file each."""

from grasp_env.envs.action import Workspace, action_to_pose, pose_to_action
from grasp_env.envs.vr_grasp_v0 import VRGraspEnv

__all__ = ["VRGraspEnv", "Workspace", "action_to_pose", "pose_to_action"]
