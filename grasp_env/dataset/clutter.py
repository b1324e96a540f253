"""Run one clutter work unit: packed or pile scenes, demonstrations among neighbours, renders.

This room composes the clutter scene draws (`grasp_env.envs.clutter_scenes`, with
VRGraspClutter-v0's workspace, settling and stray rules), the demonstrator, the augmentation, the
camera and `grasp_env.sim.ClutterWorld` (through its public methods; it never calls pybullet).
`clutter_unit_arrays` is a pure function of (preset, unit, master seed), like
`grasp_env.dataset.generate.run_unit`, which hands a clutter preset's units to it.

A unit draws from its own few objects of the pool (`grasp_env.dataset.units.unit_pool`:
training objects only; one wider than the workspace is left out, `info["too_wide"]`), and
gives each of them one style for the whole unit, drawn from `unit_rng` among the preset's
styles; that style's candidates on the object (`style_candidates`, object frame, from
`candidates_rng`) are computed once per unit.

Per scene attempt (randomness from `scene_rng(master_seed, unit_id, attempt)`, in this order):
the objects, drawn uniformly with replacement, and their poses, as a VRGraspClutter-v0 round
draws them (packed: up to `packed_draws` objects tried, those that fit kept; pile: dropped
into the box, which is then taken away); the scene settles, objects that left the workspace or
the table are taken away and it settles again (a scene left empty is skipped; one not at rest
within the env's `SETTLE_TIME` is kept, as the env keeps it, and flagged). Then, for every
object in placement order, a demonstration: its candidates moved to its settled pose (those
approaching from below, `MAX_APPROACH_UP`, left out), tried in the style's draw order (two
thirds of `max_demo_attempts` on the style's filtered candidates, the rest relaxed) until a
trial lifts exactly that object; then `grasps_per_demo` perturbations of it (`perturb_demo`),
each labelled by a trial in the same scene. The demonstrator's tries before it (all of them
when none lifted the object) are stored too, labelled by their own trials (``searched``): they
cost the same simulation, and they are candidates of the style all over the object, where the
perturbations stay near one grasp. Every trial starts from the settled scene
(`ClutterWorld.run_trial` restores it). Last, the views of the settled scene. Each scene
attempt gets a fresh `ClutterWorld`, so `clutter_scene` rebuilds any stored scene alone, bit
for bit, to try its grasps again.

A trial's outcome is VRGraspClutter-v0's (`grasp_env.envs.clutter_rounds.CLUTTER_OUTCOMES`):
the trial's own outcome, except that a held grasp that brought two or more objects up is
``"multiple"`` (not a success). An object "came up" when its centre of mass rose at least the
protocol's ``success_lift`` above where it rested.

Shard layout (the groups, and every array `grasp_env.dataset.reader` reads, are a single-object
shard's, `grasp_env.dataset.storage`; the rest is added)::

    /views   rgb (V,H,W,3) u8, depth (V,H,W) f32 metres along the optical axis,
             mask (V,H,W) u8 (1 on any object), segmentation (V,H,W) u8 (the object's scene
             id, 1..N, 0 on table and background), view_matrix (V,16) f32, projection_matrix
             (V,16) f32 (pybullet/OpenGL, column-major), scene (V,) i32, elevation_deg (V,) f32,
             azimuth_deg (V,) f32. Cameras aim at the workspace centre as VRGrasp-v0's aim at
             the placement point (`make_viewpoint`).
    /scenes  per scene (S rows): object_pose (S,7) f64, the frame the scene is drawn in (the
             workspace centre, the world origin, identity: there is no single object),
             placement (S,3) f64 (the workspace centre, z = 0), scene_type (S,) u8 (index into
             `CLUTTER_SCENES`), attempt (S,) i32 (`scene_rng` attempt), n_objects (S,) i32,
             spilled (S,) i32 (objects taken away for leaving the workspace or the table),
             settled (S,) bool (every object came to rest within `SETTLE_TIME`);
             per object (O rows, all scenes' objects in scene then placement order):
             obj_scene (O,) i32 (scene row), obj_id (O,) i32 (scene id, as in segmentation:
             1 + its place in the draw, so ids of taken-away objects are missing),
             obj_name (O,) S32 (object name, ASCII), obj_pose (O,7) f64 (settled object frame,
             world xyz + quat xyzw), obj_style (O,) u8 (index into
             `grasp_env.dataset.demonstrator.STYLES`), obj_has_demo (O,) bool, obj_demo_pose
             (O,7) f64 (NaN without one), obj_demo_tries (O,) i32 (trials simulated to find
             it), obj_demo_relaxed (O,) bool (found by the relaxed style)
    /grasps  pose (G,7) f64, success (G,) bool (exactly one object held through the trial,
             whichever: the env's reward), outcome (G,) u8 (index into `CLUTTER_OUTCOMES`,
             whose first four are `grasp_env.outcomes.OUTCOMES` in their order, so index 4 is
             ``"multiple"``), scene (G,) i32, demo (G,) i32 (the object row the grasp was made
             for), is_demo (G,) bool, searched (G,) bool (a demonstrator's try that was not the
             demonstration), perturb_position_m (G,) f32, perturb_angle_deg (G,) f32
             (0 for what is not a perturbation), perturb_scale (G,) u8 (the index into the
             preset's scales; 255 for the demonstration, 254 for a try), lift_m (G,) f32,
             preshape_opening_m (G,) f32, and target (G,) i32 (the scene id of the object the
             grasp was made for), lifted (G,) u16 (bit ``id - 1`` set for every object that
             came up with a held grasp; 0 for a failure), lifted_count (G,) u8 (how many:
             1 for a success, >= 2 for ``"multiple"``)

Every stored grasp is labelled by its own trial; a demonstration lifted exactly its target
(``lifted == 1 << (target - 1)``). A perturbation may succeed on a neighbour instead: `success`
says a single object was held, ``lifted`` which one. A reader of single-object data sees a
clutter unit as category and object ``"clutter"``, split ``"train"``
(`grasp_env.dataset.units.CLUTTER_OBJECT`); counts by `grasp_env.outcomes.OUTCOMES` leave the
``"multiple"`` grasps (index 4) out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_env.camera import (
    CameraConfig,
    camera_matrices,
    linearize_depth,
    make_viewpoint,
    render_projection_matrix,
)
from grasp_env.dataset.augment import perturb_demo
from grasp_env.dataset.clutter_spec import CLUTTER_SCENES
from grasp_env.dataset.demonstrator import (
    STYLES,
    NoCandidatesError,
    StyleCandidates,
    style_candidates,
)
from grasp_env.dataset.presets import DatasetPreset
from grasp_env.dataset.storage import DEMO_SCALE, SEARCH_SCALE
from grasp_env.dataset.units import WorkUnit, scene_rng, unit_pool, unit_rng
from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES
from grasp_env.envs.clutter_scenes import SceneDoesNotFit, footprint, packed_poses, pile_poses
from grasp_env.envs.clutter_v0 import (
    FELL_BELOW,
    PILE_DROP_TIME,
    SETTLE_TIME,
    WORKSPACE_HALF_SIDE,
    packed_draws,
)
from grasp_env.grasps import transform_grasps
from grasp_env.objects import ObjectAsset, get_object, load_mesh
from grasp_env.planning import depth_variants, lift_off_table
from grasp_env.sim.clutter import ClutterWorld

__all__ = [
    "DEMO_SCALE",
    "SEARCH_SCALE",
    "NAME_DTYPE",
    "ClutterScene",
    "ClutterTrial",
    "candidates_rng",
    "clutter_scene",
    "clutter_trial",
    "clutter_unit_arrays",
]

DEMO, PERTURBED, SEARCHED = "demo", "perturbed", "searched"  # what a stored grasp is
NO_NOISE = (0.0, 0.0, None)  # a grasp that is not perturbed (its scale comes from its kind)
NAME_DTYPE = "S32"  # /scenes/obj_name: fixed-length ASCII
_OUTCOME_INDEX = {name: i for i, name in enumerate(CLUTTER_OUTCOMES)}
_N_DEPTHS = 3  # depth variants per candidate (`depth_variants`' default)
FIT_MARGIN = 1e-3  # metres: an object's radius must be this much under the workspace half side
MAX_APPROACH_UP = 0.2
"""Largest upward component of a demonstration candidate's approach (unit vector, world z)."""


