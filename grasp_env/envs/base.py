"""What the VRGrasp envs share: the rig's properties, the pose <-> action map, rendering, closing.

A mixin for `VRGrasp-v0` and `VRGraspClutter-v0` (it never calls pybullet itself). The env
class sets `env_id` and, in its constructor, `world` (a `grasp_env.sim.World`), `workspace`,
`_origin` (the point the action box is centred on), `_viewpoint`, `_episode_camera` and
`_closed`.
"""

from __future__ import annotations

import numpy as np

from grasp_env.camera import CameraConfig, Viewpoint, camera_matrices, render_projection_matrix
from grasp_env.envs.action import action_to_pose, pose_to_action
from grasp_env.gripper import GripperConfig

__all__ = ["GraspEnvBase"]


class GraspEnvBase:
    """The pieces of a VRGrasp env that do not depend on what the scene holds."""

    env_id = "VRGrasp-v0"

    @property
    def placement_point(self) -> np.ndarray:
        """(3,) the point on the table (z = 0) the action box and camera aim are about, metres."""
        return self._origin.copy()

    @property
    def viewpoint(self) -> Viewpoint:
        """The camera viewpoint of the current episode."""
        if self._viewpoint is None:
            raise RuntimeError("call reset() first")
        return self._viewpoint

    @property
    def episode_camera(self) -> CameraConfig:
        """The camera of the current episode (`camera`, or the one drawn or given at reset)."""
        if self._episode_camera is None:
            raise RuntimeError("call reset() first")
        return self._episode_camera

    @property
    def gripper(self) -> GripperConfig:
        """The gripper's configuration (what the trials simulate)."""
        return self.world.gripper.config

    @property
    def closed(self) -> bool:
        """Whether `close()` was called; a closed env refuses `reset`, `step` and the rest."""
        return self._closed

    def pose_to_action(self, position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
        """Encode a world-frame gripper pose as an action; see `grasp_env.envs.action`."""
        return pose_to_action(position, quaternion, self._origin, self.workspace)

    def action_to_pose(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Decode an action into a world-frame position (3,) and quaternion (4,) xyzw."""
        return action_to_pose(action, self._origin, self.workspace)

    def close(self) -> None:
        """Release the simulator for good; safe to call more than once.

        A closed env stays closed: `reset`, `step`, `render` and `grasp` raise `RuntimeError`
        afterwards (create a new env with `gym.make` to go on).
        """
        self._closed = True
        world = getattr(self, "world", None)
        if world is not None:
            world.close()

    def _require_open(self, call: str) -> None:
        if getattr(self, "_closed", False):
            raise RuntimeError(
                f"{call}() on a closed {type(self).__name__}: close() was called and released "
                f"its simulator; create a new env with gym.make('{self.env_id}')"
            )

    def _render(
        self, viewpoint: Viewpoint, cam: CameraConfig
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        # The renderer gets a frustum shifted so it samples pixel centres (TinyRenderer samples
        # half a pixel off); the observation carries the nominal matrices.
        view, proj = camera_matrices(viewpoint, cam)
        render_proj = render_projection_matrix(proj, cam.width, cam.height, cam.renderer)
        rgb, zbuffer, seg = self.world.render(
            view, render_proj, cam.width, cam.height, cam.renderer
        )
        return rgb, zbuffer, seg, view, proj
