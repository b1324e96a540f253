r"""The object-centric action design in clutter: one grasp per step on one visible object.

``VRGraspClutterObjectCentric-v0`` is `VRGraspClutter-v0` (multi-step rounds: an attempt per
step, a held object leaves, two failures in a row end the round) seen and acted on as the
single-object ``VRGraspObjectCentric-v0`` with its ``"heightmap"`` observation
(`grasp_env.envs.designs`): the same spaces, so a policy trained on single objects acts here
unchanged and can be trained further.

Each step acts on one **target**, a visible object picked from the frame alone (`TargetPicker`):

- the candidates are the objects with at least `TARGET_MIN_PIXELS` pixels of segment;
- they are taken highest visible point first (`TARGET_ORDER`, the top of a pile: chosen on
  validation rounds over the nearest to the workspace centre and the largest segment,
  `TARGET_ORDERS`);
- an object attempted since the set of visible objects last changed is skipped, so after a
  failed attempt that removed nothing the next step acts on the next candidate; once every
  candidate was tried, the order starts again.

The target's segment becomes the mask (the height map's object channel), so the object frame,
the reach and the action's heights are the target's (`designs.visible_object`), while the height
map's height and seen channels show the whole scene, neighbours included. An action is the
object-centric design's: its world pose is clipped into the clutter env's action box.

The design reads ``segmentation`` (the env's). `info` after `reset` and `step` adds ``target``
(the scene id acted on next, 0 if none is visible) besides the design's ``visible_centroid``
and ``visible_points``; after `step` also ``acted_on``, the scene id that step's attempt was
made around.

Training mixes the scene types: with ``scenes`` (default both), each round whose reset options
name no ``scene`` draws one uniformly from the wrapper's own generator, seeded by
``reset(seed=...)``. Every episode has something to grasp: a round that placed no object (a
pile can spill all of them out of the workspace) is drawn again from the env's generator.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat

import numpy as np

from grasp_env.camera import backproject_depth
from grasp_env.envs.clutter_scenes import SCENES
from grasp_env.envs.designs import (
    HeightmapObservation,
    ObjectCentricAction,
    visible_object,
)

__all__ = [
    "CLUTTER_DESIGN_IDS",
    "ClutterObjectCentricAction",
    "TARGET_MIN_PIXELS",
    "TARGET_ORDER",
    "TARGET_ORDERS",
    "TargetPicker",
    "make_clutter_design_env",
    "target_observation",
]

CLUTTER_DESIGN_IDS: Mapping[str, str] = {
    "clutter-object-centric": "VRGraspClutterObjectCentric-v0",
}
"""Each clutter design's registered env id."""
TARGET_MIN_PIXELS = 20
"""A segment smaller than this many pixels is not a target (a sliver behind a neighbour)."""
MAX_REDRAWS = 10
"""A round that placed no object (a pile that spilled all) is drawn again, at most this often."""


def _segments(observation: Mapping) -> np.ndarray:
    if "segmentation" not in observation:
        raise ValueError(
            "the clutter design reads 'segmentation' (VRGraspClutter-v0's observation), got "
            f"keys {sorted(observation)}"
        )
    return np.asarray(observation["segmentation"]).reshape(np.shape(observation["depth"])[:2])


def target_observation(observation: Mapping, target: int) -> dict[str, np.ndarray]:
    """The frame with the target's segment as the mask (VRGrasp-v0's keys and ``segmentation``).

    Args:
        observation: A `VRGraspClutter-v0` observation.
        target: A scene id (0: no object, an empty mask).

    Returns:
        A new dict of the same arrays (not copied) but ``mask``: (H, W, 1) uint8, 1 on the
        target.
    """
    segments = _segments(observation)
    out = {k: np.asarray(v) for k, v in observation.items()}
    out["mask"] = ((segments == target) & (target > 0)).astype(np.uint8)[:, :, None]
    return out


TARGET_ORDERS: tuple[str, ...] = ("centre", "highest", "largest")
"""How `TargetPicker` orders the visible objects: ``"centre"``, the visible points' centroid
nearest the workspace centre horizontally; ``"highest"``, the highest visible point first (the
top of a pile); ``"largest"``, the most segment pixels first (the least hidden)."""
TARGET_ORDER = "highest"
"""The design's order: chosen on validation rounds by a rule fixed before the run
(``experiments/clutter_targets.py``, its record ``experiments/records/clutter_targets.json``:
the single-object PPO policy cleared more with it than with ``"centre"`` or ``"largest"``)."""


