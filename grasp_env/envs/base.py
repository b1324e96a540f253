"""What the VRGrasp envs share: the rig's properties, the pose <-> action map, rendering, closing.

A mixin for `VRGrasp-v0` and `VRGraspClutter-v0` (it never calls pybullet itself). The env
class sets `env_id` and, in its constructor, `world` (a `grasp_env.sim.World`), `workspace`,
`_origin` (the point the action box is centred on), `_viewpoint`, `_episode_camera` and
`_closed`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from grasp_env.camera import (
    CameraConfig,
    CameraRanges,
    Viewpoint,
    camera_matrices,
    render_projection_matrix,
)
from grasp_env.depth_noise import DepthNoise
from grasp_env.envs.action import action_to_pose, pose_to_action
from grasp_env.gripper import GripperConfig
from grasp_env.sim import TrialProtocol, get_protocol, require_display

__all__ = ["GraspEnvBase", "VIEWER_CAMERA"]

VIEWER_CAMERA = CameraConfig(width=320, height=240, fov_deg=50.0, distance=0.65)
"""The camera `render()` draws the scene through (the observation's camera is the env's)."""


class GraspEnvBase:
    """The pieces of a VRGrasp env that do not depend on what the scene holds."""

    env_id = "VRGrasp-v0"
    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def _set_rig(
        self,
        render_mode: str | None,
        camera: CameraConfig | None,
        camera_ranges: CameraRanges | None,
        depth_noise: DepthNoise | None,
        protocol: str | TrialProtocol,
        elevations_deg: Sequence[float],
    ) -> None:
        """Check and keep the constructor arguments every VRGrasp env takes (before the world).

        Raises:
            ValueError: An unknown render mode, no elevation, or camera ranges whose distances
                leave the camera's clipping planes.
            TypeError: Camera ranges or depth noise of the wrong type.
            grasp_env.sim.DisplayUnavailableError: ``"human"`` without a display (checked
                before pybullet is asked for a window: its GUI connect hangs without one).
        """
        modes = type(self).metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode must be None or one of {modes}, got {render_mode!r}")
        if len(elevations_deg) == 0:
            raise ValueError("elevations_deg must name at least one elevation")
        if render_mode == "human":
            require_display('render_mode="human" opens pybullet\'s GUI window')
        camera = camera or CameraConfig()
        if camera_ranges is not None and not isinstance(camera_ranges, CameraRanges):
            raise TypeError(
                f"camera_ranges must be a CameraRanges or None, got {type(camera_ranges).__name__}"
            )
        if camera_ranges is not None and not (
            camera.near < camera_ranges.distance[0] and camera_ranges.distance[1] < camera.far
        ):
            raise ValueError(
                f"camera_ranges.distance {camera_ranges.distance} must lie within the camera's "
                f"(near, far) = ({camera.near}, {camera.far}) metres"
            )
        if depth_noise is not None and not isinstance(depth_noise, DepthNoise):
            raise TypeError(
                f"depth_noise must be a DepthNoise or None, got {type(depth_noise).__name__}"
            )
        self.render_mode = render_mode
        self.camera = camera
        self.camera_ranges = camera_ranges
        self.depth_noise = depth_noise
        self.protocol = get_protocol(protocol)
        self.elevations_deg = tuple(float(e) for e in elevations_deg)
        self._viewer_camera = dataclasses.replace(VIEWER_CAMERA, renderer=camera.renderer)
        # Instance-level copy, so the renderer used is recorded without touching the class.
        self.metadata = {**type(self).metadata, "renderer": camera.renderer}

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