def candidates_rng(
    master_seed: int, unit_id: int, pool_index: int, style_index: int
) -> np.random.Generator:
    """The generator of a unit's candidates on one (object, style) (its own stream, key 2).

    It never repeats a `unit_rng`, `scene_rng` or `views_rng` stream.

    Args:
        master_seed: The dataset's master seed.
        unit_id: The unit.
        pool_index: The object's index among the unit's objects that fit the workspace
            (`grasp_env.dataset.units.unit_pool`, sorted, without the too wide).
        style_index: The style's index in `STYLES`.
    """
    seq = np.random.SeedSequence(
        [int(master_seed), int(unit_id), int(pool_index), int(style_index)], spawn_key=(2,)
    )
    return np.random.default_rng(seq)


@dataclass(frozen=True)
class ClutterTrial:
    """One trial in a clutter scene.

    Attributes:
        outcome: One of `CLUTTER_OUTCOMES`.
        lifted: Scene ids of the objects that came up with a held grasp (empty otherwise).
        lift: The trial's measured lift, metres.
        preshape_opening: The pre-grasp opening, metres.
    """

    outcome: str
    lifted: tuple[int, ...]
    lift: float
    preshape_opening: float

    @property
    def success(self) -> bool:
        """Exactly one object held (VRGraspClutter-v0's success)."""
        return self.outcome == "success"


