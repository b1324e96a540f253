r"""Action designs and a compact observation for RL: Gymnasium wrappers over VRGrasp-v0.

Pure numpy and scipy on top of `grasp_env.camera`; the simulator is reached only through the
wrapped env (``env.unwrapped.pose_to_action`` and ``step``). Everything a wrapper computes comes
from the episode's observation, never from the simulator's state: the *visible object* is the
masked depth pixels back-projected into the world (`visible_object`).

## Designs

| design | env id | action | what it is |
|---|---|---|---|
| ``"full"`` | ``VRGrasp-v0`` | `Box(-1, 1, (6,))` | a 6-DoF pose in the workspace (as is) |
| ``"object-centric"`` | ``VRGraspObjectCentric-v0`` | `Box(-1, 1, (6,))` | 6-DoF near the object |
| ``"top-down"`` | ``VRGraspTopDown-v0`` | `Box(-1, 1, (4,))` | x, y, height, yaw; straight down |

Both object-centric designs act in the **object frame**: origin at the visible points'
centroid, z up (world +z), x the camera's optical axis projected on the table (pointing away
from the camera), y = z x x (to the camera's left). So an action means the same grasp whatever
the camera's azimuth, and the image the policy sees turns with the frame.

The horizontal **reach** r is half the larger horizontal side of the visible points' bounding
box in the object frame plus 1 cm, clipped to [`REACH_MIN`, `REACH_MAX`] = [2, 15] cm: 4.5 cm
on a 7 cm bottle, 14 cm on a plate, so every visible part of the object and a margin around it
can be reached. Heights are above the table (the plane z = 0); "top" is the highest visible
point's height.

**Top-down, 4-DoF** (in the spirit of KukaDiverseObjectEnv's height hack: the approach is
straight down, only where and how deep is chosen):

| index | meaning | range |
|---|---|---|
| 0, 1 | gripper x, y in the object frame (offset from the visible centroid) | [-r, r] metres |
| 2 | height of the gripper origin (between the pads) above the table | [L/2 + 3 mm, top] metres |
| 3 | yaw: the closing direction's angle from the object frame's x, about z | [-pi/2, pi/2] rad |

L is the gripper's finger length (5 cm by default), so the lowest height keeps the fingertips
3 mm above the table. The jaw's 180-degree symmetry makes yaw -pi/2 and pi/2 the same grasp.

**Object-centric, 6-DoF**:

| index | meaning | range |
|---|---|---|
| 0, 1 | gripper x, y in the object frame | [-r, r] metres |
| 2 | height of the gripper origin above the table | [1 cm, top + 2 cm] metres |
| 3 | approach azimuth in the object frame (0: moving along +x, away from the camera) | [-pi, pi] |
| 4 | approach polar angle: 0 straight down, pi/2 horizontal | [0, pi/2] |
| 5 | roll about the approach axis | [-pi/2, pi/2] |

Angles in radians.

The orientation in the object frame is Rz(azimuth) Ry(pi - polar) Rz(roll), as in
`grasp_env.envs.action` (the approach is ``(cos az sin pol, sin az sin pol, -cos pol)``) but
without approaches from below the table.

A wrapper turns its action into a world pose, clips the position into VRGrasp-v0's workspace
box and steps the wrapped env with ``env.unwrapped.pose_to_action(position, quaternion)``.
`info` after `step` holds the world pose tried (``position``, ``quaternion``, as VRGrasp-v0
reports it), the ``design`` and the ``design_action``; `info` after `reset` and `step` holds
``visible_centroid`` (3,) world metres and ``visible_points`` (how many pixels showed the object).

## The compact observation

`CompactObservation` replaces VRGrasp-v0's images and matrices by a crop around the visible
object and a few numbers (any design; ``gym.make(id, observation="compact")``):

| key | shape | dtype | unit / meaning |
|---|---|---|---|
| ``depth`` | (64, 64, 1) | float32 | metres relative to the visible centroid's depth (a) |
| ``mask`` | (64, 64, 1) | uint8 | 1 on the object (left out with ``with_mask=False``) |
| ``camera`` | (6,) | float32 | eye minus visible centroid (3, metres), optical axis (3, unit) (b) |
| ``object`` | (7,) | float32 | centroid height above the table, box corners (6), metres (c) |

(a) Along the optical axis, clipped to [-0.25, 0.25]; background and pixels outside the image
read +0.25. (b) Both in the object frame. (c) The visible points' bounding-box lower and upper
corners in the object frame, relative to the centroid.

The crop is a square window of `WINDOW_M` = 0.32 m side (the critic's grid: the tallest object
is 28.8 cm, the widest 25.7 cm), centred on the centroid's projection and perpendicular to the
optical axis at the centroid's depth, sampled at the nearest pixel: one crop pixel is 5 mm
whatever the camera's distance. Rows run down and columns right, as in the image.

## The height-map observation

`HeightmapObservation` (``gym.make(id, observation="heightmap")``, the object-centric designs
only) gives what the camera saw as a top-down height map in the object frame, and what the
design's action means in metres:

| key | shape | dtype | unit / meaning |
|---|---|---|---|
| ``heightmap`` | (64, 64, 3) | float32 | height above the table (m), object 0/1, seen 0/1 (d) |
| ``scale`` | (5,) | float32 | reach r, lowest and highest height, max opening, finger length (m) |
| ``camera`` | (6,) | float32 | as in the compact observation |

(d) `grasp_env.envs.heightmap`: 5 mm cells over 0.32 m centred on the visible centroid, rows
along the object frame's +x, columns along +y, so a top-down action's x and y are a point of
the grid. With ``scale`` an action's world meaning follows from the observation alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from scipy.spatial.transform import Rotation

from grasp_env.camera import backproject_depth, cam2world_cv, intrinsic_cv, near_far
from grasp_env.envs.heightmap import HEIGHT_MAX_M, HEIGHTMAP_SIZE, height_map
from grasp_env.observation import GEOMETRY_KEYS, check_observation, observation_key

__all__ = [
    "ACTION_BOXES",
    "CROP_SIZE",
    "DEPTH_RANGE_M",
    "DESIGNS",
    "DESIGN_IDS",
    "OBSERVATIONS",
    "REACH_MAX",
    "REACH_MIN",
    "WINDOW_M",
    "CompactObservation",
    "DesignAction",
    "HeightmapObservation",
    "ObjectCentricAction",
    "TopDownAction",
    "VisibleObject",
    "check_choices",
    "crop",
    "heightmap_entries",
    "make_design_env",
    "object_centric_heights",
    "object_centric_pose",
    "visible_object",
    "wrap",
]

DESIGN_IDS: Mapping[str, str] = {
    "full": "VRGrasp-v0",
    "object-centric": "VRGraspObjectCentric-v0",
    "top-down": "VRGraspTopDown-v0",
}
"""Each action design's registered env id."""
DESIGNS: tuple[str, ...] = tuple(DESIGN_IDS)
ACTION_BOXES: Mapping[str, tuple[str, ...]] = {
    "full": (
        "x, y: the placement point +-0.18 m",
        "z: 0 to 0.34 m above the table",
        "approach azimuth: [-pi, pi]",
        "approach polar: [0, pi] (0 straight down)",
        "roll: [-pi/2, pi/2]",
    ),
    "object-centric": (
        "x, y: the visible centroid +-r in the object frame",
        "z: 0.01 m to the visible top + 0.02 m above the table",
        "approach azimuth: [-pi, pi] in the object frame",
        "approach polar: [0, pi/2] (0 straight down)",
        "roll: [-pi/2, pi/2]",
    ),
    "top-down": (
        "x, y: the visible centroid +-r in the object frame",
        "z: L/2 + 0.003 m (fingertips over the table) to the visible top",
        "yaw: [-pi/2, pi/2] from the object frame's x (approach straight down)",
    ),
}
"""Each design's action box in words (metres, radians), entry by entry; r is the reach."""
OBSERVATIONS: tuple[str, ...] = ("full", "compact", "heightmap")
"""``"full"``: VRGrasp-v0's images and matrices; ``"compact"``: `CompactObservation`;
``"heightmap"``: `HeightmapObservation` (the object-centric designs only)."""

