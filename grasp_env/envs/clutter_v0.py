"""VRGraspClutter-v0: clear a cluttered table, one 6-DoF grasp attempt per step.

The clutter-removal protocol of VGN (Breyer et al., CoRL 2020) and GIGA (Jiang et al., RSS 2021)
as a Gymnasium env, with VRGrasp-v0's gripper, trial, camera and action. The env composes an
object pool (`grasp_env.objects`), a scene draw (`grasp_env.envs.clutter_scenes`), the camera
(`grasp_env.camera`) and the cluttered world (`grasp_env.sim.ClutterWorld`); it never calls
pybullet itself.
"""

from __future__ import annotations

from collections.abc import Sequence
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
)
from grasp_env.depth_noise import DepthNoise, noisy_observation
from grasp_env.envs.action import (
    Workspace,
    validate_action,
    validate_pose,
)
from grasp_env.envs.base import GraspEnvBase
from grasp_env.envs.clutter_rounds import MAX_OBJECTS, RoundTally, clutter_pool
from grasp_env.envs.clutter_scenes import (
    SCENES,
    SceneDoesNotFit,
    footprint,
    packed_poses,
    pile_poses,
)
from grasp_env.envs.common import (
    copy_observation,
    image_spaces,
    option_angle,
    projection_matrix_space,
    view_matrix_space,
)
from grasp_env.gripper import GripperConfig
from grasp_env.objects import ObjectAsset, load_mesh, resolve_object
from grasp_env.sim import FAST, TrialProtocol
from grasp_env.sim.clutter import ClutterWorld

__all__ = ["CLUTTER_ACTION_BOX", "VRGraspClutterEnv", "WORKSPACE_HALF_SIDE"]

WORKSPACE_HALF_SIDE = 0.15  # metres: VGN's 30 x 30 cm workspace, centred on the world origin
CLUTTER_ACTION_BOX = Workspace(half_extent_xy=0.25)  # the gripper positions an action reaches
RESET_OPTIONS = (
    "scene",
    "num_objects",
    "split",
    "objects",
    "scene_seed",
    "elevation",
    "azimuth",
    "depth_noise",
)
SETTLE_TIME = 1.0  # simulated seconds a scene may take to come to rest (bounded settling)
PILE_DROP_TIME = 1.0  # simulated seconds a pile may fall inside its box
FELL_BELOW = -0.02  # metres: a centre of mass this far under the table top fell off it