def clutter_trial(
    world: ClutterWorld, ids: dict[int, int], position: np.ndarray, quaternion: np.ndarray
) -> ClutterTrial:
    """Run a trial from the settled scene and tell which objects it brought up.

    The same rule as a VRGraspClutter-v0 step: a held grasp with exactly one object risen by
    the protocol's ``success_lift`` is a success, with more a ``"multiple"``.

    Args:
        world: The settled clutter world.
        ids: {body id: scene id} of its objects.
        position: (3,) gripper position, world, metres.
        quaternion: (4,) xyzw.

    Returns:
        The trial.
    """
    rest = world.rest_heights()
    result = world.run_trial(position, quaternion)
    rises = world.object_coms()[:, 2] - rest
    lifted = sorted(
        ids[body]
        for body, rise in zip(world.objects, rises, strict=True)
        if rise >= world.protocol.success_lift
    )
    outcome = result.outcome
    if outcome == "success":
        outcome = "success" if len(lifted) == 1 else "multiple"
    else:
        lifted = []
    return ClutterTrial(outcome, tuple(lifted), float(result.lift), result.preshape_opening)


@dataclass
class _Grasps:
    rows: dict[str, list] = field(default_factory=dict)

    def add(self, pose, trial: ClutterTrial, scene, demo, target, kind: str, noise) -> None:
        """One labelled grasp; `kind` is DEMO, PERTURBED or SEARCHED, `noise` its perturbation."""
        position_m, angle_deg, scale = noise
        if kind != PERTURBED:
            scale = DEMO_SCALE if kind == DEMO else SEARCH_SCALE
        mask = 0
        for sid in trial.lifted:
            mask |= 1 << (sid - 1)
        values = {
            "pose": np.asarray(pose, dtype=np.float64),
            "success": trial.success,
            "outcome": _OUTCOME_INDEX[trial.outcome],
            "scene": scene,
            "demo": demo,
            "is_demo": kind == DEMO,
            "searched": kind == SEARCHED,
            "perturb_position_m": position_m,
            "perturb_angle_deg": angle_deg,
            "perturb_scale": scale,
            "lift_m": trial.lift,
            "preshape_opening_m": trial.preshape_opening,
            "target": target,
            "lifted": mask,
            "lifted_count": len(trial.lifted),
        }
        for key, value in values.items():
            self.rows.setdefault(key, []).append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        r = self.rows
        g = len(r.get("success", []))
        return {
            "pose": np.asarray(r.get("pose", []), dtype=np.float64).reshape(g, 7),
            "success": np.asarray(r.get("success", []), dtype=bool),
            "outcome": np.asarray(r.get("outcome", []), dtype=np.uint8),
            "scene": np.asarray(r.get("scene", []), dtype=np.int32),
            "demo": np.asarray(r.get("demo", []), dtype=np.int32),
            "is_demo": np.asarray(r.get("is_demo", []), dtype=bool),
            "searched": np.asarray(r.get("searched", []), dtype=bool),
            "perturb_position_m": np.asarray(r.get("perturb_position_m", []), dtype=np.float32),
            "perturb_angle_deg": np.asarray(r.get("perturb_angle_deg", []), dtype=np.float32),
            "perturb_scale": np.asarray(r.get("perturb_scale", []), dtype=np.uint8),
            "lift_m": np.asarray(r.get("lift_m", []), dtype=np.float32),
            "preshape_opening_m": np.asarray(r.get("preshape_opening_m", []), dtype=np.float32),
            "target": np.asarray(r.get("target", []), dtype=np.int32),
            "lifted": np.asarray(r.get("lifted", []), dtype=np.uint16),
            "lifted_count": np.asarray(r.get("lifted_count", []), dtype=np.uint8),
        }