TABLE_Z = 0.0
"""The table top is the world plane z = 0, metres."""
REACH_MIN = 0.02
"""Smallest horizontal reach around the visible centroid, metres."""
REACH_MAX = 0.15
"""Largest horizontal reach around the visible centroid, metres."""
REACH_MARGIN = 0.01
"""Reach beyond half the visible bounding box's larger horizontal side, metres."""
FINGERTIP_CLEARANCE = 0.003
"""Top-down: the fingertips stay this far above the table at the lowest height, metres."""
LOWEST_OBLIQUE = 0.01
"""Object-centric: the lowest height of the gripper origin above the table, metres."""
ABOVE_TOP = 0.02
"""Object-centric: the highest gripper origin above the visible top, metres."""
WINDOW_M = 0.32
"""Side of the compact observation's crop window, metres at the centroid's depth."""
CROP_SIZE = 64
"""The compact crop's side, pixels."""
DEPTH_RANGE_M = 0.25
"""The compact depth is clipped to [-0.25, 0.25] m around the centroid's depth."""
_OBJECT_BOUND = 1.0  # metres: bound of the compact "object" entries (objects are < 0.3 m)


@dataclass(frozen=True)
class VisibleObject:
    """What one observation shows of the object: its back-projected masked depth points.

    Attributes:
        centroid: (3,) float64 the points' mean, world, metres.
        frame: (3, 3) float64 the object frame's axes (columns x, y, z) in the world.
        lower: (3,) float64 the points' bounding-box lower corner in the object frame,
            relative to the centroid, metres.
        upper: (3,) float64 the upper corner, likewise.
        eye: (3,) float64 the camera position, world, metres.
        axis: (3,) float64 the camera's optical axis (unit), world.
        count: How many pixels showed the object (0: none; the centroid is then where the
            optical axis meets the table, or 0.5 m along it, and the box is empty).
    """

    centroid: np.ndarray
    frame: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    eye: np.ndarray
    axis: np.ndarray
    count: int

    @property
    def top(self) -> float:
        """The highest visible point's height above the table, metres."""
        return float(self.centroid[2] + self.upper[2] - TABLE_Z)

    @property
    def reach(self) -> float:
        """The horizontal reach r of the object-centric designs, metres (module docstring)."""
        half = 0.5 * float(max(self.upper[0] - self.lower[0], self.upper[1] - self.lower[1]))
        return float(np.clip(half + REACH_MARGIN, REACH_MIN, REACH_MAX))

    def to_world(self, offset: np.ndarray) -> np.ndarray:
        """(3,) world point of an object-frame offset from the centroid, metres."""
        return self.centroid + self.frame @ np.asarray(offset, dtype=np.float64)