class TargetPicker:
    """Which visible object an object-centric clutter step acts on (module docstring).

    Stateful across the steps of one round, from frames alone: call `reset` when a round starts.

    Args:
        order: One of `TARGET_ORDERS`. Defaults to `TARGET_ORDER`.

    Raises:
        ValueError: An unknown order.
    """

    def __init__(self, order: str = TARGET_ORDER) -> None:
        if order not in TARGET_ORDERS:
            raise ValueError(f"order must be one of {TARGET_ORDERS}, got {order!r}")
        self.order = order
        self._seen: frozenset[int] = frozenset()
        self._tried: set[int] = set()

    def reset(self) -> None:
        """Forget the round's attempts."""
        self._seen, self._tried = frozenset(), set()

    def candidates(self, observation: Mapping) -> list[int]:
        """The visible scene ids in the picker's order (ties: lower id first)."""
        segments = _segments(observation)
        ids, counts = np.unique(segments, return_counts=True)
        pixels = {int(i): int(c) for i, c in zip(ids, counts, strict=True) if i > 0}
        ids = [sid for sid, c in pixels.items() if c >= TARGET_MIN_PIXELS]
        depth = observation["depth"]
        view, projection = observation["view_matrix"], observation["projection_matrix"]
        key = {}
        for sid in ids:
            if self.order == "largest":
                key[sid] = -pixels[sid]
                continue
            points = backproject_depth(depth, view, projection, segments == sid)
            if not len(points):
                key[sid] = np.inf
            elif self.order == "centre":
                key[sid] = float(np.hypot(*points[:, :2].mean(axis=0)))
            else:
                key[sid] = -float(points[:, 2].max())
        return sorted(ids, key=lambda sid: (key[sid], sid))

    def choose(self, observation: Mapping) -> int:
        """The target of the next attempt on this frame (0 if none is visible); marks it tried."""
        ids = self.candidates(observation)
        if not ids:
            return 0
        if frozenset(ids) != self._seen:  # something left or came into view: start afresh
            self._seen, self._tried = frozenset(ids), set()
        fresh = [sid for sid in ids if sid not in self._tried]
        if not fresh:  # every candidate tried on this scene: the order starts again
            self._tried, fresh = set(), ids
        self._tried.add(fresh[0])
        return fresh[0]


class ClutterObjectCentricAction(ObjectCentricAction):
    """The object-centric 6-DoF design acting on one visible object of a clutter scene.

    Args:
        env: A `VRGraspClutter-v0` env.
        scenes: Scene types a round draws from when its reset options name none, or None to
            keep the env's default. Defaults to ``("packed", "pile")``.
        target: How the target is picked (`TARGET_ORDERS`). Defaults to `TARGET_ORDER`.

    Raises:
        TypeError: If ``env`` is not a VRGrasp env.
        ValueError: An unknown scene type.
    """

    design = "clutter-object-centric"

    def __init__(
        self, env: Any, scenes: Sequence[str] | None = SCENES, target: str = TARGET_ORDER
    ) -> None:
        super().__init__(env)
        if scenes is not None:
            scenes = tuple(scenes)
            unknown = [s for s in scenes if s not in SCENES]
            if unknown or not scenes:
                raise ValueError(f"scenes must be a non-empty list of {SCENES}, got {scenes}")
        self.scenes = scenes
        self.picker = TargetPicker(target)
        self.target = 0
        self._scene_rng = np.random.default_rng()

    def _retarget(self, obs: Mapping) -> dict[str, np.ndarray]:
        self.target = self.picker.choose(obs)
        framed = target_observation(obs, self.target)
        self._visible = visible_object(framed)
        return framed

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start a round (a drawn scene type unless ``options`` names one) and pick a target."""
        if seed is not None:
            self._scene_rng = np.random.default_rng(seed)
        options = dict(options or {})
        if self.scenes is not None and "scene" not in options:
            options["scene"] = self.scenes[int(self._scene_rng.integers(len(self.scenes)))]
        obs, info = self.env.reset(seed=seed, options=options)
        for _ in range(MAX_REDRAWS):  # an empty round (a spilled pile) is no episode
            if info["remaining"]:
                break
            obs, info = self.env.reset(options=options)  # the env's generator goes on
        else:
            raise RuntimeError(f"{MAX_REDRAWS} rounds in a row placed no object: {options}")
        self.picker.reset()
        framed = self._retarget(obs)
        return framed, self._add_visible(info)

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """One grasp at the action's pose around the target; the next frame's target follows."""
        base_action = self.action(action)
        obs, reward, terminated, truncated, info = self.env.step(base_action)
        info.update(design=self.design, design_action=np.asarray(action, dtype=np.float32))
        info["acted_on"] = self.target
        framed = self._retarget(obs)
        return framed, reward, terminated, truncated, self._add_visible(info)

    def _add_visible(self, info: dict[str, Any]) -> dict[str, Any]:
        info = super()._add_visible(info)
        info["target"] = self.target
        return info


def make_clutter_design_env(
    design: str = "clutter-object-centric",
    observation: str = "heightmap",
    scenes: Sequence[str] | None = SCENES,
    target: str = TARGET_ORDER,
    **env_kwargs: Any,
) -> Any:
    """Build `VRGraspClutterEnv` in a clutter design (the entry point of its env id).

    Args:
        design: One of `CLUTTER_DESIGN_IDS`.
        observation: ``"heightmap"`` (the design's; `HeightmapObservation`) or ``"full"`` (the
            clutter frame with the target's mask).
        scenes: As `ClutterObjectCentricAction`'s.
        target: As `ClutterObjectCentricAction`'s.
        **env_kwargs: `VRGraspClutterEnv`'s arguments (``split``, ``num_objects``,
            ``depth_noise``, ...).

    Returns:
        The wrapped env.

    Raises:
        ValueError: An unknown design or observation.
    """
    if design not in CLUTTER_DESIGN_IDS:
        raise ValueError(f"design must be one of {tuple(CLUTTER_DESIGN_IDS)}, got {design!r}")
    if observation not in ("heightmap", "full"):
        raise ValueError(f"observation must be 'heightmap' or 'full', got {observation!r}")
    from grasp_env.envs.clutter_v0 import VRGraspClutterEnv

    env = ClutterObjectCentricAction(VRGraspClutterEnv(**env_kwargs), scenes, target)
    return HeightmapObservation(env) if observation == "heightmap" else env
