"""VRGrasp's world: 101 procedural objects, a pybullet gripper, an RGBD camera, VRGrasp-v0.

Importing the package registers the Gymnasium environment::

    import gymnasium as gym
    import grasp_env

    env = gym.make("VRGrasp-v0")
    obs, info = env.reset(seed=0, options={"object": "mug_03", "elevation": 30})

The gripper (`GripperConfig`) and the trial's `OUTCOMES` are plain data, importable without
the simulator. `observation_from_rgbd` turns a real camera's frame (OpenCV conventions) into an
observation; `to_opencv` does the reverse.

This package never imports torch; only its `sim` subpackage imports pybullet.
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

from grasp_env.gripper import GripperConfig
from grasp_env.objects import (
    CATEGORIES,
    DIVERSE_CATEGORIES,
    DIVERSE_FAMILIES,
    EVAL_ONLY_OBJECTS,
    OBJECT_COUNTS,
    OBJECT_SPLITS,
    ObjectAsset,
    get_object,
    list_objects,
    load_mesh,
    register_object,
)
from grasp_env.outcomes import OUTCOMES
from grasp_env.rgbd import observation_from_rgbd, to_opencv

__version__ = "0.2.0"

ENV_IDS = (
    "VRGrasp-v0",
    "VRGraspObjectCentric-v0",
    "VRGraspTopDown-v0",
    "VRGraspClutter-v0",
    "VRGraspClutterObjectCentric-v0",
)

__all__ = [
    "CATEGORIES",
    "DIVERSE_CATEGORIES",
    "DIVERSE_FAMILIES",
    "ENV_IDS",
    "EVAL_ONLY_OBJECTS",
    "OBJECT_COUNTS",
    "OBJECT_SPLITS",
    "OUTCOMES",
    "GripperConfig",
    "ObjectAsset",
    "get_object",
    "list_objects",
    "load_mesh",
    "observation_from_rgbd",
    "register_object",
    "to_opencv",
    "__version__",
]


def _register(env_id: str, entry_point: str, kwargs: dict | None = None) -> None:
    """Register an env id, with the wrapper that keeps Gymnasium's checker working.

    The guard (`grasp_env.envs.checker_guard`) survives a rejected first reset or step (a typo
    in an object name); all of the checker's checks still run.
    """
    if env_id in registry:
        return
    register(
        id=env_id,
        entry_point=entry_point,
        kwargs=kwargs or {},
        disable_env_checker=False,
        additional_wrappers=(
            WrapperSpec(
                name="CheckerResetGuard",
                entry_point="grasp_env.envs.checker_guard:CheckerResetGuard",
                kwargs={},
            ),
        ),
    )


_register("VRGrasp-v0", "grasp_env.envs.vr_grasp_v0:VRGraspEnv")
# The action designs for RL (grasp_env.envs.designs), each taking observation="compact" too;
# the design wrappers belong to the entry point, so the env's spec lists only the guard.
_register(
    "VRGraspObjectCentric-v0",
    "grasp_env.envs.designs:make_design_env",
    {"design": "object-centric"},
)
_register("VRGraspTopDown-v0", "grasp_env.envs.designs:make_design_env", {"design": "top-down"})
_register("VRGraspClutter-v0", "grasp_env.envs.clutter_v0:VRGraspClutterEnv")
# Clutter rounds in the object-centric design (grasp_env.envs.clutter_designs): the spaces of
# VRGraspObjectCentric-v0's height-map observation, one visible object per step.
_register(
    "VRGraspClutterObjectCentric-v0",
    "grasp_env.envs.clutter_designs:make_clutter_design_env",
    {"design": "clutter-object-centric"},
)