def _object_frame(axis: np.ndarray) -> np.ndarray:
    """(3, 3) columns x (the optical axis on the table), y = z x x, z up."""
    horizontal = np.array([axis[0], axis[1], 0.0])
    norm = np.linalg.norm(horizontal)
    x = horizontal / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, 1.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def visible_object(observation: Mapping) -> VisibleObject:
    """The object as an observation shows it (no simulator state).

    Args:
        observation: VRGrasp-v0's observation dict (``depth`` (H, W, 1) float32 metres,
            ``mask`` (H, W, 1) uint8, ``view_matrix`` and ``projection_matrix`` (16,)).

    Returns:
        Its centroid, object frame and bounding box.

    Raises:
        ValueError: If the observation is malformed.
        TypeError: If it is not a mapping.
    """
    obs = check_observation(observation, GEOMETRY_KEYS)
    pose = cam2world_cv(obs["view_matrix"])
    eye, axis = pose[:3, 3].copy(), pose[:3, 2] / np.linalg.norm(pose[:3, 2])
    frame = _object_frame(axis)
    points = backproject_depth(
        obs["depth"], obs["view_matrix"], obs["projection_matrix"], obs["mask"]
    )
    if len(points) == 0:
        hit = (TABLE_Z - eye[2]) / axis[2] if axis[2] < -1e-6 else -1.0
        centroid = eye + (hit if 0.0 < hit < 2.0 else 0.5) * axis
        zero = np.zeros(3)
        return VisibleObject(centroid, frame, zero, zero.copy(), eye, axis, 0)
    centroid = points.mean(axis=0)
    local = (points - centroid) @ frame
    return VisibleObject(
        centroid, frame, local.min(axis=0), local.max(axis=0), eye, axis, len(points)
    )


