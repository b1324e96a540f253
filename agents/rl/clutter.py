"""An object-centric RL policy as a clutter planner: one attempt per frame, on one visible object.

`ClutterPolicyPlanner` turns a policy of the object-centric design with the height-map
observation (``ppo-object-centric``, or one trained further in clutter rounds,
``design="clutter-object-centric"``) into ``plan(observation) -> (7,) pose`` on a
`VRGraspClutter-v0` frame, the interface of `agents.clutter.run_rounds` and the clutter
benchmark. It does on a frame what ``VRGraspClutterObjectCentric-v0`` does inside the env
(`grasp_env.envs.clutter_designs`): the same target (`TargetPicker`), the target's segment as
the mask, the same height map and the same action-to-pose map, so a policy plays the same
rounds either way.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.rl.config import CLUTTER_DESIGNS
from grasp_env.envs.clutter_designs import TARGET_ORDER, TargetPicker, target_observation
from grasp_env.envs.designs import (
    heightmap_entries,
    object_centric_heights,
    object_centric_pose,
    visible_object,
)
from grasp_env.gripper import GripperConfig
from grasp_env.observation import GEOMETRY_KEYS, ObjectNotInView, check_observation

__all__ = ["ClutterPolicyPlanner", "POLICY_DESIGNS"]

POLICY_DESIGNS: tuple[str, ...] = ("object-centric", *CLUTTER_DESIGNS)
"""The designs whose policies plan in clutter (with ``observation="heightmap"``)."""


class ClutterPolicyPlanner:
    """A height-map object-centric policy planning clutter attempts.

    Args:
        policy: An `agents.rl.RLPolicy` (`agents.rl.load_policy`) of a design in
            `POLICY_DESIGNS` with the height-map observation.
        gripper: The gripper the policy's actions are scaled for (its opening and finger
            length enter the observation's ``scale``). Defaults to the env's default.
        target: How the target is picked (`grasp_env.envs.clutter_designs.TARGET_ORDERS`);
            a policy plays as it was trained with its env's. Defaults to the design's,
            `grasp_env.envs.clutter_designs.TARGET_ORDER`.

    Raises:
        ValueError: A policy of another design or observation.
    """

    def __init__(
        self, policy: Any, gripper: GripperConfig | None = None, target: str = TARGET_ORDER
    ) -> None:
        config = policy.config
        if config.design not in POLICY_DESIGNS or config.observation != "heightmap":
            raise ValueError(
                f"a clutter policy planner needs design {POLICY_DESIGNS} with the heightmap "
                f"observation, got design {config.design!r}, observation {config.observation!r}"
            )
        self.policy = policy
        self.gripper = gripper or GripperConfig()
        self.picker = TargetPicker(target)
        self.last_target: int | None = None

    def reseed(self, seed: int) -> None:
        """A new round: forget its attempts (the policy itself is deterministic)."""
        self.picker.reset()

    def observe(self, observation: Mapping) -> tuple[dict[str, np.ndarray], Any]:
        """The policy's observation of a clutter frame and the object it is about.

        Picks the target as the env's design does (and records it as tried).

        Returns:
            The height-map observation (``heightmap`` (64, 64, 3), ``scale`` (5,), ``camera``
            (6,), float32) and the target's `grasp_env.envs.designs.VisibleObject`.

        Raises:
            ObjectNotInView: No object segment large enough to act on.
        """
        target = self.picker.choose(observation)
        if target == 0:
            raise ObjectNotInView("no object segment is large enough to act on")
        self.last_target = target
        framed = target_observation(observation, target)
        visible = visible_object(framed)
        entries = heightmap_entries(
            check_observation(framed, GEOMETRY_KEYS),
            visible,
            object_centric_heights(visible),
            self.gripper,
            self.policy.model.observation_space,
        )
        return entries, visible

    def plan(self, observation: Mapping) -> np.ndarray:
        """The policy's pose on a clutter frame: (7,) world xyz (metres) + quaternion xyzw.

        Raises:
            ObjectNotInView: No object segment large enough to act on.
        """
        entries, visible = self.observe(observation)
        position, quaternion = object_centric_pose(self.policy.act(entries), visible)
        return np.concatenate([position, quaternion])
