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

__version__ = "0.1.0"

ENV_IDS = ("VRGrasp-v0", "VRGraspObjectCentric-v0", "VRGraspTopDown-v0")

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

if "VRGrasp-v0" not in registry:
    register(
        id="VRGrasp-v0",
        entry_point="grasp_env.envs.vr_grasp_v0:VRGraspEnv",
        disable_env_checker=False,
        # Keeps Gymnasium's env checker working after a rejected first reset or step (a typo
        # in an object name); all of the checker's checks still run.
        additional_wrappers=(
            WrapperSpec(
                name="CheckerResetGuard",
                entry_point="grasp_env.envs.checker_guard:CheckerResetGuard",
                kwargs={},
            ),
        ),
    )

# The action designs for RL (grasp_env.envs.designs), each taking observation="compact" too;
# the design wrappers belong to the entry point, so the env's spec lists only the guard.
for _design, _id in (
    ("object-centric", "VRGraspObjectCentric-v0"),
    ("top-down", "VRGraspTopDown-v0"),
):
    if _id not in registry:
        register(
            id=_id,
            entry_point="grasp_env.envs.designs:make_design_env",
            kwargs={"design": _design},
            disable_env_checker=False,
            additional_wrappers=(
                WrapperSpec(
                    name="CheckerResetGuard",
                    entry_point="grasp_env.envs.checker_guard:CheckerResetGuard",
                    kwargs={},
                ),
            ),
        )