def _checked_action(action: Any, size: int) -> np.ndarray:
    """A (size,) float64 copy of a finite action in [-1, 1]; ValueError otherwise."""
    try:
        arr = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"action must be {size} numbers in [-1, 1], got {action!r}") from err
    if arr.shape != (size,):
        raise ValueError(f"action must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"action must be finite (no NaN or inf), got {arr.tolist()}")
    if np.any(np.abs(arr) > 1.0 + 1e-6):
        raise ValueError(f"action entries must lie in [-1, 1], got {arr.tolist()}")
    return np.clip(arr, -1.0, 1.0)


def _base_env(env: gym.Env) -> Any:
    base = env.unwrapped
    for method in ("pose_to_action", "workspace", "placement_point", "gripper"):
        if not hasattr(base, method):
            raise TypeError(f"a design wraps VRGrasp-v0; {type(base).__name__} has no {method}")
    return base


class DesignAction(gym.ActionWrapper, EzPickle):
    """Base of the object-centric action designs: an action in the visible object's frame.

    Subclasses set ``design``, ``action_space`` and `pose`. `reset` finds the visible object
    on the episode's observation; `step` turns the action into a world pose, clips its position
    into VRGrasp-v0's workspace box and runs the wrapped env's trial there.

    Args:
        env: A VRGrasp-v0 env (`VRGraspEnv`, ``gym.make("VRGrasp-v0")``, or it wrapped, as in
            ``VRGraspCritic-v0``).

    Raises:
        TypeError: If ``env`` is not VRGrasp-v0's.
    """

    design: str = ""

    def __init__(self, env: gym.Env) -> None:
        EzPickle.__init__(self, env)
        gym.ActionWrapper.__init__(self, env)
        self._base = _base_env(env)
        self._visible: VisibleObject | None = None

    @property
    def spec(self) -> Any:
        """The wrapped env's spec (`wrap`'s note on specs)."""
        return self.env.spec

    @property
    def gripper(self) -> Any:
        """The wrapped VRGrasp-v0's `grasp_env.gripper.GripperConfig`."""
        return self._base.gripper

    @property
    def visible(self) -> VisibleObject:
        """The episode's visible object (after `reset`)."""
        if self._visible is None:
            raise RuntimeError("call reset() first")
        return self._visible

    def pose(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World pose of an action: position (3,) metres, quaternion (4,) xyzw, unclipped."""
        raise NotImplementedError

    def action(self, action: np.ndarray) -> np.ndarray:
        """VRGrasp-v0's (6,) float32 action of this design's action (position clipped)."""
        position, quaternion = self.pose(action)
        low, high = self._base.workspace.bounds(self._base.placement_point)
        return self._base.pose_to_action(np.clip(position, low, high), quaternion)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the wrapped env and find the visible object on its observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._visible = visible_object(obs)
        return obs, self._add_visible(info)

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """One grasp at the action's pose; an invalid action raises before anything changes."""
        base_action = self.action(action)
        obs, reward, terminated, truncated, info = self.env.step(base_action)
        info = self._add_visible(info)
        info.update(design=self.design, design_action=np.asarray(action, dtype=np.float32))
        return obs, reward, terminated, truncated, info

    def _add_visible(self, info: dict[str, Any]) -> dict[str, Any]:
        visible = self.visible
        info.update(visible_centroid=visible.centroid.copy(), visible_points=visible.count)
        return info


class TopDownAction(DesignAction):
    """Top-down 4-DoF: x, y around the visible centroid, height, yaw; the approach is straight down.

    `Box(-1, 1, (4,), float32)`; the table in the module docstring gives each entry's range in
    metres and radians.
    """

    design = "top-down"

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)

    def height_range(self) -> tuple[float, float]:
        """(lowest, highest) gripper origin height above the table this episode, metres."""
        low = TABLE_Z + self.gripper.finger_length / 2.0 + FINGERTIP_CLEARANCE
        return low, max(self.visible.top, low)

    def pose(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World pose of a (4,) action: position (3,) metres, quaternion (4,) xyzw."""
        a = _checked_action(action, 4)
        visible = self.visible
        low, high = self.height_range()
        position = visible.to_world([a[0] * visible.reach, a[1] * visible.reach, 0.0])
        position[2] = low + 0.5 * (a[2] + 1.0) * (high - low)
        yaw = 0.5 * math.pi * a[3]
        closing = np.array([math.cos(yaw), math.sin(yaw), 0.0])  # gripper +y, object frame
        approach = np.array([0.0, 0.0, -1.0])  # gripper +z
        axes = np.stack([np.cross(closing, approach), closing, approach], axis=1)
        return position, Rotation.from_matrix(visible.frame @ axes).as_quat()


class ObjectCentricAction(DesignAction):
    """Object-centric 6-DoF: a position around the visible object and an approach from above.

    `Box(-1, 1, (6,), float32)`; the table in the module docstring gives each entry's range in
    metres and radians.
    """

    design = "object-centric"

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)

    def height_range(self) -> tuple[float, float]:
        """(lowest, highest) gripper origin height above the table this episode, metres."""
        return object_centric_heights(self.visible)

    def pose(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World pose of a (6,) action: position (3,) metres, quaternion (4,) xyzw."""
        return object_centric_pose(action, self.visible)


def object_centric_heights(visible: VisibleObject) -> tuple[float, float]:
    """(lowest, highest) gripper origin height above the table of the object-centric design."""
    low = TABLE_Z + LOWEST_OBLIQUE
    return low, max(visible.top + ABOVE_TOP, low)


def object_centric_pose(
    action: np.ndarray, visible: VisibleObject
) -> tuple[np.ndarray, np.ndarray]:
    """World pose of an object-centric (6,) action around ``visible`` (module docstring).

    Returns:
        position (3,) metres (not clipped into any action box), quaternion (4,) xyzw.

    Raises:
        ValueError: If the action is not 6 finite numbers in [-1, 1].
    """
    a = _checked_action(action, 6)
    low, high = object_centric_heights(visible)
    position = visible.to_world([a[0] * visible.reach, a[1] * visible.reach, 0.0])
    position[2] = low + 0.5 * (a[2] + 1.0) * (high - low)
    azimuth, polar, roll = math.pi * a[3], 0.25 * math.pi * (a[4] + 1.0), 0.5 * math.pi * a[5]
    local = Rotation.from_euler("ZYZ", [azimuth, math.pi - polar, roll])
    return position, (Rotation.from_matrix(visible.frame) * local).as_quat()


_ACTIONS: Mapping[str, type[DesignAction] | None] = {
    "full": None,
    "object-centric": ObjectCentricAction,
    "top-down": TopDownAction,
}


def _camera_space(far: float) -> spaces.Box:
    """The ``camera`` entry's space: eye offset within twice the far plane, a unit axis."""
    return spaces.Box(
        np.array([-2.0 * far] * 3 + [-1.0] * 3, dtype=np.float32),
        np.array([2.0 * far] * 3 + [1.0] * 3, dtype=np.float32),
        dtype=np.float32,
    )


def _camera_entry(visible: VisibleObject, space: spaces.Box) -> np.ndarray:
    """(6,) float32: the eye minus the centroid and the optical axis, in the object frame."""
    local_eye = visible.frame.T @ (visible.eye - visible.centroid)
    camera = np.concatenate([local_eye, visible.frame.T @ visible.axis])
    return np.clip(camera, space.low, space.high).astype(np.float32)


class _PerEpisodeObservation(gym.ObservationWrapper):
    """An observation wrapper that computes its observation once per episode.

    VRGrasp-v0's step returns the observation its reset returned, so the result for the same
    observation (by `observation_key`) is kept and copied. Subclasses give `_compute`.
    """

    _last: tuple[bytes, dict[str, np.ndarray]] | None = None

    @property
    def spec(self) -> Any:
        """The wrapped env's spec (`wrap`'s note on specs)."""
        return self.env.spec

    def _compute(self, obs: Mapping, observation: Mapping) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def observation(self, observation: Mapping) -> dict[str, np.ndarray]:
        """This wrapper's observation of one VRGrasp-v0 observation."""
        obs = check_observation(observation, GEOMETRY_KEYS)
        key = observation_key(obs, GEOMETRY_KEYS)
        if self._last is not None and self._last[0] == key:
            return {k: v.copy() for k, v in self._last[1].items()}
        out = self._compute(obs, observation)
        self._last = (key, {k: v.copy() for k, v in out.items()})
        return out


class CompactObservation(_PerEpisodeObservation, EzPickle):
    """A depth crop around the visible object, its mask, and the camera and object as numbers.

    The module docstring's table gives the keys, shapes and units.

    Args:
        env: A VRGrasp-v0 env, possibly wrapped by an action design.
        with_mask: Include the ``mask`` crop. Defaults to True.

    Raises:
        TypeError: If ``env``'s observation is not VRGrasp-v0's.
    """

    def __init__(self, env: gym.Env, with_mask: bool = True) -> None:
        EzPickle.__init__(self, env, with_mask)
        gym.ObservationWrapper.__init__(self, env)
        inner = env.observation_space
        if not isinstance(inner, spaces.Dict) or any(k not in inner.spaces for k in GEOMETRY_KEYS):
            raise TypeError(f"CompactObservation wraps VRGrasp-v0's Dict observation, got {inner}")
        self.with_mask = bool(with_mask)
        far = float(inner["depth"].high.max())
        size = (CROP_SIZE, CROP_SIZE, 1)
        keys: dict[str, spaces.Space] = {
            "depth": spaces.Box(-DEPTH_RANGE_M, DEPTH_RANGE_M, shape=size, dtype=np.float32),
            "camera": _camera_space(far),
            "object": spaces.Box(-_OBJECT_BOUND, _OBJECT_BOUND, shape=(7,), dtype=np.float32),
        }
        if self.with_mask:
            keys["mask"] = spaces.Box(0, 1, shape=size, dtype=np.uint8)
        self.observation_space = spaces.Dict(keys)

    def _compute(self, obs: Mapping, observation: Mapping) -> dict[str, np.ndarray]:
        """The compact observation of one checked VRGrasp-v0 observation."""
        visible = visible_object(observation)
        depth, mask = crop(obs, visible)
        shape = np.concatenate([[visible.centroid[2] - TABLE_Z], visible.lower, visible.upper])
        out = {
            "depth": depth[:, :, None].astype(np.float32),
            "camera": _camera_entry(visible, self.observation_space["camera"]),
            "object": np.clip(shape, -_OBJECT_BOUND, _OBJECT_BOUND).astype(np.float32),
        }
        if self.with_mask:
            out["mask"] = mask[:, :, None].astype(np.uint8)
        return out


class HeightmapObservation(_PerEpisodeObservation, EzPickle):
    """A top-down height map in the object frame, the action's scale and the camera.

    The module docstring's table gives the keys, shapes and units.

    Args:
        env: An object-centric design (`TopDownAction` or `ObjectCentricAction`) around
            VRGrasp-v0.

    Raises:
        TypeError: If ``env`` is not an object-centric design's.
    """

    def __init__(self, env: gym.Env) -> None:
        EzPickle.__init__(self, env)
        gym.ObservationWrapper.__init__(self, env)
        if not isinstance(env, DesignAction):
            raise TypeError(
                "the heightmap observation needs an object-centric design (top-down or "
                f"object-centric) around VRGrasp-v0, got {type(env).__name__}"
            )
        far = float(env.observation_space["depth"].high.max())
        size = (HEIGHTMAP_SIZE, HEIGHTMAP_SIZE, 3)
        high = np.ones(size, dtype=np.float32)
        high[:, :, 0] = HEIGHT_MAX_M
        self.observation_space = spaces.Dict(
            {
                "heightmap": spaces.Box(np.zeros(size, np.float32), high, dtype=np.float32),
                "scale": spaces.Box(0.0, _OBJECT_BOUND, shape=(5,), dtype=np.float32),
                "camera": _camera_space(far),
            }
        )

    def _compute(self, obs: Mapping, observation: Mapping) -> dict[str, np.ndarray]:
        """The height-map observation of one checked observation (after the design's reset)."""
        design: DesignAction = self.env  # type: ignore[assignment]
        return heightmap_entries(
            obs, design.visible, design.height_range(), design.gripper, self.observation_space
        )


def heightmap_entries(
    observation: Mapping[str, np.ndarray],
    visible: VisibleObject,
    heights: tuple[float, float],
    gripper: Any,
    space: spaces.Dict,
) -> dict[str, np.ndarray]:
    """`HeightmapObservation`'s entries (module docstring) of one checked observation.

    Args:
        observation: `grasp_env.observation.check_observation`'s output.
        visible: The object acted on (its mask's `visible_object`).
        heights: The design's (lowest, highest) gripper heights for it, metres.
        gripper: A `grasp_env.gripper.GripperConfig` (its opening and finger length).
        space: The observation's space (its ``camera`` bounds clip the camera entry).

    Returns:
        ``heightmap`` (64, 64, 3), ``scale`` (5,) and ``camera`` (6,), float32.
    """
    low, high = heights
    return {
        "heightmap": height_map(observation, visible.centroid, visible.frame, TABLE_Z),
        "scale": np.array(
            [visible.reach, low, high, gripper.max_opening, gripper.finger_length],
            dtype=np.float32,
        ),
        "camera": _camera_entry(visible, space["camera"]),
    }


def crop(
    observation: Mapping[str, np.ndarray], visible: VisibleObject
) -> tuple[np.ndarray, np.ndarray]:
    """The compact depth and mask crops (module docstring) of a checked observation.

    Args:
        observation: `grasp_env.observation.check_observation`'s output (``depth`` (H, W)
            float64 metres, ``mask`` (H, W) bool, the matrices).
        visible: `visible_object` of the same observation.

    Returns:
        depth (64, 64) float64 metres relative to the centroid's depth, in [-0.25, 0.25];
        mask (64, 64) bool.
    """
    depth, mask = observation["depth"], observation["mask"]
    height, width = depth.shape
    intrinsic = intrinsic_cv(observation["projection_matrix"], width, height)
    pose = cam2world_cv(observation["view_matrix"])
    centre = pose[:3, :3].T @ (visible.centroid - pose[:3, 3])  # OpenCV camera frame
    z = max(float(centre[2]), 1e-3)
    u_c, v_c = (intrinsic @ (centre / z))[:2]
    offsets = ((np.arange(CROP_SIZE) + 0.5) / CROP_SIZE - 0.5) * WINDOW_M / z
    cols = np.floor(u_c + intrinsic[0, 0] * offsets).astype(np.int64)
    rows = np.floor(v_c + intrinsic[1, 1] * offsets).astype(np.int64)
    inside = (rows[:, None] >= 0) & (rows[:, None] < height)
    inside = inside & (cols[None, :] >= 0) & (cols[None, :] < width)
    r = np.clip(rows, 0, height - 1)[:, None]
    c = np.clip(cols, 0, width - 1)[None, :]
    _, far = near_far(observation["projection_matrix"])
    seen = depth[r, c]
    relative = np.where(inside & (seen < far * (1.0 - 1e-4)), seen - z, DEPTH_RANGE_M)
    return np.clip(relative, -DEPTH_RANGE_M, DEPTH_RANGE_M), inside & mask[r, c]


def check_choices(design: str, observation: str) -> None:
    """Raise ValueError, naming the choices, for an unknown design or observation."""
    if design not in DESIGNS:
        raise ValueError(f"design must be one of {DESIGNS}, got {design!r}")
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
    if observation == "heightmap" and design == "full":
        raise ValueError(
            "the heightmap observation is in the object frame: it needs design 'top-down' or "
            "'object-centric', got design 'full'"
        )


def wrap(env: gym.Env, design: str = "full", observation: str = "full") -> gym.Env:
    """Wrap a VRGrasp-v0 env (or one wrapping it) in a design's action and an observation.

    Args:
        env: ``gym.make("VRGrasp-v0")``, `VRGraspEnv`, ``gym.make("VRGraspCritic-v0")``, ...
        design: One of `DESIGNS`. Defaults to ``"full"`` (the action unchanged).
        observation: One of `OBSERVATIONS`. Defaults to ``"full"`` (unchanged).

    Returns:
        The wrapped env (``env`` itself for ``"full"``, ``"full"``).

    The wrappers leave ``env.spec`` as the wrapped env has it: they are part of the design
    ids' entry point (`make_design_env`), whose spec records ``design`` and ``observation`` in
    its kwargs, so ``gym.make(env.spec)`` rebuilds a design env exactly; an env wrapped here by
    hand is rebuilt from its spec without them.

    Raises:
        ValueError: For an unknown design or observation.
    """
    check_choices(design, observation)
    action = _ACTIONS[design]
    if action is not None:
        env = action(env)
    if observation == "compact":
        env = CompactObservation(env)
    elif observation == "heightmap":
        env = HeightmapObservation(env)
    return env


def make_design_env(design: str, observation: str = "full", **env_kwargs: Any) -> gym.Env:
    """Build `VRGraspEnv` wrapped for a design (the entry point of the design env ids).

    ``gym.make("VRGraspTopDown-v0", observation="compact", split="test")`` calls this with
    ``design="top-down"``.

    Args:
        design: One of `DESIGNS`.
        observation: ``"full"`` (default) or ``"compact"``.
        **env_kwargs: `VRGraspEnv`'s arguments (``render_mode``, ``split``, ``camera``, ...).

    Returns:
        The wrapped env.
    """
    from grasp_env.envs.vr_grasp_v0 import VRGraspEnv

    check_choices(design, observation)  # before a simulator is started
    return wrap(VRGraspEnv(**env_kwargs), design, observation)
