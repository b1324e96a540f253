"""Run one work unit: scenes, demonstrations, labelled perturbations, renders -> arrays.

This room composes the demonstrator, the augmentation, the camera and the simulated `World`
(through its public methods; it never calls pybullet). `run_unit` is a pure function of
(preset, unit, master seed): it builds a fresh `World` with the preset's gripper and renders
with the preset's camera (`DatasetPreset.gripper`, `DatasetPreset.camera`), so its output does
not depend on what the process did before. The backends that run many units live in
`grasp_env.dataset.runner`.

Per scene attempt (randomness from `scene_rng(master_seed, unit_id, attempt)`, in this order):
placement exactly like VRGrasp-v0 (yaw uniform in [0, 2 pi), jitter uniform in
+-`placement_jitter` on x and y), load + settle (a scene whose object does not come to rest is
skipped), the style's candidates drawn in score order and simulated until one succeeds (the
demonstration; none within `max_demo_attempts`: the scene is skipped), the perturbed grasps
labelled by trials, then the views. An object the style finds no antipodal candidate on (wider
than the gripper everywhere: some of the diverse families' large objects) gives an empty unit
whose info says ``"no_candidates"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from grasp_env.camera import (
    CameraConfig,
    camera_matrices,
    linearize_depth,
    make_viewpoint,
    render_projection_matrix,
    segmentation_mask,
)
from grasp_env.dataset.augment import perturb_demo
from grasp_env.dataset.demonstrator import NoCandidatesError, StyleCandidates, style_candidates
from grasp_env.dataset.presets import DatasetPreset
from grasp_env.dataset.storage import DEMO_SCALE
from grasp_env.dataset.units import WorkUnit, scene_rng, unit_rng, views_rng
from grasp_env.grasps import transform_grasps
from grasp_env.objects import get_object, load_mesh
from grasp_env.outcomes import OUTCOMES
from grasp_env.planning import depth_variants, lift_off_table
from grasp_env.sim import World

__all__ = ["run_unit", "reshoot_unit", "UnitData", "NO_SCALE"]

NO_SCALE = DEMO_SCALE  # perturb_scale of the demonstration grasp itself
_OUTCOME_INDEX = {name: i for i, name in enumerate(OUTCOMES)}


@dataclass
class _Grasps:
    pose: list = field(default_factory=list)
    success: list = field(default_factory=list)
    outcome: list = field(default_factory=list)
    scene: list = field(default_factory=list)
    is_demo: list = field(default_factory=list)
    perturb_position_m: list = field(default_factory=list)
    perturb_angle_deg: list = field(default_factory=list)
    perturb_scale: list = field(default_factory=list)
    lift_m: list = field(default_factory=list)
    preshape_opening_m: list = field(default_factory=list)

    def add(self, pose, result, scene, is_demo, position_m, angle_deg, scale) -> None:
        self.pose.append(np.asarray(pose, dtype=np.float64))
        self.success.append(result.success)
        self.outcome.append(_OUTCOME_INDEX[result.outcome])
        self.scene.append(scene)
        self.is_demo.append(is_demo)
        self.perturb_position_m.append(position_m)
        self.perturb_angle_deg.append(angle_deg)
        self.perturb_scale.append(scale)
        self.lift_m.append(result.lift)
        self.preshape_opening_m.append(result.preshape_opening)

    def extend(self, other: _Grasps) -> None:
        for key in self.__dataclass_fields__:
            getattr(self, key).extend(getattr(other, key))

    def arrays(self) -> dict[str, np.ndarray]:
        scene = np.asarray(self.scene, dtype=np.int32)
        return {
            "pose": np.asarray(self.pose, dtype=np.float64).reshape(-1, 7),
            "success": np.asarray(self.success, dtype=bool),
            "outcome": np.asarray(self.outcome, dtype=np.uint8),
            "scene": scene,
            "demo": scene.copy(),  # one demonstration per scene
            "is_demo": np.asarray(self.is_demo, dtype=bool),
            "perturb_position_m": np.asarray(self.perturb_position_m, dtype=np.float32),
            "perturb_angle_deg": np.asarray(self.perturb_angle_deg, dtype=np.float32),
            "perturb_scale": np.asarray(self.perturb_scale, dtype=np.uint8),
            "lift_m": np.asarray(self.lift_m, dtype=np.float32),
            "preshape_opening_m": np.asarray(self.preshape_opening_m, dtype=np.float32),
        }


@dataclass(frozen=True)
class UnitData:
    """Everything one unit produced.

    Attributes:
        views: Arrays of the ``/views`` group (see `grasp_env.dataset.storage`).
        scenes: Arrays of the ``/scenes`` group.
        grasps: Arrays of the ``/grasps`` group.
        info: Bookkeeping (scene attempts, skipped scenes by reason, demo fallback flag).
    """

    views: dict[str, np.ndarray]
    scenes: dict[str, np.ndarray]
    grasps: dict[str, np.ndarray]
    info: dict


def _find_demo(world: World, cands: StyleCandidates, rng, state, preset, memory: dict):
    """The first candidate, in the style's draw order, whose trial succeeds.

    Two thirds of `max_demo_attempts` go to the style's filtered candidates, the rest to the
    relaxed style (all candidates, by the style's score); after two scenes in a row without a
    strict success the unit tries the relaxed style only. Candidates whose every depth variant
    collided are remembered in `memory["bad"]` and not drawn again in this unit.

    Returns:
        (pose (7,) or None, trials simulated, the successful `TrialResult` or None, relaxed).
    """
    n_depths = 3
    strict_budget = 0 if memory["strict_failures"] >= 2 else 2 * preset.max_demo_attempts // 3
    phases = ((True, strict_budget), (False, preset.max_demo_attempts - strict_budget))
    draws = {
        strict: cands.order(rng, math.ceil(budget / n_depths), ~memory["bad"], strict)
        for strict, budget in phases
    }
    trials = 0
    for strict, budget in phases:
        index = draws[strict]
        if not strict:
            index = index[~memory["bad"][index]]
        chosen = cands.grasps[index]
        placed = transform_grasps(chosen, np.asarray(state.position), np.asarray(state.quaternion))
        tries = depth_variants(lift_off_table(placed, preset.gripper))
        collided = np.zeros(len(index), dtype=int)
        for i in range(min(len(tries), budget)):
            result = world.run_trial(tries.positions[i], tries.quaternions[i])
            trials += 1
            if result.success:
                pose = np.concatenate([tries.positions[i], tries.quaternions[i]])
                memory["strict_failures"] = 0 if strict else memory["strict_failures"]
                return pose, trials, result, not strict
            collided[i // n_depths] += result.outcome == "collision"
        memory["bad"][index[collided == n_depths]] = True
        if strict and budget:
            memory["strict_failures"] += 1
    return None, trials, None, True


def _label_train(world, demo_pose, demo_result, rng, preset, scene) -> _Grasps:
    out = _Grasps()
    out.add(demo_pose, demo_result, scene, True, 0.0, 0.0, NO_SCALE)
    noisy = perturb_demo(demo_pose, rng, preset.perturbation_scales, preset.grasps_per_demo)
    for i, pose in enumerate(noisy.poses):
        result = world.run_trial(pose[:3], pose[3:])
        out.add(pose, result, scene, False, noisy.position_m[i], noisy.angle_deg[i], noisy.scale[i])
    return out


def _label_test(world, demo_pose, demo_result, rng, preset, scene) -> _Grasps | None:
    """Exactly `test_grasps_per_demo` grasps, `test_successes_per_demo` of them successes.

    Perturbations are drawn across the scales until both quotas fill; the first of each class
    in draw order are kept, in draw order. None if `test_max_draws` runs out first.
    """
    need = {
        True: preset.test_successes_per_demo,
        False: preset.test_grasps_per_demo - preset.test_successes_per_demo,
    }
    kept: list[tuple] = []
    n_scales = len(preset.perturbation_scales)
    drawn = 0
    while drawn < preset.test_max_draws and (need[True] or need[False]):
        batch = min(n_scales * 4, preset.test_max_draws - drawn)
        noisy = perturb_demo(demo_pose, rng, preset.perturbation_scales, batch, start=drawn)
        drawn += batch
        for i, pose in enumerate(noisy.poses):
            result = world.run_trial(pose[:3], pose[3:])
            if need[result.success] > 0:
                need[result.success] -= 1
                kept.append((pose, result, noisy.position_m[i], noisy.angle_deg[i], noisy.scale[i]))
            if not (need[True] or need[False]):
                break
    if need[True] or need[False]:
        return None
    out = _Grasps()
    for pose, result, position_m, angle_deg, scale in kept:
        out.add(pose, result, scene, False, position_m, angle_deg, scale)
    return out


def _render_view(world: World, camera: CameraConfig, aim: np.ndarray, elevation, azimuth):
    """One view of the world as it stands: (rgb, depth, mask, view, proj, elevation, azimuth)."""
    viewpoint = make_viewpoint(aim, camera, elevation, azimuth)
    view, proj = camera_matrices(viewpoint, camera)
    render_proj = render_projection_matrix(proj, camera.width, camera.height, camera.renderer)
    rgb, zbuffer, seg = world.render(
        view, render_proj, camera.width, camera.height, camera.renderer
    )
    depth = linearize_depth(zbuffer, camera.near, camera.far)
    mask = segmentation_mask(seg, world.object_id)[..., 0]
    return rgb, depth, mask, view, proj, elevation, azimuth


def _view_camera(rng, preset, camera: CameraConfig, placement: np.ndarray):
    """The camera and aim point of one view: the preset's, or drawn from its camera ranges."""
    if preset.camera_ranges is None:
        return camera, placement
    camera, _, _, shift = preset.camera_ranges.draw(rng, preset.camera)
    return camera, placement + np.array([shift[0], shift[1], 0.0])


def _render_views(world: World, placement: np.ndarray, rng, preset, camera: CameraConfig):
    """Views at every elevation, `views_per_elevation` stratified random azimuths each.

    With `DatasetPreset.camera_ranges` each view draws its own distance, field of view, aim
    height and aim offset (after the azimuth offset of its elevation, so a preset without
    ranges draws exactly what it drew before ranges existed).
    """
    world.restore()  # the settled scene, gripper parked out of view
    vpe = preset.views_per_elevation
    rows = []
    for elevation in preset.elevations_deg:
        offset = rng.uniform(0.0, 360.0 / vpe)
        for k in range(vpe):
            azimuth = (offset + k * 360.0 / vpe) % 360.0
            view_camera, aim = _view_camera(rng, preset, camera, placement)
            rows.append(_render_view(world, view_camera, aim, elevation, azimuth))
    return rows


def run_unit(preset: DatasetPreset, unit: WorkUnit, master_seed: int) -> UnitData:
    """Generate one unit's scenes, grasps and views.

    Args:
        preset: The dataset preset.
        unit: The work unit.
        master_seed: The dataset's master seed.

    Returns:
        The unit's arrays (deterministic in the arguments).
    """
    if preset.clutter is not None:  # packed and pile scenes: their own room
        from grasp_env.dataset.clutter import clutter_unit_arrays

        groups, info = clutter_unit_arrays(preset, unit, master_seed)
        return UnitData(groups["views"], groups["scenes"], groups["grasps"], info)
    camera = preset.camera
    asset = get_object(unit.object)
    target = preset.test_demos_per_unit if unit.is_test else preset.demos_per_unit
    try:
        cands = style_candidates(
            load_mesh(unit.object),
            unit.style,
            unit_rng(master_seed, unit.unit_id),
            n_samples=preset.candidate_samples,
            gripper=preset.gripper,
        )
    except NoCandidatesError:  # wider than the gripper everywhere: an empty unit, said so
        info = {"scene_attempts": 0, "skipped": {"no_candidates": target}, "style_fallback": False}
        return UnitData(_view_arrays([], camera), _scene_arrays([]), _Grasps().arrays(), info)
    grasps, views, scenes = _Grasps(), [], []
    skipped = {"not_settled": 0, "no_demo": 0, "unbalanced": 0}
    world = World(preset.protocol, preset.gripper)
    memory = {"bad": np.zeros(len(cands), dtype=bool), "strict_failures": 0}
    attempt = 0
    try:
        while len(scenes) < target and attempt < target * preset.max_scenes_per_demo:
            rng = scene_rng(master_seed, unit.unit_id, attempt)
            attempt += 1
            yaw = float(rng.uniform(0.0, 2.0 * math.pi))
            jitter = rng.uniform(-preset.placement_jitter, preset.placement_jitter, size=2)
            placement = np.array([jitter[0], jitter[1], 0.0])
            quat = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
            world.load_object(str(asset.urdf_path), tuple(placement), quat)
            if not world.settle():
                skipped["not_settled"] += 1
                continue
            state = world.object_state()
            demo_pose, tries, demo_result, relaxed = _find_demo(
                world, cands, rng, state, preset, memory
            )
            if demo_pose is None:
                skipped["no_demo"] += 1
                continue
            scene = len(scenes)
            label = _label_test if unit.is_test else _label_train
            labelled = label(world, demo_pose, demo_result, rng, preset, scene)
            if labelled is None:
                skipped["unbalanced"] += 1
                continue
            grasps.extend(labelled)
            for row in _render_views(world, placement, rng, preset, camera):
                views.append((scene, *row))
            scenes.append(
                (
                    np.concatenate([state.position, state.quaternion]),
                    placement,
                    math.degrees(yaw),
                    demo_pose,
                    attempt - 1,
                    tries,
                    relaxed,
                )
            )
    finally:
        world.close()
    info = {"scene_attempts": attempt, "skipped": skipped, "style_fallback": cands.fallback}
    return UnitData(_view_arrays(views, camera), _scene_arrays(scenes), grasps.arrays(), info)


def reshoot_unit(preset: DatasetPreset, unit: WorkUnit, source: dict, views_seed: int) -> UnitData:
    """Render a finished unit's scenes anew under the preset's camera, keeping every label.

    No physics runs: each scene's object is placed at its recorded settled pose (the gripper
    parked, as when the source rendered it) and every source view is rendered again at its
    own elevation and azimuth, with a camera drawn from ``preset.camera_ranges`` (as
    `run_unit` draws one) or, without ranges, the preset's camera. The grasps and scenes are
    the source's, unchanged; the views' randomness comes from `views_rng`.

    Args:
        preset: The source's preset with the new camera ranges.
        unit: The work unit.
        source: The source shard (`grasp_env.dataset.storage.load_shard`).
        views_seed: Seed of the new views.

    Returns:
        The unit's arrays (deterministic in the arguments).

    Raises:
        ValueError: For a clutter preset (its scenes are not reshot yet).
    """
    if preset.clutter is not None:
        raise ValueError("a clutter dataset cannot be reshot (reshoot_unit renders one object)")
    scenes, old = source["scenes"], source["views"]
    info = {**source["attrs"].get("info", {}), "reshot_from": source["attrs"]["content_digest"]}
    rows = []
    if len(old["scene"]):
        urdf = str(get_object(unit.object).urdf_path)
        world = World(preset.protocol, preset.gripper)
        try:
            world.gripper.park()
            for s in range(len(scenes["object_pose"])):
                pose, placement = scenes["object_pose"][s], scenes["placement"][s]
                world.load_object(urdf, tuple(pose[:3]), tuple(pose[3:]))
                rng = views_rng(views_seed, unit.unit_id, s)
                for v in np.flatnonzero(old["scene"] == s):
                    camera, aim = _view_camera(rng, preset, preset.camera, placement)
                    row = _render_view(
                        world,
                        camera,
                        aim,
                        float(old["elevation_deg"][v]),
                        float(old["azimuth_deg"][v]),
                    )
                    rows.append((s, *row))
        finally:
            world.close()
    return UnitData(_view_arrays(rows, preset.camera), scenes, source["grasps"], info)


def _view_arrays(views: list, camera: CameraConfig) -> dict[str, np.ndarray]:
    h, w = camera.height, camera.width
    if not views:
        return {
            "rgb": np.zeros((0, h, w, 3), np.uint8),
            "depth": np.zeros((0, h, w), np.float32),
            "mask": np.zeros((0, h, w), np.uint8),
            "view_matrix": np.zeros((0, 16), np.float32),
            "projection_matrix": np.zeros((0, 16), np.float32),
            "scene": np.zeros(0, np.int32),
            "elevation_deg": np.zeros(0, np.float32),
            "azimuth_deg": np.zeros(0, np.float32),
        }
    cols = list(zip(*views, strict=True))
    return {
        "rgb": np.stack(cols[1]).astype(np.uint8),
        "depth": np.stack(cols[2]).astype(np.float32),
        "mask": np.stack(cols[3]).astype(np.uint8),
        "view_matrix": np.stack(cols[4]).astype(np.float32),
        "projection_matrix": np.stack(cols[5]).astype(np.float32),
        "scene": np.asarray(cols[0], dtype=np.int32),
        "elevation_deg": np.asarray(cols[6], dtype=np.float32),
        "azimuth_deg": np.asarray(cols[7], dtype=np.float32),
    }


def _scene_arrays(scenes: list) -> dict[str, np.ndarray]:
    n = len(scenes)
    cols = list(zip(*scenes, strict=True)) if n else [[]] * 7
    return {
        "object_pose": np.asarray(cols[0], dtype=np.float64).reshape(n, 7),
        "placement": np.asarray(cols[1], dtype=np.float64).reshape(n, 3),
        "yaw_deg": np.asarray(cols[2], dtype=np.float64).reshape(n),
        "demo_pose": np.asarray(cols[3], dtype=np.float64).reshape(n, 7),
        "attempt": np.asarray(cols[4], dtype=np.int32).reshape(n),
        "demo_tries": np.asarray(cols[5], dtype=np.int32).reshape(n),
        "demo_relaxed": np.asarray(cols[6], dtype=bool).reshape(n),
    }