class _Unit:
    """One unit's state: its world, pool, caches and what it has made so far."""

    def __init__(self, preset: DatasetPreset, unit: WorkUnit, master_seed: int) -> None:
        self.preset, self.unit, self.master_seed = preset, unit, master_seed
        self.assets: dict[str, ObjectAsset] = {}
        pool = unit_pool(preset, unit)
        rng = unit_rng(master_seed, unit.unit_id)  # each object's style in this unit
        self.styles = {n: preset.styles[int(rng.integers(len(preset.styles)))] for n in pool}
        # An object wider than the workspace would make every scene that draws it not fit.
        self.too_wide = [
            n for n in pool if self.asset(n).radius >= WORKSPACE_HALF_SIDE - FIT_MARGIN
        ]
        self.pool = [n for n in pool if n not in self.too_wide]
        self.world: ClutterWorld | None = None  # the current scene's (`build_scene`)
        self.footprints: dict[str, np.ndarray] = {}
        self.candidates: dict[tuple[str, str], StyleCandidates | None] = {}
        self.grasps = _Grasps()
        self.views: list[tuple] = []
        self.scenes: list[tuple] = []
        self.objects: list[tuple] = []
        self.names: dict[int, str] = {}  # scene id -> object name, of the current scene
        self.skipped = {"does_not_fit": 0, "empty": 0}
        self.no_demo = {"no_candidates": 0, "no_success": 0}

    # -- the scene ----------------------------------------------------------------------------
    def asset(self, name: str) -> ObjectAsset:
        if name not in self.assets:
            self.assets[name] = get_object(name)
        return self.assets[name]

    def footprint(self, name: str) -> np.ndarray:
        if name not in self.footprints:
            self.footprints[name] = footprint(load_mesh(name).vertices)
        return self.footprints[name]

    def draw_scene(self, scene_type: str, rng: np.random.Generator):
        """Names and starting poses, as VRGraspClutter-v0 draws a round's (None: no fit)."""
        count = self.preset.clutter.num_objects
        if not self.pool:
            return None
        draws = count if scene_type == "pile" else packed_draws(count)
        names = [self.pool[int(k)] for k in rng.integers(len(self.pool), size=draws)]
        try:
            if scene_type == "packed":
                footprints = [self.footprint(n) for n in names]
                poses, kept = packed_poses(footprints, WORKSPACE_HALF_SIDE, rng, count)
                return [names[k] for k in kept], poses
            assets = [self.asset(n) for n in names]
            radii, heights = [a.radius for a in assets], [a.height for a in assets]
            coms = [a.com for a in assets]
            return names, pile_poses(radii, heights, coms, WORKSPACE_HALF_SIDE, rng)
        except SceneDoesNotFit:
            return None

    def build_scene(self, scene_type: str, names: list[str], poses):
        """Load, drop, settle, take strays away: ({body: scene id}, spilled, settled) or None.

        Each scene gets a fresh world (`self.world`), so that any scene can be rebuilt alone
        (`clutter_scene`). As a VRGraspClutter-v0 reset, a scene that is not at rest within
        `SETTLE_TIME` is kept (trials start from its saved state all the same) and said so; an
        empty one is not.
        """
        self.close()
        world = self.world = ClutterWorld(self.preset.protocol, self.preset.gripper)
        urdfs = [str(self.asset(n).urdf_path) for n in names]
        bodies = world.load_objects(urdfs, poses.positions, poses.quaternions)
        if scene_type == "pile":
            world.drop_into_box(WORKSPACE_HALF_SIDE, max_time=PILE_DROP_TIME)
        settled = world.settle(max_time=SETTLE_TIME)
        ids = {body: k + 1 for k, body in enumerate(bodies)}
        coms = world.object_coms()
        strays = [
            body
            for body, com in zip(world.objects, coms, strict=True)
            if max(abs(com[0]), abs(com[1])) > WORKSPACE_HALF_SIDE or com[2] < FELL_BELOW
        ]
        if strays:
            world.remove_objects(strays)
            for body in strays:
                del ids[body]
            if not ids:
                self.skipped["empty"] += 1
                return None
            settled = world.settle(max_time=SETTLE_TIME)
        return ids, len(strays), settled

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None

    def scene(self, attempt: int) -> tuple[np.random.Generator, tuple | None]:
        """Scene attempt `attempt`: its generator and (ids, spilled, settled), or None."""
        scene_type = self.unit.style
        rng = scene_rng(self.master_seed, self.unit.unit_id, attempt)
        drawn = self.draw_scene(scene_type, rng)
        if drawn is None:
            self.skipped["does_not_fit"] += 1
            return rng, None
        names, poses = drawn
        self.names = {k + 1: name for k, name in enumerate(names)}
        return rng, self.build_scene(scene_type, names, poses)

    # -- demonstrations and labels ----------------------------------------------------------
    def style_candidates(self, name: str, style: str) -> StyleCandidates | None:
        key = (name, style)
        if key not in self.candidates:
            rng = candidates_rng(
                self.master_seed, self.unit.unit_id, self.pool.index(name), STYLES.index(style)
            )
            try:
                self.candidates[key] = style_candidates(
                    load_mesh(name),
                    style,
                    rng,
                    n_samples=self.preset.candidate_samples,
                    gripper=self.preset.gripper,
                )
            except NoCandidatesError:  # wider than the gripper everywhere
                self.candidates[key] = None
        return self.candidates[key]

    def find_demo(self, cands: StyleCandidates, pose: np.ndarray, target: int, ids, rng):
        """Try candidates, in the style's draw order, until one lifts exactly `target`.

        Candidates whose approach points up by more than `MAX_APPROACH_UP` once moved to the
        object's pose (from under a tipped object: into the table) are not drawn.

        Returns:
            (the tries before the demonstration: [(pose (7,), trial), ...], in order; the
            demonstration (pose, trial) or None; relaxed: whether the relaxed style found it,
            True when none was found).
        """
        preset = self.preset
        placed_all = transform_grasps(cands.grasps, pose[:3], pose[3:])
        allowed = placed_all.approaches[:, 2] <= MAX_APPROACH_UP
        strict_budget = 2 * preset.max_demo_attempts // 3
        phases = ((True, strict_budget), (False, preset.max_demo_attempts - strict_budget))
        draws = {s: cands.order(rng, -(-b // _N_DEPTHS), allowed, s) for s, b in phases}
        searched: list[tuple[np.ndarray, ClutterTrial]] = []
        for strict, budget in phases:
            tries = depth_variants(lift_off_table(placed_all[draws[strict]], preset.gripper))
            for i in range(min(len(tries), budget)):
                position, quaternion = tries.positions[i], tries.quaternions[i]
                trial = clutter_trial(self.world, ids, position, quaternion)
                tried = np.concatenate([position, quaternion])
                if trial.success and trial.lifted == (target,):
                    return searched, (tried, trial), not strict
                searched.append((tried, trial))
        return searched, None, True

    def label_objects(self, scene: int, ids: dict[int, int], rng: np.random.Generator) -> None:
        """Every object's demonstrator tries, demonstration and perturbations, labelled."""
        preset = self.preset
        positions, quaternions = self.world.object_poses()
        names = {body: self.names[sid] for body, sid in ids.items()}
        for k, body in enumerate(self.world.objects):
            sid = ids[body]
            style = self.styles[names[body]]
            pose = np.concatenate([positions[k], quaternions[k]])
            cands = self.style_candidates(names[body], style)
            row = len(self.objects)
            demo_pose, tries, relaxed = np.full(7, np.nan), 0, False
            if cands is None:
                self.no_demo["no_candidates"] += 1
            else:
                searched, found, relaxed = self.find_demo(cands, pose, sid, ids, rng)
                tries = len(searched) + (found is not None)
                for tried, trial in searched:  # the demonstrator's tries, labelled all the same
                    self.grasps.add(tried, trial, scene, row, sid, SEARCHED, NO_NOISE)
                if found is None:
                    self.no_demo["no_success"] += 1
                else:
                    demo_pose, trial = found
                    self.grasps.add(demo_pose, trial, scene, row, sid, DEMO, NO_NOISE)
                    noisy = perturb_demo(
                        demo_pose, rng, preset.perturbation_scales, preset.grasps_per_demo
                    )
                    for i, p in enumerate(noisy.poses):
                        labelled = clutter_trial(self.world, ids, p[:3], p[3:])
                        noise = (noisy.position_m[i], noisy.angle_deg[i], noisy.scale[i])
                        self.grasps.add(p, labelled, scene, row, sid, PERTURBED, noise)
            self.objects.append(
                (scene, sid, names[body], pose, STYLES.index(style), demo_pose, tries, relaxed)
            )

    # -- views ------------------------------------------------------------------------------
    def render_views(self, scene: int, ids: dict[int, int], rng: np.random.Generator) -> None:
        """Views at every elevation, `views_per_elevation` stratified azimuths each."""
        preset = self.preset
        self.world.restore()  # the settled scene, gripper parked out of view
        vpe = preset.views_per_elevation
        origin = np.zeros(3)
        for elevation in preset.elevations_deg:
            offset = rng.uniform(0.0, 360.0 / vpe)
            for k in range(vpe):
                azimuth = (offset + k * 360.0 / vpe) % 360.0
                camera, aim = preset.camera, origin
                if preset.camera_ranges is not None:
                    camera, _, _, shift = preset.camera_ranges.draw(rng, preset.camera)
                    aim = origin + np.array([shift[0], shift[1], 0.0])
                self.views.append((scene, *self.render_view(camera, aim, ids, elevation, azimuth)))

    def render_view(self, camera: CameraConfig, aim, ids, elevation: float, azimuth: float):
        viewpoint = make_viewpoint(aim, camera, elevation, azimuth)
        view, proj = camera_matrices(viewpoint, camera)
        render_proj = render_projection_matrix(proj, camera.width, camera.height, camera.renderer)
        rgb, zbuffer, seg = self.world.render(
            view, render_proj, camera.width, camera.height, camera.renderer
        )
        depth = linearize_depth(zbuffer, camera.near, camera.far)
        table = np.zeros(int(max(seg.max(), 0)) + 2, dtype=np.uint8)
        for body, sid in ids.items():
            if body < table.size - 1:
                table[body] = sid
        segmentation = table[np.clip(seg, -1, table.size - 2)]  # -1 (background): the last 0
        mask = (segmentation > 0).astype(np.uint8)
        return rgb, depth, mask, segmentation, view, proj, elevation, azimuth

    # -- the unit ---------------------------------------------------------------------------
    def run(self) -> int:
        """Make the unit's scenes; returns the scene attempts used."""
        spec = self.preset.clutter
        scene_type = self.unit.style
        attempt = 0
        while (
            len(self.scenes) < spec.scenes_per_unit
            and attempt < spec.scenes_per_unit * self.preset.max_scenes_per_demo
        ):
            rng, built = self.scene(attempt)
            attempt += 1
            if built is None:
                continue
            ids, spilled, settled = built
            scene = len(self.scenes)
            self.label_objects(scene, ids, rng)
            self.render_views(scene, ids, rng)
            row = (CLUTTER_SCENES.index(scene_type), attempt - 1, len(ids), spilled, settled)
            self.scenes.append(row)
        return attempt


def clutter_unit_arrays(
    preset: DatasetPreset, unit: WorkUnit, master_seed: int
) -> tuple[dict[str, dict[str, np.ndarray]], dict]:
    """Generate one clutter unit's scenes, grasps and views.

    Args:
        preset: A clutter preset (`DatasetPreset.clutter` set).
        unit: One of its units (`grasp_env.dataset.units.plan_units`).
        master_seed: The dataset's master seed.

    Returns:
        ({"views": ..., "scenes": ..., "grasps": ...} arrays (module doc), info): deterministic
        in the arguments. The info counts the scene attempts, the skipped attempts by reason
        and the objects left without a demonstration by reason.

    Raises:
        ValueError: A preset without clutter settings.
    """
    if preset.clutter is None:
        raise ValueError(f"preset {preset.name!r} is not a clutter preset (its clutter is None)")
    work = _Unit(preset, unit, master_seed)
    try:
        attempts = work.run()
    finally:
        work.close()
    info = {
        "scene_attempts": attempts,
        "skipped": work.skipped,
        "no_demo": work.no_demo,
        "too_wide": work.too_wide,
    }
    groups = {
        "views": _view_arrays(work.views, preset.camera),
        "scenes": _scene_arrays(work.scenes, work.objects),
        "grasps": work.grasps.arrays(),
    }
    return groups, info


@dataclass
class ClutterScene:
    """One scene of a clutter unit, rebuilt and settled, to run trials on (`clutter_scene`).

    Attributes:
        world: The settled world (close it, or use the scene as a context manager).
        ids: {body id: scene id} of the objects in it.
        names: {scene id: object name}.
        settled: Whether every object came to rest.
    """

    world: ClutterWorld
    ids: dict[int, int]
    names: dict[int, str]
    settled: bool

    def trial(self, pose: np.ndarray) -> ClutterTrial:
        """A trial of a (7,) pose (world xyz + quaternion xyzw) from the settled scene."""
        pose = np.asarray(pose, dtype=np.float64)
        return clutter_trial(self.world, self.ids, pose[:3], pose[3:])

    def close(self) -> None:
        """Release the world."""
        self.world.close()

    def __enter__(self) -> ClutterScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def clutter_scene(
    preset: DatasetPreset, unit: WorkUnit, master_seed: int, attempt: int
) -> ClutterScene | None:
    """Rebuild one scene attempt of a clutter unit exactly as `clutter_unit_arrays` built it.

    A shard's ``/scenes/attempt`` names the attempt of each scene; every stored grasp of it
    can then be tried again (`ClutterScene.trial`), e.g. to check its label.

    Args:
        preset: The clutter preset.
        unit: The unit.
        master_seed: The dataset's master seed.
        attempt: The scene attempt (0, 1, ...).

    Returns:
        The settled scene, or None for an attempt the unit skipped.
    """
    if preset.clutter is None:
        raise ValueError(f"preset {preset.name!r} is not a clutter preset (its clutter is None)")
    work = _Unit(preset, unit, master_seed)
    try:
        _, built = work.scene(int(attempt))
    except BaseException:
        work.close()
        raise
    if built is None:
        work.close()
        return None
    ids, _, settled = built
    return ClutterScene(work.world, ids, {sid: work.names[sid] for sid in ids.values()}, settled)


def _view_arrays(views: list, camera: CameraConfig) -> dict[str, np.ndarray]:
    h, w = camera.height, camera.width
    n = len(views)
    cols = list(zip(*views, strict=True)) if n else [[]] * 9

    def stack(i, shape, dtype):
        return np.asarray(cols[i], dtype=dtype).reshape(n, *shape)

    return {
        "rgb": stack(1, (h, w, 3), np.uint8),
        "depth": stack(2, (h, w), np.float32),
        "mask": stack(3, (h, w), np.uint8),
        "segmentation": stack(4, (h, w), np.uint8),
        "view_matrix": stack(5, (16,), np.float32),
        "projection_matrix": stack(6, (16,), np.float32),
        "scene": stack(0, (), np.int32),
        "elevation_deg": stack(7, (), np.float32),
        "azimuth_deg": stack(8, (), np.float32),
    }


def _scene_arrays(scenes: list, objects: list) -> dict[str, np.ndarray]:
    s, o = len(scenes), len(objects)
    sc = list(zip(*scenes, strict=True)) if s else [[]] * 5
    ob = list(zip(*objects, strict=True)) if o else [[]] * 8
    too_long = [n for n in ob[2] if len(n.encode("ascii")) > int(NAME_DTYPE[1:])]
    if too_long:
        raise ValueError(f"object names longer than {NAME_DTYPE[1:]} characters: {too_long}")
    frame = np.zeros((s, 7))
    frame[:, 6] = 1.0
    return {
        "object_pose": frame,
        "placement": np.zeros((s, 3)),
        "scene_type": np.asarray(sc[0], dtype=np.uint8).reshape(s),
        "attempt": np.asarray(sc[1], dtype=np.int32).reshape(s),
        "n_objects": np.asarray(sc[2], dtype=np.int32).reshape(s),
        "spilled": np.asarray(sc[3], dtype=np.int32).reshape(s),
        "settled": np.asarray(sc[4], dtype=bool).reshape(s),
        "obj_scene": np.asarray(ob[0], dtype=np.int32).reshape(o),
        "obj_id": np.asarray(ob[1], dtype=np.int32).reshape(o),
        "obj_name": np.asarray([n.encode("ascii") for n in ob[2]], dtype=NAME_DTYPE).reshape(o),
        "obj_pose": np.asarray(ob[3], dtype=np.float64).reshape(o, 7),
        "obj_style": np.asarray(ob[4], dtype=np.uint8).reshape(o),
        "obj_has_demo": np.isfinite(np.asarray(ob[5], dtype=np.float64).reshape(o, 7)[:, 0]),
        "obj_demo_pose": np.asarray(ob[5], dtype=np.float64).reshape(o, 7),
        "obj_demo_tries": np.asarray(ob[6], dtype=np.int32).reshape(o),
        "obj_demo_relaxed": np.asarray(ob[7], dtype=bool).reshape(o),
    }
