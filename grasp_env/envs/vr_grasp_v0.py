"""VRGrasp-v0: one 6-DoF grasp attempt on one everyday object, seen through one RGBD camera.

The environment composes an object set (`grasp_env.objects`), a camera (`grasp_env.camera`) and
the simulated world with its gripper and trial (`grasp_env.sim`). It never calls pybullet itself.
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from grasp_env.camera import (
    ELEVATIONS_DEG,
    CameraConfig,
    CameraRanges,
    Viewpoint,
    linearize_depth,
    make_viewpoint,
    segmentation_mask,
)
from grasp_env.depth_noise import DepthNoise, noisy_observation
from grasp_env.envs.action import (
    Workspace,
    validate_action,
    validate_pose,
)
from grasp_env.envs.base import GraspEnvBase
from grasp_env.envs.common import (
    copy_observation,
    image_spaces,
    option_angle,
    projection_matrix_space,
    view_matrix_space,
)
from grasp_env.gripper import GripperConfig
from grasp_env.objects import OBJECT_SPLITS, ObjectAsset, list_objects, resolve_object
from grasp_env.sim import FAST, TrialProtocol, World

__all__ = ["VRGraspEnv"]

RESET_OPTIONS = ("object", "split", "elevation", "azimuth", "camera", "depth_noise")
SPLITS = (*OBJECT_SPLITS, "all")


class VRGraspEnv(GraspEnvBase, gym.Env, EzPickle):
    r"""A free-floating parallel-jaw gripper attempts one 6-DoF grasp on an object on a table.

    ## Description
    The simulated analogue of VR-Grasping-101 (Yan et al., "Learning 6-DOF Grasping Interaction
    via Deep Geometry-aware 3D Representations"). Each episode an object from one of seven
    categories (bottle, bowl, cup, plate, mug, sugarbowl, teapot) is placed upright, with a
    random yaw and a few centimetres of jitter, on a table, and photographed by a single RGBD
    camera from a chosen elevation and a random azimuth. The agent proposes one pre-grasp pose;
    the gripper appears there open, closes under force control, lifts 15 cm and shakes. The
    episode ends after that one trial.

    ## Action Space
    `Box(-1, 1, (6,), float32)`: position in the workspace box around the placement point
    (x, y within +-18 cm, z from the table up to 34 cm) and an orientation as approach azimuth,
    approach polar angle and roll about the approach axis. See `grasp_env.envs.action` for the
    table and why this parametrization. Convert with `env.unwrapped.pose_to_action(position,
    quaternion_xyzw)` and `env.unwrapped.action_to_pose(action)` (world frame).

    ## Observation Space
    A `Dict`:

    | key | shape | dtype | unit / meaning |
    |---|---|---|---|
    | `rgb` | (H, W, 3) | uint8 | colour image |
    | `depth` | (H, W, 1) | float32 | metres along the optical axis; background at `far` |
    | `mask` | (H, W, 1) | uint8 | 1 on the object, 0 elsewhere |
    | `view_matrix` | (16,) | float32 | pybullet/OpenGL view matrix, column-major |
    | `projection_matrix` | (16,) | float32 | pybullet/OpenGL projection matrix, column-major |

    H and W come from `camera` (default 128 x 128). `grasp_env.camera` converts the matrices
    to OpenCV intrinsics and camera-to-world transforms and back-projects depth to points.
    `step` returns the same observation as `reset` (the scene before the grasp): the episode is
    over, and re-rendering would cost time nobody uses.

    ## Rewards
    1.0 if the grasp succeeds (the object is held between both fingers at least 5 cm above
    where it rested after the lift and shake), else 0.0.

    ## Starting State
    `reset(seed=..., options=...)` picks an object uniformly from the split, yaw uniform in
    [0, 360) degrees, position uniform within `placement_jitter` of the table centre, lets it
    settle, and renders. Options: `object` (a name like `"mug_03"`, a registered name, or a
    path to a URDF or mesh file), `split` (`"train"`, `"test"`, `"all"` or one of the diverse
    splits, `grasp_env.OBJECT_SPLITS`), `elevation` (degrees;
    default: one of 15/30/45/60 at random, or drawn from `camera_ranges`), `azimuth` (degrees;
    default: uniform, or drawn from `camera_ranges`) and `camera` (a `CameraConfig` for this
    episode: its distance, field of view and aim height replace the env's or the drawn ones; its
    resolution, clipping planes and renderer must be the env's, and without `camera_ranges` its
    distance, fov and aim height too, since the observation space bounds them) and
    `depth_noise` (a `DepthNoise` for this episode in place of the env's, or `None` for none).

    With `camera_ranges`, every reset draws a camera (`CameraRanges.draw`: distance, fov,
    elevation, azimuth, aim height, aim offset) after all the draws above, so the object and its
    placement for a seed are the same with and without ranges; without it (the default) nothing
    more is drawn and episodes are exactly those of the fixed camera. `info["camera"]` is the
    episode's `CameraConfig` and `info["aim_point"]` the (3,) world point the camera aims at;
    with `elevation_deg` and `azimuth_deg` they describe the view, and the observation's
    matrices always carry it.

    ## Episode End
    Terminates after the single `step`. There is no truncation.

    ## Arguments
    - `render_mode`: `None`, `"rgb_array"` (the scene with the gripper from a viewer camera) or
      `"human"` (pybullet's GUI). `"human"` needs a display: without one (no `DISPLAY`, or no X
      server answering there) the constructor raises `grasp_env.sim.DisplayUnavailableError`
      within seconds, saying to use `"rgb_array"`, a display or a virtual one (`xvfb-run`),
      instead of letting pybullet's GUI connect hang.
    - `split`: default object split, `"train"` (80 objects), `"test"` (21 novel), `"all"` (the
      101), or `"diverse-train"`, `"diverse-test"`, `"eval-only"` (objects beyond tableware).
    - `camera`: a `CameraConfig` (resolution, field of view, distance, renderer).
    - `camera_ranges`: a `grasp_env.camera.CameraRanges` (distance 0.3-1.0 m, fov 30-80
      degrees, elevation 10-80 degrees, full azimuth, aim height 5-15 cm by default) to draw a
      camera from at every reset, or `None` (default) for `camera` at `elevations_deg`. The
      resolution, clipping planes and renderer stay `camera`'s; the observation space's view
      and projection bounds widen to cover the ranges.
    - `depth_noise`: a `grasp_env.depth_noise.DepthNoise` (a RealSense-like sensor: axial noise
      growing with distance, holes at grazing angles and depth edges) applied to every
      observation's depth, or `None` (default) for the renderer's exact depth. The noise is
      drawn from the episode's generator after every other draw, so a seed gives the same
      noisy observation and the same scene as without noise; holes read `far`, the mask stays
      the renderer's silhouette. Without it, nothing more is drawn.
    - `protocol`: `"fast"` (default) or `"reference"` or a `TrialProtocol`.
    - `elevations_deg`: elevations drawn from when `elevation` is not given.
    - `placement_jitter`: half side of the square of placement positions, metres.
    - `workspace`: the `Workspace` box of reachable positions.
    - `gripper`: a `GripperConfig` (parallel jaws of 6 to 15 cm opening; defaults to 11 cm).

    `info` after `step` holds `success`, `outcome` (`"success"`, `"collision"`, `"empty"` or
    `"dropped"`), the trial's measurements (`lift`, `opening_closed`, `contacts_left`,
    `contacts_right`, `min_distance`, `steps`) and the pose tried.

    ## Errors and closing
    A rejected call (an unknown object, a bad option, a NaN action) raises before it changes
    anything, and the env keeps working: a correct `reset` and `step` may follow, also through
    `gym.make` with Gymnasium's env checker (`grasp_env.envs.checker_guard`). `close()` is
    final: it releases the simulator, may be called again, and every later `reset`, `step`,
    `render` or `grasp` raises `RuntimeError` saying the env is closed; make a new env instead.
    Memory stays flat over any number of episodes (`grasp_env.sim.World.rebuild`).

    ## Version History
    - v0: initial release.
    """

    env_id = "VRGrasp-v0"

    def __init__(
        self,
        render_mode: str | None = None,
        split: str = "train",
        camera: CameraConfig | None = None,
        protocol: str | TrialProtocol = FAST,
        elevations_deg: tuple[float, ...] = ELEVATIONS_DEG,
        placement_jitter: float = 0.03,
        workspace: Workspace | None = None,
        gripper: GripperConfig | None = None,
        camera_ranges: CameraRanges | None = None,
        depth_noise: DepthNoise | None = None,
    ) -> None:
        EzPickle.__init__(
            self,
            render_mode,
            split,
            camera,
            protocol,
            elevations_deg,
            placement_jitter,
            workspace,
            gripper,
            camera_ranges,
            depth_noise,
        )
        _check_split(split)
        if not (math.isfinite(placement_jitter) and 0.0 <= placement_jitter <= 0.1):
            raise ValueError(f"placement_jitter must be in [0, 0.1] metres, got {placement_jitter}")
        self._set_rig(render_mode, camera, camera_ranges, depth_noise, protocol, elevations_deg)
        self.split = split
        self.placement_jitter = float(placement_jitter)
        self.workspace = workspace or Workspace()
        self.world = World(
            self.protocol, gripper, gui=render_mode == "human", renderer=self.camera.renderer
        )

        self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                **image_spaces(self.camera),
                "view_matrix": view_matrix_space(self.camera, self.placement_jitter, camera_ranges),
                "projection_matrix": projection_matrix_space(self.camera, camera_ranges),
            }
        )
        self._asset: ObjectAsset | None = None
        self._origin = np.zeros(3)
        self._observation: dict[str, np.ndarray] | None = None
        self._viewpoint: Viewpoint | None = None
        self._episode_camera: CameraConfig | None = None
        self._episode_info: dict[str, Any] = {}
        self._needs_reset = True
        self._closed = False

    # -- public helpers ---------------------------------------------------------------------
    @property
    def asset(self) -> ObjectAsset:
        """The object of the current episode."""
        if self._asset is None:
            raise RuntimeError("call reset() first")
        return self._asset

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The settled object's frame: position (3,) metres and quaternion (4,) xyzw, world."""
        self._require_open("object_pose")
        state = self.world.object_state()
        return np.asarray(state.position), np.asarray(state.quaternion)

    def grasp(self, position: np.ndarray, quaternion: np.ndarray) -> dict[str, Any]:
        """Run one trial at a world-frame pose from the settled scene, without ending the episode.

        Trials start from the same saved state every time, so they are independent of one
        another; this is what the dataset generator and planners call to label many grasps on
        one scene.

        Args:
            position: (3,) gripper position, world, metres.
            quaternion: (4,) xyzw.

        Returns:
            The trial's result as a dict (`outcome`, `success`, measurements).
        """
        self._require_open("grasp")
        if self._needs_reset and self._observation is None:
            raise RuntimeError("call reset() before grasp()")
        position, quaternion = validate_pose(position, quaternion)
        return self.world.run_trial(position, quaternion, self.protocol).to_dict()

    def end_episode(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """End the current episode without running a grasp trial.

        For wrappers that compute the reward elsewhere (`agents.CriticReward` scores the pose
        with a learned critic instead of the simulator): the episode is over afterwards, as
        after `step`, and the next call must be `reset`.

        Returns:
            The episode's observation (the scene before the grasp, as `step` returns it) and
            its info (as `reset` returned it; no trial fields).

        Raises:
            RuntimeError: If the env is closed or no episode is running.
        """
        self._require_open("end_episode")
        if self._needs_reset:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        self._needs_reset = True
        return copy_observation(self._observation), self._info()

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: pick and place an object, settle it, render the camera view."""
        self._require_open("reset")
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}")
        rng = self.np_random
        split = options.get("split", self.split)
        _check_split(split)
        camera_option = self._camera_option(options.get("camera"))
        depth_noise = self.depth_noise
        if "depth_noise" in options:
            depth_noise = options["depth_noise"]
            if depth_noise is not None and not isinstance(depth_noise, DepthNoise):
                raise ValueError(
                    "option 'depth_noise' must be a DepthNoise or None, got "
                    f"{type(depth_noise).__name__}"
                )
        if options.get("object") is not None:
            asset = resolve_object(str(options["object"]))
        else:
            names = list_objects(None if split == "all" else split)
            asset = resolve_object(names[int(rng.integers(len(names)))])
        # Draw every random number in a fixed order, whatever the options, so a seed means the
        # same placement for every option combination.
        yaw = float(rng.uniform(0.0, 2.0 * math.pi))
        jitter = rng.uniform(-self.placement_jitter, self.placement_jitter, size=2)
        elevation_draw = self.elevations_deg[int(rng.integers(len(self.elevations_deg)))]
        azimuth_draw = float(rng.uniform(0.0, 360.0))
        camera, offset = self.camera, np.zeros(2)
        if self.camera_ranges is not None:  # new draws only with ranges, after all the others
            camera, elevation_draw, azimuth_draw, offset = self.camera_ranges.draw(rng, self.camera)
        camera = camera_option or camera
        elevation = option_angle(options, "elevation", elevation_draw, -89.0, 89.9)
        azimuth = option_angle(options, "azimuth", azimuth_draw, -720.0, 720.0)

        self._origin = np.array([jitter[0], jitter[1], 0.0])
        quaternion = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
        self.world.load_object(str(asset.urdf_path), tuple(self._origin), quaternion)
        settled = self.world.settle()
        self._asset = asset
        aim_base = self._origin + np.array([offset[0], offset[1], 0.0])
        self._viewpoint = make_viewpoint(aim_base, camera, elevation, azimuth)
        self._episode_camera = camera
        self._observation = self._render_observation(self._viewpoint, camera)
        if depth_noise is not None:  # the last draws of the episode, after the camera's
            self._observation = noisy_observation(self._observation, depth_noise, rng)
        self._episode_info = {
            "object": asset.name,
            "category": asset.category,
            "split": asset.split,
            "elevation_deg": elevation,
            "azimuth_deg": azimuth % 360.0,
            "yaw_deg": math.degrees(yaw),
            "placement_point": self._origin.copy(),
            "settled": settled,
            "camera": camera,
            "aim_point": np.asarray(self._viewpoint.target, dtype=np.float64),
        }
        self._needs_reset = False
        return copy_observation(self._observation), self._info()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        """Run the grasp trial the action describes; the episode ends after it."""
        self._require_open("step")
        if self._needs_reset:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        action = validate_action(action)
        position, quaternion = self.action_to_pose(action)
        result = self.world.run_trial(position, quaternion, self.protocol)
        self._needs_reset = True
        info = {
            **self._info(),
            **result.to_dict(),
            "position": position,
            "quaternion": quaternion,
        }
        reward = 1.0 if result.success else 0.0
        if self.render_mode == "human":
            self.render()
        return copy_observation(self._observation), reward, True, False, info

    def render(self) -> np.ndarray | None:
        """The scene (object, table and the gripper where it is now) from a viewer camera."""
        self._require_open("render")
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return None  # the GUI window shows the world live
        target = self._origin + np.array([0.0, 0.0, 0.14])
        viewer = self._viewer_camera
        viewpoint = Viewpoint(30.0, 225.0, viewer.distance, tuple(target))
        return self._render(viewpoint, viewer)[0]

    # -- internals --------------------------------------------------------------------------
    def _info(self) -> dict[str, Any]:
        """A fresh copy of the episode's info (callers may keep and modify what they get)."""
        return {
            key: value.copy() if isinstance(value, np.ndarray) else value
            for key, value in self._episode_info.items()
        }

    def _camera_option(self, camera: Any) -> CameraConfig | None:
        """Check the `camera` reset option against what the observation space allows."""
        if camera is None:
            return None
        if not isinstance(camera, CameraConfig):
            raise ValueError(f"option 'camera' must be a CameraConfig, got {type(camera).__name__}")
        own = self.camera
        for name in ("width", "height", "near", "far", "renderer"):
            if getattr(camera, name) != getattr(own, name):
                raise ValueError(
                    f"option 'camera' must keep the env's {name} ({getattr(own, name)!r}: the "
                    f"observation space depends on it), got {getattr(camera, name)!r}"
                )
        if self.camera_ranges is not None:
            try:
                self.camera_ranges.check_camera(camera)
            except ValueError as err:
                raise ValueError(f"option 'camera': {err}") from err
            return camera
        for name in ("distance", "fov_deg", "target_height"):
            if getattr(camera, name) != getattr(own, name):
                raise ValueError(
                    f"option 'camera' changes {name} ({getattr(own, name)!r} -> "
                    f"{getattr(camera, name)!r}), which the observation space of an env "
                    "without camera_ranges fixes: make the env with camera_ranges covering it"
                )
        return camera

    def _render_observation(
        self, viewpoint: Viewpoint, cam: CameraConfig | None = None
    ) -> dict[str, np.ndarray]:
        # `cam` defaults to the episode's camera (benchmarks time this call at a viewpoint).
        cam = cam or self._episode_camera or self.camera
        rgb, zbuffer, seg, view, proj = self._render(viewpoint, cam)
        depth = linearize_depth(zbuffer, cam.near, cam.far)
        return {
            "rgb": rgb,
            "depth": depth.reshape(cam.height, cam.width, 1).astype(np.float32),
            "mask": segmentation_mask(seg, self.world.object_id),
            "view_matrix": np.asarray(view, dtype=np.float32),
            "projection_matrix": np.asarray(proj, dtype=np.float32),
        }


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}")