class VRGraspClutterEnv(GraspEnvBase, gym.Env, EzPickle):
    r"""Clear a table of 1-10 objects in packed or pile clutter, one grasp attempt per step.

    ## Description
    A round of the clutter-removal protocol (VGN, GIGA). At reset, `num_objects` objects are
    placed in a 30 x 30 cm workspace at the table's centre: upright at random yaws and packed
    as close as they fit (`scene="packed"`), or dropped at random poses into a box over the
    workspace that is then removed (`scene="pile"`; see `grasp_env.envs.clutter_scenes`). Each
    step is one grasp trial of VRGrasp-v0's gripper (pre-shape, close, lift 15 cm, shake); an
    object held through it is carried out of the scene. Everything else stays where it came to
    rest, including what the attempt pushed or dropped, and the camera photographs the new
    scene for the next step.

    ## Action Space
    VRGrasp-v0's parametrization: `Box(-1, 1, (6,), float32)`, a position in the box around the
    workspace centre and the approach azimuth, polar angle and roll (`grasp_env.envs.action`).
    The box is `CLUTTER_ACTION_BOX` (x, y within +-25 cm, z from the table up to 34 cm): wider
    than VRGrasp-v0's +-18 cm, since objects lie anywhere in the 30 cm workspace and a grasp
    of one at its edge reaches beyond it. `env.unwrapped.pose_to_action(position,
    quaternion_xyzw)` encodes a world-frame pose; `env.unwrapped.grasp(position, quaternion)`
    tries one without ending the step (the scene is restored afterwards).

    ## Observation Space
    A `Dict`, rendered anew after every step:

    | key | shape | dtype | unit / meaning |
    |---|---|---|---|
    | `rgb` | (H, W, 3) | uint8 | colour image |
    | `depth` | (H, W, 1) | float32 | metres along the optical axis; background at `far` |
    | `mask` | (H, W, 1) | uint8 | 1 on any object, 0 on table and background |
    | `segmentation` | (H, W, 1) | int32 | the object's scene id (1..N), 0 on table and background |
    | `view_matrix` | (16,) | float32 | pybullet/OpenGL view matrix, column-major |
    | `projection_matrix` | (16,) | float32 | pybullet/OpenGL projection matrix, column-major |

    Scene ids are given at reset in placement order and stay the same for the whole round; a
    removed object's id never comes back. `info["objects"]` maps each id to its object's name.

    ## Rewards
    1.0 for a step whose grasp carried exactly one object out (`"success"`), else 0.0.

    ## Outcomes
    `info["outcome"]` is one of `CLUTTER_OUTCOMES`:
    - `"success"`: exactly one object came up with the gripper (its centre of mass at least
      5 cm above where it rested) and was held through the shake; it leaves the scene.
    - `"multiple"`: the grasp was held, but two or more objects came up together (a double
      pick). All of them leave the scene and count as cleared, but the attempt is not a
      success: it counts against the grasp success rate and as a failure in a row.
    - `"collision"`: the open gripper intersects the table or any object at the pose (checked
      before closing, at every opening down to the narrowest); nothing moves.
    - `"empty"`: the fingers closed on nothing.
    - `"dropped"`: the fingers closed on something but it was lost or not lifted high enough.

    ## Starting State
    `reset(seed=..., options=...)` draws the objects from the pool (uniformly, with
    replacement as VGN does), their poses, then the camera: an elevation from `elevations_deg`
    and a uniform azimuth about the workspace centre (or a draw from `camera_ranges`), aimed
    `camera.target_height` above it. The scene settles (at most `SETTLE_TIME` simulated
    seconds, after at most `PILE_DROP_TIME` of falling for a pile), objects whose centre of
    mass ended outside the workspace are taken away (a pile can spill), and the rest are the
    round's placed objects (`info["placed"]`; it can be fewer than `num_objects` for a pile).

    Options: `scene` (`"packed"` or `"pile"`), `num_objects` (1-10), `split` (an object pool of
    `CLUTTER_SPLITS`), `objects` (a list of object names, registered ones included, used in
    that order instead of a draw), `scene_seed` (an int: the objects and their poses come from
    their own generator seeded with it, so the same scene can be shot by any camera and seed),
    `elevation`, `azimuth` (degrees) and `depth_noise` (a `DepthNoise` or None for this round).

    ## Episode End
    - `terminated` when no object is left in the workspace (`info["remaining"] == 0`). A
      round that placed none (a pile that spilled every object) is over at reset: `step`
      raises until the next `reset`.
    - `truncated` after `max_consecutive_failures` attempts in a row that were not a
      `"success"` (VGN's rule: 2), or after `max_attempts` attempts (default `2 * num_objects +
      2`, which VGN's rule never reaches first: each success removes an object).
    An object that leaves the workspace square or falls off the table, pushed by an attempt, is
    removed and counts as not cleared.

    ## Info
    At reset: `objects` ({id: name}), `scene`, `placed`, `remaining`, the camera fields of
    VRGrasp-v0 (`elevation_deg`, `azimuth_deg`, `camera`, `aim_point`) and `settled`. After a
    step also: `outcome`, `success`, `lifted` (ids carried out), `lost` (ids that left the
    workspace), `attempts`, `successes`, `cleared`, `gsr` (successes / attempts) and `dr`
    (cleared / placed) so far, and the trial's measurements and pose.

    ## Arguments
    - `render_mode`: `None`, `"rgb_array"` or `"human"` (as VRGrasp-v0).
    - `scene`: default scene, `"packed"` or `"pile"`.
    - `num_objects`: default number of objects, 1-10 (VGN evaluates 5).
    - `split`: default pool, one of `CLUTTER_SPLITS` (`"test"`, the novel tableware, by default).
    - `camera`, `camera_ranges`, `depth_noise`, `protocol`, `gripper`, `elevations_deg`: as
      VRGrasp-v0.
    - `workspace`: the `Workspace` box of gripper positions an action reaches, about the
      workspace centre (default `CLUTTER_ACTION_BOX`).
    - `max_consecutive_failures`: attempts in a row without a success that end a round.
    - `max_attempts`: attempts after which a round is truncated, or None for
      `2 * num_objects + 2`.

    Determinism: the same seed and options, then the same actions, give the same round, bit
    for bit. Memory stays flat over any number of rounds (`grasp_env.sim.World.rebuild`).

    ## Version History
    - v0: initial release.
    """

    env_id = "VRGraspClutter-v0"

    def __init__(
        self,
        render_mode: str | None = None,
        scene: str = "packed",
        num_objects: int = 5,
        split: str | Sequence[str] = "test",
        camera: CameraConfig | None = None,
        protocol: str | TrialProtocol = FAST,
        elevations_deg: tuple[float, ...] = ELEVATIONS_DEG,
        workspace: Workspace | None = None,
        gripper: GripperConfig | None = None,
        camera_ranges: CameraRanges | None = None,
        depth_noise: DepthNoise | None = None,
        max_consecutive_failures: int = 2,
        max_attempts: int | None = None,
    ) -> None:
        EzPickle.__init__(
            self,
            render_mode,
            scene,
            num_objects,
            split,
            camera,
            protocol,
            elevations_deg,
            workspace,
            gripper,
            camera_ranges,
            depth_noise,
            max_consecutive_failures,
            max_attempts,
        )
        self.scene = _check_scene(scene)
        self.num_objects = _check_count(num_objects)
        self.split = split
        clutter_pool(split)  # refuses an unknown split now, not at the first reset
        self.max_consecutive_failures = _positive(
            "max_consecutive_failures", max_consecutive_failures
        )
        if max_attempts is not None:
            max_attempts = _positive("max_attempts", max_attempts)
        self.max_attempts = max_attempts
        self._set_rig(render_mode, camera, camera_ranges, depth_noise, protocol, elevations_deg)
        self.workspace = workspace or CLUTTER_ACTION_BOX
        self.world = ClutterWorld(
            self.protocol, gripper, gui=render_mode == "human", renderer=self.camera.renderer
        )

        h, w = self.camera.height, self.camera.width
        self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                **image_spaces(self.camera),
                "segmentation": spaces.Box(0, MAX_OBJECTS, shape=(h, w, 1), dtype=np.int32),
                "view_matrix": view_matrix_space(self.camera, 0.0, camera_ranges),
                "projection_matrix": projection_matrix_space(self.camera, camera_ranges),
            }
        )
        self._origin = np.zeros(3)
        self._ids: dict[int, int] = {}  # body id -> scene id
        self._assets: dict[int, ObjectAsset] = {}  # scene id -> asset
        self._tally = RoundTally(0)
        self._depth_noise: DepthNoise | None = None
        self._viewpoint: Viewpoint | None = None
        self._episode_camera: CameraConfig | None = None
        self._observation: dict[str, np.ndarray] | None = None
        self._episode_info: dict[str, Any] = {}
        self._needs_reset = True
        self._closed = False

    # -- public helpers ---------------------------------------------------------------------
    @property
    def objects(self) -> dict[int, str]:
        """{scene id: object name} of the objects still in the scene."""
        return {sid: self._assets[sid].name for sid in sorted(self._ids.values())}

    def object_poses(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """{scene id: (position (3,), quaternion (4,) xyzw)} of every object frame, world."""
        self._require_open("object_poses")
        positions, quaternions = self.world.object_poses()
        ids = [self._ids[body] for body in self.world.objects]
        return {sid: (positions[k], quaternions[k]) for k, sid in enumerate(ids)}

    def grasp(self, position: np.ndarray, quaternion: np.ndarray) -> dict[str, Any]:
        """Try one grasp on the current scene without taking a step (what labelling calls).

        The scene is the one the last observation shows; the trial starts from its saved
        state every time, so calls are independent of one another and of the round.

        Args:
            position: (3,) gripper position, world, metres.
            quaternion: (4,) xyzw.

        Returns:
            The trial's result (`outcome` among `CLUTTER_OUTCOMES`, `success`, measurements)
            and `lifted`, the scene ids that came up with the gripper.
        """
        self._require_open("grasp")
        if self._needs_reset:
            raise RuntimeError("no round is running: call reset() before grasp()")
        position, quaternion = validate_pose(position, quaternion)
        result, lifted = self._attempt(position, quaternion)
        return {**result, "lifted": lifted}

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a round: draw and place the objects, let them settle, photograph the scene."""
        self._require_open("reset")
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}")
        scene = _check_scene(options.get("scene", self.scene))
        count = _check_count(options.get("num_objects", self.num_objects))
        pool = clutter_pool(options.get("split", self.split))
        fixed = options.get("objects")
        if fixed is not None:
            if isinstance(fixed, str) or not isinstance(fixed, Sequence) or not fixed:
                raise ValueError(
                    f"option 'objects' must be a non-empty list of object names, got {fixed!r}"
                )
            count = _check_count(len(fixed))
            fixed = [resolve_object(str(name)) for name in fixed]
        depth_noise = self.depth_noise
        if "depth_noise" in options:
            depth_noise = options["depth_noise"]
            if depth_noise is not None and not isinstance(depth_noise, DepthNoise):
                raise ValueError(
                    "option 'depth_noise' must be a DepthNoise or None, got "
                    f"{type(depth_noise).__name__}"
                )
        scene_rng = self.np_random
        if options.get("scene_seed") is not None:
            scene_seed = options["scene_seed"]
            if isinstance(scene_seed, bool) or not isinstance(scene_seed, (int, np.integer)):
                raise ValueError(f"option 'scene_seed' must be an int, got {scene_seed!r}")
            if scene_seed < 0:
                raise ValueError(f"option 'scene_seed' must be >= 0, got {scene_seed}")
            scene_rng = np.random.default_rng(int(scene_seed))

        assets, poses = self._draw_scene(scene, count, pool, fixed, scene_rng)
        rng = self.np_random
        elevation_draw = self.elevations_deg[int(rng.integers(len(self.elevations_deg)))]
        azimuth_draw = float(rng.uniform(0.0, 360.0))
        camera, offset = self.camera, np.zeros(2)
        if self.camera_ranges is not None:
            camera, elevation_draw, azimuth_draw, offset = self.camera_ranges.draw(rng, self.camera)
        elevation = option_angle(options, "elevation", elevation_draw, -89.0, 89.9)
        azimuth = option_angle(options, "azimuth", azimuth_draw, -720.0, 720.0)

        bodies = self.world.load_objects(
            [str(a.urdf_path) for a in assets], poses.positions, poses.quaternions
        )
        if scene == "pile":
            self.world.drop_into_box(WORKSPACE_HALF_SIDE, max_time=PILE_DROP_TIME)
        settled = self.world.settle(max_time=SETTLE_TIME)
        self._ids = {body: k + 1 for k, body in enumerate(bodies)}
        self._assets = {k + 1: asset for k, asset in enumerate(assets)}
        spilled = self._remove_strays()
        if spilled and self._ids:
            settled = self.world.settle(max_time=SETTLE_TIME) and settled
        self._tally = RoundTally(placed=len(self._ids))
        self._depth_noise = depth_noise
        aim_base = self._origin + np.array([offset[0], offset[1], 0.0])
        self._viewpoint = make_viewpoint(aim_base, camera, elevation, azimuth)
        self._episode_camera = camera
        self._max_attempts = self.max_attempts or 2 * count + 2
        self._episode_info = {
            "scene": scene,
            "objects": {sid: asset.name for sid, asset in self._assets.items()},
            "spilled": spilled,
            "elevation_deg": elevation,
            "azimuth_deg": azimuth % 360.0,
            "camera": camera,
            "aim_point": np.asarray(self._viewpoint.target, dtype=np.float64),
            "settled": settled,
        }
        self._observation = self._observe()
        self._needs_reset = not self._ids  # a pile that spilled every object: nothing to try
        return copy_observation(self._observation), self._info()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        """One grasp attempt; a held object leaves, the rest settle, the scene is shot again."""
        self._require_open("step")
        if self._needs_reset:
            raise RuntimeError("the round is over (or never started): call reset() first")
        action = validate_action(action)
        position, quaternion = self.action_to_pose(action)
        result, lifted = self._attempt(position, quaternion)
        if lifted:
            self.world.remove_objects([b for b, sid in self._ids.items() if sid in lifted])
            self._ids = {b: sid for b, sid in self._ids.items() if sid not in lifted}
        lost: list[int] = []
        if self._ids:
            self.world.settle(max_time=SETTLE_TIME)
            lost = self._remove_strays()
            if lost and self._ids:
                self.world.settle(max_time=SETTLE_TIME)
        self._tally = self._tally.after(result["outcome"], len(lifted))
        remaining = len(self._ids)
        terminated = remaining == 0
        truncated = not terminated and (
            self._tally.failures_in_a_row >= self.max_consecutive_failures
            or self._tally.attempts >= self._max_attempts
        )
        self._needs_reset = terminated or truncated
        self._observation = self._observe()  # a cleared table too: the round's last frame
        info = {
            **self._info(),
            **result,
            "lifted": lifted,
            "lost": lost,
            "position": position,
            "quaternion": quaternion,
        }
        reward = 1.0 if result["outcome"] == "success" else 0.0
        if self.render_mode == "human":
            self.render()
        return copy_observation(self._observation), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The scene (objects, table and the gripper where it is now) from a viewer camera."""
        self._require_open("render")
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return None
        viewer = self._viewer_camera
        viewpoint = Viewpoint(45.0, 225.0, viewer.distance, (0.0, 0.0, 0.08))
        return self._render(viewpoint, viewer)[0]

    # -- internals --------------------------------------------------------------------------
    def _draw_scene(self, scene, count, pool, fixed, rng):
        """The round's assets and starting poses (see `grasp_env.envs.clutter_scenes`).

        A packed scene of drawn objects tries up to `packed_draws(count)` of them, in the
        order drawn, and keeps those that fit; fixed objects must all fit.
        """
        if fixed is not None:
            assets = list(fixed)
        else:
            pool = _fitting(tuple(pool))
            draws = count if scene == "pile" else packed_draws(count)
            assets = [resolve_object(pool[int(k)]) for k in rng.integers(len(pool), size=draws)]
        try:
            if scene == "packed":
                footprints = [_footprint(a) for a in assets]
                poses, kept = packed_poses(
                    footprints, WORKSPACE_HALF_SIDE, rng, None if fixed is not None else count
                )
                return [assets[k] for k in kept], poses
            radii = [a.radius for a in assets]
            heights = [a.height for a in assets]
            coms = [a.com for a in assets]
            return assets, pile_poses(radii, heights, coms, WORKSPACE_HALF_SIDE, rng)
        except SceneDoesNotFit as err:
            names = [a.name for a in assets]
            raise ValueError(
                f"objects {names} do not fit a {scene} scene in the "
                f"{2 * WORKSPACE_HALF_SIDE:.2f} m workspace: {err}"
            ) from err

    def _attempt(
        self, position: np.ndarray, quaternion: np.ndarray
    ) -> tuple[dict[str, Any], list[int]]:
        """Run a trial from the saved scene; return its result and the scene ids that came up."""
        rest = self.world.rest_heights()
        result = self.world.run_trial(position, quaternion, self.protocol).to_dict()
        rises = self.world.object_coms()[:, 2] - rest
        lifted = [
            self._ids[body]
            for body, rise in zip(self.world.objects, rises, strict=True)
            if rise >= self.protocol.success_lift
        ]
        if result["outcome"] == "success":
            result["outcome"] = "success" if len(lifted) == 1 else "multiple"
            result["success"] = len(lifted) == 1
        else:
            lifted = []
        return result, sorted(lifted)

    def _remove_strays(self) -> list[int]:
        """Take away objects that left the workspace or the table; return their scene ids."""
        coms = self.world.object_coms()
        strays = [
            body
            for body, com in zip(self.world.objects, coms, strict=True)
            if max(abs(com[0]), abs(com[1])) > WORKSPACE_HALF_SIDE or com[2] < FELL_BELOW
        ]
        if strays:
            self.world.remove_objects(strays)
        ids = sorted(self._ids.pop(body) for body in strays)
        return ids

    def _observe(self) -> dict[str, np.ndarray]:
        cam = self._episode_camera
        rgb, zbuffer, seg, view, proj = self._render(self._viewpoint, cam)
        depth = linearize_depth(zbuffer, cam.near, cam.far)
        ids = np.zeros(int(max(seg.max(), 0)) + 2, dtype=np.int32)
        for body, sid in self._ids.items():
            if body < ids.size:
                ids[body] = sid
        segmentation = ids[np.clip(seg, -1, ids.size - 2)]  # background (-1) maps to the last 0
        observation = {
            "rgb": rgb,
            "depth": depth.reshape(cam.height, cam.width, 1).astype(np.float32),
            "mask": (segmentation > 0).astype(np.uint8)[:, :, None],
            "segmentation": segmentation[:, :, None],
            "view_matrix": np.asarray(view, dtype=np.float32),
            "projection_matrix": np.asarray(proj, dtype=np.float32),
        }
        if self._depth_noise is not None:
            observation = noisy_observation(observation, self._depth_noise, self.np_random)
        return observation

    def _info(self) -> dict[str, Any]:
        info = {
            key: value.copy() if isinstance(value, (np.ndarray, dict)) else value
            for key, value in self._episode_info.items()
        }
        return {**info, **self._tally.as_info(), "remaining": len(self._ids)}


_FOOTPRINTS: dict[tuple[str, int], np.ndarray] = {}
_FITTING: dict[tuple[str, ...], list[str]] = {}


def _fitting(pool: tuple[str, ...]) -> list[str]:
    """The pool's objects whose footprint radius fits the workspace (a draw picks only those)."""
    if pool not in _FITTING:
        fits = [n for n in pool if resolve_object(n).radius < WORKSPACE_HALF_SIDE - 1e-3]
        if not fits:
            raise ValueError(
                f"no object of {list(pool)[:5]}... fits the {2 * WORKSPACE_HALF_SIDE:.2f} m "
                "workspace"
            )
        _FITTING[pool] = fits
    return _FITTING[pool]


def _footprint(asset: ObjectAsset) -> np.ndarray:
    """(K, 2) the object's footprint hull (`clutter_scenes.footprint`), cached per mesh file."""
    key = (str(asset.visual_mesh_path), asset.visual_mesh_path.stat().st_mtime_ns)
    if key not in _FOOTPRINTS:
        _FOOTPRINTS[key] = footprint(load_mesh(asset.name).vertices)
    return _FOOTPRINTS[key]


def packed_draws(count: int) -> int:
    """Objects drawn for a packed scene of `count`: those that do not fit are left out.

    VGN tries 12 objects for 5; this keeps that ratio (2 per object asked, plus 2).
    """
    return 2 * count + 2


def _check_scene(scene: Any) -> str:
    if scene not in SCENES:
        raise ValueError(f"scene must be one of {list(SCENES)}, got {scene!r}")
    return str(scene)


def _check_count(count: Any) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
        raise ValueError(f"num_objects must be an int in [1, {MAX_OBJECTS}], got {count!r}")
    if not 1 <= int(count) <= MAX_OBJECTS:
        raise ValueError(f"num_objects must be in [1, {MAX_OBJECTS}], got {count}")
    return int(count)


def _positive(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(value)
