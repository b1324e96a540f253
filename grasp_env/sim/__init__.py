"""The simulator: the one package of VRGrasp that imports pybullet.

`World` owns a pybullet connection with a table, one object and the gripper; `World.grasp` turns
a pre-grasp pose into an outcome under a named `TrialProtocol`. `GripperConfig`, `OUTCOMES` and
the trial protocols are plain data that live outside the simulator (`grasp_env.gripper`,
`grasp_env.outcomes`, `grasp_env.trial`); they are re-exported here for code written before
they moved.
"""

from grasp_env.gripper import GripperConfig
from grasp_env.outcomes import OUTCOMES
from grasp_env.sim.display import DisplayUnavailableError, display_problem, require_display
from grasp_env.sim.gripper import Gripper, gripper_urdf
from grasp_env.sim.world import ObjectState, World
from grasp_env.trial import (
    FAST,
    PROTOCOLS,
    REFERENCE,
    TrialProtocol,
    TrialResult,
    get_protocol,
)

__all__ = [
    "DisplayUnavailableError",
    "FAST",
    "OUTCOMES",
    "PROTOCOLS",
    "REFERENCE",
    "Gripper",
    "GripperConfig",
    "ObjectState",
    "TrialProtocol",
    "TrialResult",
    "World",
    "display_problem",
    "get_protocol",
    "gripper_urdf",
    "require_display",
]
