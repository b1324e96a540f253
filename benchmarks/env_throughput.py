"""Throughput of VRGrasp-v0 on one core, side by side with pybullet's KukaDiverseObjectEnv.

Run::

    python benchmarks/env_throughput.py                      # ~3 minutes on one core
    python benchmarks/env_throughput.py --out docs/benchmarks/env_throughput.json
    python benchmarks/env_throughput.py --quick              # smoke test, under a minute

What it measures, all in one process pinned to one CPU core (`OMP_NUM_THREADS=1`):

* **VRGrasp episodes/s (the headline).** An episode is `env.reset(seed=k, options={"object":
  name})` (load the object, place it with a random yaw and jitter, settle it, render one
  128x128 RGBD observation) plus one `env.step(action)` whose action is a grasp known to
  succeed on that object, so the trial runs the full close-lift-shake-hold sequence rather than
  exiting early. Known-good grasps are found first (not timed): antipodal grasps computed from
  the object's mesh are tried with `env.unwrapped.grasp` until a few succeed. Each timed episode
  maps one of them from the object frame to the world with the new object pose. The objects
  are the first test object of each category. The fraction of timed episodes whose grasp still
  succeeded is reported.
* **KukaDiverseObjectEnv episodes/s** (pybullet's own grasping env, loaded through
  `benchmarks/_kuka_shim.py` because it imports the old `gym`): reset plus random actions
  until its grasp attempt ends the episode. VRGrasp and Kuka run in alternating rounds, so a
  change in load on the machine hits both. The ratio is printed against the goal of 25x.
* **The peer figure, both ways** (`peer`): Kuka at its defaults (five objects dropped into the
  tray at every reset) and with `numObjects=1` (one object per scene, as VRGrasp-v0 has), in
  the same rounds, alternating with VRGrasp. Like for like: *mixed outcomes* compares VRGrasp
  episodes with uniformly random actions (most end early, in collision or empty) with Kuka
  episodes with random actions; *successful only* compares VRGrasp episodes with known-good
  grasps (the full close-lift-shake-hold trial) with the Kuka episodes whose grasp held.
  Each figure is 1 / the median episode time over all rounds (robust to a burst of load on
  a shared machine), and each ratio is the ratio of those medians. With random actions only
  about one Kuka episode in ten succeeds, so its successful-only median rests on few episodes:
  their number is reported.
* **Memory per episode** (`memory`): resident memory growth per reset/step cycle after a
  warm-up of two passes over all 101 objects, measured over further passes with random
  actions (issue 8: it was ~50 kB; the world now rebuilds its scene before pybullet's unfreed
  per-body memory passes 4 MiB).
* **Pieces**: trials/s of `grasp()` on a settled scene, resets/s, milliseconds per 128x128
  observation, and where an episode's time goes (physics steps, rendering, everything else:
  Python, loading the URDF, saving/restoring state, contact queries), measured by timing
  wrappers around `World._step`, `World.render`, `World.load_object` in a separate pass.
* **Physics floor**: the physics steps a full successful FAST trial takes (the trial's
  `steps`) times the measured cost of one `stepSimulation` inside trials
  (`physics_floor_ms`), and, more conservatively, times the cost of one bare step with the
  gripper holding the lifted object (`held_step_floor_ms`): no trial can be faster than that
  without changing the protocol.

Output: one JSON object on stdout, then a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _kuka_shim  # noqa: E402

GOAL_RATIO = 25.0


# -- helpers --------------------------------------------------------------------------------
def pin_to_one_core(cpu: int | None) -> int | None:
    """Pin this process to one CPU (the first allowed one unless `cpu` is given)."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    chosen = allowed[0] if cpu is None else int(cpu)
    os.sched_setaffinity(0, {chosen})
    return chosen


def machine_info(cpu: int | None) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    def _version(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "unknown"

    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_model": model,
        "cpu_count": os.cpu_count(),
        "pinned_cpu": cpu,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "pybullet": _version("pybullet"),
        "numpy": np.__version__,
        "gymnasium": _version("gymnasium"),
        "vrgrasp": _version("vrgrasp"),
    }


def mean(values) -> float:
    values = list(values)
    return float(np.mean(values)) if values else float("nan")


def progress_bar(total: int, desc: str, enabled: bool):
    """A tqdm bar on stderr (or a no-op)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        enabled = False
    if not enabled:
        return None
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, disable=None)


class StepMeter:
    """Counts and times the calls of one function put in place of an attribute."""

    def __init__(self, owner, name: str) -> None:
        self.owner, self.name = owner, name
        self.original = getattr(owner, name)
        self.had_instance_attr = name in vars(owner)
        self.calls = 0
        self.seconds = 0.0

    def __enter__(self) -> StepMeter:
        original, clock = self.original, time.perf_counter

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds += clock() - t0
                self.calls += 1

        setattr(self.owner, self.name, timed)
        return self

    def __exit__(self, *exc) -> None:
        if self.had_instance_attr:
            setattr(self.owner, self.name, self.original)
        else:
            delattr(self.owner, self.name)


# -- VRGrasp ---------------------------------------------------------------------------------
def benchmark_objects() -> dict[str, list[str]]:
    """Per category, the objects to try in order: the test objects, then the train objects."""
    import grasp_env

    return {
        c: grasp_env.list_objects(split="test", category=c)
        + grasp_env.list_objects(split="train", category=c)
        for c in grasp_env.CATEGORIES
    }


def world_grasp(u, grasp, index: int = 0):
    """Map grasp `index` of an object-frame set to the world with the current object pose.

    Returns the action, the pose `step` decodes from it, and the world-frame grasp.
    """
    from grasp_env.grasps import transform_grasps

    pos, quat = u.object_pose()
    world = transform_grasps(grasp[index : index + 1], pos, quat)
    action = np.asarray(u.pose_to_action(world.positions[0], world.quaternions[0]), np.float32)
    position, quaternion = u.action_to_pose(action)
    return action, np.asarray(position), np.asarray(quaternion), world


def find_good_grasps(env, by_category, seed: int, want: int, max_tries: int, bar) -> dict:
    """Per category, one object and object-frame grasps that succeeded as full trials.

    Warm-up, not timed. Candidates are antipodal grasps from the object's mesh, pulled back
    0-3 cm along the approach so the fingertips, not the palm, reach the contacts. An object
    on which none of `max_tries` candidates succeeds is skipped for the next of its category
    (up to four per category); a category with none is left out, and reported.
    """
    from grasp_env import load_mesh
    from grasp_env.grasps import antipodal_pairs, grasps_from_pairs

    u = env.unwrapped
    good: dict = {}
    skipped: dict = {}
    for i, (category, names) in enumerate(by_category.items()):
        for name in names[:4]:
            rng = np.random.default_rng(seed + 7919 * i)
            env.reset(seed=seed + 100_000 + i, options={"object": name})
            mesh = load_mesh(name)
            pairs = antipodal_pairs(mesh, rng, n_samples=3000, max_width=0.095)
            candidates = grasps_from_pairs(
                pairs, rng, approaches_per_pair=4, max_tilt_deg=90.0, depth_offset=(-0.03, 0.0)
            )
            found, steps, tried = [], [], 0
            for k in range(min(len(candidates), max_tries)):
                tried += 1
                action, position, quaternion, world = world_grasp(u, candidates, k)
                if np.linalg.norm(position - world.positions[0]) > 1e-3:
                    continue  # outside the action space's workspace
                result = u.grasp(position, quaternion)
                if result["success"]:
                    found.append(k)
                    steps.append(result["steps"])
                    if len(found) >= want:
                        break
            if found:
                good[name] = {
                    "category": category,
                    "grasps": candidates[np.asarray(found)],
                    "tries": tried,
                    "steps": steps,
                }
                break
            skipped[name] = tried
        if bar is not None:
            bar.update(1)
    return good, skipped


def run_vrgrasp_episodes(env, good, names, start: int, n: int, seed: int) -> dict:
    """Time n episodes (reset + one full successful-grasp step), cycling over the objects."""
    from grasp_env.grasps import transform_grasps

    u = env.unwrapped
    reset_s = step_s = 0.0
    successes = steps = 0
    episode_seconds: list[float] = []
    episode_success: list[bool] = []
    t_start = time.perf_counter()
    for k in range(start, start + n):
        name = names[k % len(names)]
        grasps = good[name]["grasps"]
        t0 = time.perf_counter()
        env.reset(seed=seed + k, options={"object": name})
        t1 = time.perf_counter()
        pos, quat = u.object_pose()
        j = (k // len(names)) % len(grasps)
        world = transform_grasps(grasps[j : j + 1], pos, quat)
        action = u.pose_to_action(world.positions[0], world.quaternions[0])
        _, reward, _, _, info = env.step(action)
        t2 = time.perf_counter()
        reset_s += t1 - t0
        step_s += t2 - t1
        successes += int(reward > 0)
        steps += int(info["steps"])
        episode_seconds.append(t2 - t0)
        episode_success.append(bool(reward > 0))
    seconds = time.perf_counter() - t_start
    return {
        "episodes": n,
        "seconds": seconds,
        "reset_seconds": reset_s,
        "step_seconds": step_s,
        "successes": successes,
        "trial_steps": steps,
        "episode_seconds": episode_seconds,
        "episode_success": episode_success,
    }


PERTURB_POSITION_M = 0.02
PERTURB_ANGLE_DEG = 20.0


def _episodes(episode_seconds: list[float], outcomes: list[str]) -> dict:
    """The record of a run of timed episodes."""
    return {
        "episode_seconds": episode_seconds,
        "episode_success": [o == "success" for o in outcomes],
        "outcomes": outcomes,
    }


def run_vrgrasp_perturbed(env, good, names, start: int, n: int, seed: int) -> dict:
    """Time n episodes whose grasp is a known-good one perturbed (a dataset-like outcome mix).

    The perturbation is uniform in a ball of `PERTURB_POSITION_M` and a rotation about a
    random axis by up to `PERTURB_ANGLE_DEG`, like the dataset's augmentation.
    """
    from scipy.spatial.transform import Rotation

    from grasp_env.grasps import transform_grasps

    u = env.unwrapped
    rng = np.random.default_rng(seed + 900_000 + start)
    episode_seconds: list[float] = []
    outcomes: list[str] = []
    for k in range(start, start + n):
        name = names[k % len(names)]
        grasps = good[name]["grasps"]
        direction = rng.normal(size=3)
        radius = PERTURB_POSITION_M * rng.random() ** (1 / 3)
        offset = direction / np.linalg.norm(direction) * radius
        axis = rng.normal(size=3)
        turn = Rotation.from_rotvec(
            axis / np.linalg.norm(axis) * np.radians(PERTURB_ANGLE_DEG) * rng.random()
        )
        t0 = time.perf_counter()
        env.reset(seed=seed + 950_000 + k, options={"object": name})
        pos, quat = u.object_pose()
        j = (k // len(names)) % len(grasps)
        world = transform_grasps(grasps[j : j + 1], pos, quat)
        quaternion = (turn * Rotation.from_quat(world.quaternions[0])).as_quat()
        action = u.pose_to_action(world.positions[0] + offset, quaternion)
        _, _, _, _, info = env.step(action)
        episode_seconds.append(time.perf_counter() - t0)
        outcomes.append(info["outcome"])
    return _episodes(episode_seconds, outcomes)


def run_vrgrasp_random(env, names, start: int, n: int, seed: int) -> dict:
    """Time n episodes with uniformly random actions (mixed outcomes), cycling over objects."""
    rng = np.random.default_rng(seed + 500_000 + start)
    episode_seconds: list[float] = []
    outcomes: list[str] = []
    for k in range(start, start + n):
        action = rng.uniform(-1.0, 1.0, size=6).astype(np.float32)
        t0 = time.perf_counter()
        env.reset(seed=seed + 600_000 + k, options={"object": names[k % len(names)]})
        _, _, _, _, info = env.step(action)
        episode_seconds.append(time.perf_counter() - t0)
        outcomes.append(info["outcome"])
    return _episodes(episode_seconds, outcomes)


def memory_per_episode(env, seed: int, warmup_passes: int, passes: int) -> dict:
    """Resident memory growth per reset/step cycle over all objects, after a warm-up."""
    import psutil

    import grasp_env

    names = grasp_env.list_objects(None)
    u = env.unwrapped
    rng = np.random.default_rng(seed + 700_000)
    process = psutil.Process()

    def cycles(start: int, n: int) -> None:
        for k in range(start, start + n):
            env.reset(seed=seed + 800_000 + k, options={"object": names[k % len(names)]})
            env.step(rng.uniform(-1.0, 1.0, size=6).astype(np.float32))

    warmup = warmup_passes * len(names)
    measured = passes * len(names)
    cycles(0, warmup)
    rebuilds, before = u.world.rebuilds, process.memory_info().rss
    per_pass = []
    t0 = time.perf_counter()
    for k in range(passes):
        cycles(warmup + k * len(names), len(names))
        per_pass.append((process.memory_info().rss - before) / 2**20)
    seconds = time.perf_counter() - t0
    growth = process.memory_info().rss - before
    return {
        "objects": len(names),
        "warmup_episodes": warmup,
        "episodes": measured,
        "rss_growth_mb": growth / 2**20,
        "rss_growth_mb_after_each_pass": per_pass,
        "growth_per_episode_kb": growth / measured / 1024.0,
        "rss_mb": process.memory_info().rss / 2**20,
        "scene_rebuilds": u.world.rebuilds - rebuilds,
        "rebuild_budget_mb": u.world.rebuild_budget_bytes / 2**20,
        "episode_ms_random_actions": 1000.0 * seconds / measured,
        "method": "psutil RSS after warm-up; reset + one random-action step per episode, "
        "cycling over every object",
    }


def _median_figure(seconds: list[float], per_round: list[list[float]]) -> dict:
    """1 / median episode time, with the per-round rates for the spread."""
    if not seconds:
        return {"episodes": 0, "median_episode_ms": None, "episodes_per_s": None}
    median = float(np.median(seconds))
    return {
        "episodes": len(seconds),
        "median_episode_ms": 1000.0 * median,
        "episodes_per_s": 1.0 / median,
        "mean_episodes_per_s": len(seconds) / float(np.sum(seconds)),
        "per_round_episodes_per_s": [len(r) / float(np.sum(r)) if r else None for r in per_round],
    }


def peer_summary(runs: dict[str, list[dict]]) -> dict:
    """The peer figures from alternating rounds: {config: [one dict per round]}.

    Each round dict holds `episode_seconds` and `episode_success` lists.
    """

    def figure(config: str, successful_only: bool) -> dict:
        per_round = [
            [
                t
                for t, ok in zip(r["episode_seconds"], r["episode_success"], strict=True)
                if ok or not successful_only
            ]
            for r in runs[config]
        ]
        out = _median_figure([t for r in per_round for t in r], per_round)
        total = sum(len(r["episode_seconds"]) for r in runs[config])
        wins = sum(sum(r["episode_success"]) for r in runs[config])
        out["success_fraction"] = wins / total if total else None
        return out

    configs = {
        "vrgrasp": {
            "mixed": figure("vrgrasp_random", False),
            "mixed_perturbed": figure("vrgrasp_perturbed", False),
            "successful": figure("vrgrasp_good", True),
        },
        "kuka_defaults": {
            "numObjects": 5,
            "mixed": figure("kuka_defaults", False),
            "successful": figure("kuka_defaults", True),
        },
        "kuka_one_object": {
            "numObjects": 1,
            "mixed": figure("kuka_one_object", False),
            "successful": figure("kuka_one_object", True),
        },
    }

    def ratio(kuka: str, kind: str, ours_kind: str | None = None) -> float | None:
        ours, theirs = configs["vrgrasp"][ours_kind or kind], configs[kuka][kind]
        if ours["median_episode_ms"] is None or theirs["median_episode_ms"] is None:
            return None
        return theirs["median_episode_ms"] / ours["median_episode_ms"]

    for config, kind in (("vrgrasp_random", "mixed"), ("vrgrasp_perturbed", "mixed_perturbed")):
        outcomes: dict[str, int] = {}
        for r in runs[config]:
            for o in r["outcomes"]:
                outcomes[o] = outcomes.get(o, 0) + 1
        configs["vrgrasp"][kind]["outcomes"] = dict(sorted(outcomes.items()))
    return {
        "method": "rounds alternate VRGrasp (known-good grasps), Kuka at its defaults, "
        "VRGrasp (random actions), VRGrasp (perturbed known-good grasps), Kuka with "
        "numObjects=1, in one process on one core; each figure is 1 / median episode time over "
        "all rounds; each ratio is Kuka's median episode time over VRGrasp's: mixed outcomes "
        "(random actions on both sides; random 6-DoF poses almost never hold, so "
        "`mixed_perturbed` also compares Kuka's random episodes with perturbed known-good "
        "grasps, a dataset-like mix) and successful only (VRGrasp known-good grasps vs the "
        "Kuka episodes whose grasp held)",
        "perturbation": {"position_m": PERTURB_POSITION_M, "angle_deg": PERTURB_ANGLE_DEG},
        "rounds": len(runs["vrgrasp_good"]),
        **configs,
        "ratios": {
            "defaults": {
                "mixed": ratio("kuka_defaults", "mixed"),
                "mixed_perturbed": ratio("kuka_defaults", "mixed", "mixed_perturbed"),
                "successful": ratio("kuka_defaults", "successful"),
            },
            "one_object": {
                "mixed": ratio("kuka_one_object", "mixed"),
                "mixed_perturbed": ratio("kuka_one_object", "mixed", "mixed_perturbed"),
                "successful": ratio("kuka_one_object", "successful"),
            },
        },
    }


def recorded_command(argv: list[str]) -> str:
    """This run's command line with paths inside the repository made relative to its root."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parts = ["python"]
    for arg in argv:
        if os.path.isabs(arg) and os.path.commonpath([root, os.path.abspath(arg)]) == root:
            arg = os.path.relpath(arg, root)
        parts.append(arg)
    return " ".join(parts)


def settled_trials(env, good, names, seed: int, repeats: int) -> dict:
    """Time `grasp()` on settled scenes with known-good grasps, and bare step costs."""
    u = env.unwrapped
    per_object = {}
    for i, name in enumerate(names):
        env.reset(seed=seed + 200_000 + i, options={"object": name})
        grasps = good[name]["grasps"]
        poses = [world_grasp(u, grasps, j)[1:3] for j in range(len(grasps))]
        times, steps, ok = [], [], 0
        for r in range(repeats):
            position, quaternion = poses[r % len(poses)]
            t0 = time.perf_counter()
            result = u.grasp(position, quaternion)
            times.append(time.perf_counter() - t0)
            if result["success"]:
                steps.append(result["steps"])
                ok += 1
        # Bare physics steps with the gripper holding the lifted object (the state the last
        # successful trial ended in; re-run one to be sure it is that state).
        held_cost = float("nan")
        for position, quaternion in poses:
            if u.grasp(position, quaternion)["success"]:
                step = u.world._step
                n_steps = 240
                t0 = time.perf_counter()
                for _ in range(n_steps):
                    step()
                held_cost = (time.perf_counter() - t0) / n_steps
                break
        # Bare steps in the settled scene (object at rest, gripper parked): the settle's cost.
        u.world.restore()
        u.world.gripper.park()
        step = u.world._step
        t0 = time.perf_counter()
        for _ in range(240):
            step()
        rest_cost = (time.perf_counter() - t0) / 240
        per_object[name] = {
            "trial_ms": 1000.0 * mean(times),
            "trial_ms_min": 1000.0 * float(np.min(times)),
            "steps": mean(steps),
            "success_fraction": ok / repeats,
            "held_step_us": 1e6 * held_cost,
            "rest_step_us": 1e6 * rest_cost,
            "floor_ms": 1000.0 * held_cost * mean(steps),
        }
    return per_object


def time_resets(env, names, seed: int, n: int) -> float:
    t0 = time.perf_counter()
    for k in range(n):
        env.reset(seed=seed + 300_000 + k, options={"object": names[k % len(names)]})
    return (time.perf_counter() - t0) / n


def time_render(env, n: int) -> dict:
    u = env.unwrapped
    cam = u.camera
    t0 = time.perf_counter()
    for _ in range(n):
        u._render_observation(u.viewpoint)
    observation = (time.perf_counter() - t0) / n
    from grasp_env.camera import camera_matrices

    view, proj = camera_matrices(u.viewpoint, cam)
    t0 = time.perf_counter()
    for _ in range(n):
        u.world.render(view, proj, cam.width, cam.height, cam.renderer)
    world_render = (time.perf_counter() - t0) / n
    client = u.world.client
    view_l, proj_l = [float(v) for v in view], [float(v) for v in proj]
    import pybullet

    t0 = time.perf_counter()
    for _ in range(n):
        client.getCameraImage(
            cam.width,
            cam.height,
            viewMatrix=view_l,
            projectionMatrix=proj_l,
            renderer=pybullet.ER_TINY_RENDERER,
            shadow=0,
        )
    raw = (time.perf_counter() - t0) / n
    return {
        "observation_ms": 1000.0 * observation,
        "world_render_ms": 1000.0 * world_render,
        "get_camera_image_ms": 1000.0 * raw,
    }


def instrumented_episodes(env, good, names, seed: int, n: int) -> dict:
    """Episodes with timing wrappers around the world's pieces: where the time goes."""
    import contextlib

    from grasp_env.grasps import transform_grasps

    u = env.unwrapped
    world = u.world
    clock = time.perf_counter
    phase = ["other"]
    steps = {"settle": [0, 0.0], "trial": [0, 0.0], "other": [0, 0.0]}

    with contextlib.ExitStack() as stack:
        raw_step = world._step
        stack.callback(setattr, world, "_step", raw_step)

        def step():
            t0 = clock()
            raw_step()
            entry = steps[phase[0]]
            entry[1] += clock() - t0
            entry[0] += 1

        world._step = step
        meters = {}
        for name in ("render", "load_object", "settle", "run_trial"):
            meters[name] = stack.enter_context(StepMeter(world, name))
        for name, label in (("settle", "settle"), ("run_trial", "trial")):
            timed = getattr(world, name)

            def in_phase(*args, _fn=timed, _label=label, **kwargs):
                phase[0] = _label
                try:
                    return _fn(*args, **kwargs)
                finally:
                    phase[0] = "other"

            setattr(world, name, in_phase)

        reset_s = 0.0
        successes = 0
        t_start = clock()
        for k in range(n):
            name = names[k % len(names)]
            grasps = good[name]["grasps"]
            t0 = clock()
            env.reset(seed=seed + 400_000 + k, options={"object": name})
            reset_s += clock() - t0
            pos, quat = u.object_pose()
            j = k % len(grasps)
            wg = transform_grasps(grasps[j : j + 1], pos, quat)
            _, reward, _, _, _ = env.step(u.pose_to_action(wg.positions[0], wg.quaternions[0]))
            successes += int(reward > 0)
        total = clock() - t_start
    # (ExitStack restored the meters' originals in reverse order, then World._step.)

    physics_s = sum(v[1] for v in steps.values())
    render_s = meters["render"].seconds

    def ms(seconds):
        return 1000.0 * seconds / n

    return {
        "episodes": n,
        "success_fraction": successes / n,
        "episode_ms": ms(total),
        "reset_ms": ms(reset_s),
        "physics_ms": ms(physics_s),
        "render_ms": ms(render_s),
        "other_ms": ms(total - physics_s - render_s),
        "detail": {
            "settle_steps": steps["settle"][0] / n,
            "settle_physics_ms": ms(steps["settle"][1]),
            "settle_python_ms": ms(meters["settle"].seconds - steps["settle"][1]),
            "trial_steps": steps["trial"][0] / n,
            "trial_physics_ms": ms(steps["trial"][1]),
            "trial_python_ms": ms(meters["run_trial"].seconds - steps["trial"][1]),
            "load_object_ms": ms(meters["load_object"].seconds),
            "render_calls": meters["render"].calls / n,
            "rest_ms": ms(
                total
                - meters["settle"].seconds
                - meters["run_trial"].seconds
                - render_s
                - meters["load_object"].seconds
            ),
        },
    }


def kuka_profile(env, seed: int, n: int) -> dict:
    """Physics steps and time per Kuka episode (pybullet.stepSimulation wrapped)."""
    import pybullet

    calls = [0, 0.0]
    raw = pybullet.stepSimulation

    def step(*args, **kwargs):
        t0 = time.perf_counter()
        out = raw(*args, **kwargs)
        calls[1] += time.perf_counter() - t0
        calls[0] += 1
        return out

    # The Kuka modules call `p.stepSimulation()` on the pybullet module object itself.
    pybullet.stepSimulation = step
    try:
        result = _kuka_shim.run_kuka_episodes(n, seed, env=env)
    finally:
        pybullet.stepSimulation = raw
    return {
        "episodes": n,
        "episode_ms": 1000.0 * result["seconds"] / n,
        "physics_steps_per_episode": calls[0] / n,
        "physics_ms": 1000.0 * calls[1] / n,
        "step_us": 1e6 * calls[1] / max(calls[0], 1),
    }


def peer_line(peer: dict) -> str:
    """One line with the four peer ratios (ratio of median episode times)."""

    def fmt(value) -> str:
        return "n/a" if value is None else f"{value:.1f}x"

    def eps(config: str, kind: str) -> str:
        value = peer[config][kind]["episodes_per_s"]
        return "n/a" if value is None else f"{value:.2f}"

    r = peer["ratios"]
    return (
        "peer (1/median episode time, episodes/s): KukaDiverseObjectEnv defaults (5 objects) "
        f"mixed {eps('kuka_defaults', 'mixed')} -> {fmt(r['defaults']['mixed'])}, successful "
        f"{eps('kuka_defaults', 'successful')} -> {fmt(r['defaults']['successful'])}; "
        f"numObjects=1 mixed {eps('kuka_one_object', 'mixed')} -> "
        f"{fmt(r['one_object']['mixed'])}, successful {eps('kuka_one_object', 'successful')} "
        f"-> {fmt(r['one_object']['successful'])}; VRGrasp mixed {eps('vrgrasp', 'mixed')} "
        f"(perturbed grasps {eps('vrgrasp', 'mixed_perturbed')}: "
        f"{fmt(r['defaults']['mixed_perturbed'])} / {fmt(r['one_object']['mixed_perturbed'])}), "
        f"successful {eps('vrgrasp', 'successful')}"
    )


# -- main ------------------------------------------------------------------------------------
def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--episodes",
        type=int,
        default=210,
        help="timed VRGrasp episodes (default 210, 30 per object)",
    )
    parser.add_argument(
        "--random-episodes",
        type=int,
        default=210,
        help="timed VRGrasp episodes with random actions, mixed outcomes (default 210)",
    )
    parser.add_argument(
        "--kuka-episodes",
        type=int,
        default=60,
        help="timed KukaDiverseObjectEnv episodes at its defaults, 5 objects (default 60)",
    )
    parser.add_argument(
        "--kuka-one-object-episodes",
        type=int,
        default=180,
        help="timed KukaDiverseObjectEnv episodes with numObjects=1 (default 180: with random "
        "actions ~3 %% hold, so this many give a few successful ones)",
    )
    parser.add_argument(
        "--rounds",
        type=int,
        default=6,
        help="alternate VRGrasp and the two Kuka configurations in this many rounds (default 6)",
    )
    parser.add_argument(
        "--memory-passes",
        type=int,
        default=5,
        help="passes over all 101 objects measuring memory per episode, after two of "
        "warm-up (default 5; 0 skips)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: first)")
    parser.add_argument("--out", default=None, help="also write the JSON to this path")
    parser.add_argument("--quick", action="store_true", help="tiny counts, a smoke test")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    args.argv = argv
    # pybullet's C code prints to the stdout file descriptor ("argv[0]=" on every connection);
    # send fd 1 to stderr while measuring, so stdout holds only the JSON and the summary.
    sys.stdout.flush()
    saved_stdout = os.dup(1)
    os.dup2(2, 1)
    try:
        report, summary = measure(args)
    finally:
        sys.stdout.flush()
        os.dup2(saved_stdout, 1)
        os.close(saved_stdout)
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as handle:
            handle.write(text + "\n")
    print(summary)
    return report


def _share(total: int, rounds: int, r: int) -> int:
    return total // rounds + (1 if r < total % rounds else 0)


def measure(args: argparse.Namespace) -> tuple[dict, str]:
    command = recorded_command(sys.argv[:1] + (sys.argv[1:] if args.argv is None else args.argv))
    if args.quick:
        args.episodes, args.random_episodes, args.kuka_episodes, args.rounds = 14, 14, 2, 1
        args.kuka_one_object_episodes = 2
        args.memory_passes = min(args.memory_passes, 1)
    cpu = pin_to_one_core(args.cpu)
    show = not args.no_progress
    repeats = 3 if args.quick else 10
    n_render = 20 if args.quick else 200
    n_instrumented = 7 if args.quick else 28

    # KukaDiverseObjectEnv talks to pybullet's default client 0: create it first.
    kuka_env = _kuka_shim.make_kuka_env(args.seed)

    import gymnasium as gym

    import grasp_env  # noqa: F401  registers VRGrasp-v0

    env = gym.make("VRGrasp-v0")
    u = env.unwrapped
    by_category = benchmark_objects()

    bar = progress_bar(len(by_category), "finding good grasps", show)
    t0 = time.perf_counter()
    good, skipped = find_good_grasps(
        env, by_category, args.seed, want=1 if args.quick else 3, max_tries=3000, bar=bar
    )
    names = list(good)
    if not names:
        raise RuntimeError(f"no successful grasp found on any object tried: {skipped}")
    warmup_s = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    # One untimed episode each, so first-call costs (env checker, caches) are not timed.
    run_vrgrasp_episodes(env, good, names, 10_000_000, len(names), args.seed)
    _kuka_shim.run_kuka_episodes(1, args.seed + 999, env=kuka_env)

    # Alternate VRGrasp and Kuka rounds.
    rounds = max(1, args.rounds)
    vr = {
        "episodes": 0,
        "seconds": 0.0,
        "reset_seconds": 0.0,
        "step_seconds": 0.0,
        "successes": 0,
        "trial_steps": 0,
    }
    kuka = {"episodes": 0, "seconds": 0.0, "steps": 0.0, "successes": 0.0, "reset_s": 0.0}
    runs: dict[str, list[dict]] = {
        "vrgrasp_good": [],
        "kuka_defaults": [],
        "vrgrasp_random": [],
        "vrgrasp_perturbed": [],
        "kuka_one_object": [],
    }
    start = random_start = 0
    total = 2 * args.episodes + args.random_episodes
    bar = progress_bar(total + args.kuka_episodes + args.kuka_one_object_episodes, "timing", show)
    tick = (lambda: bar.update(1)) if bar is not None else None
    for r in range(rounds):
        n_vr = _share(args.episodes, rounds, r)
        n_random = _share(args.random_episodes, rounds, r)
        n_kuka = _share(args.kuka_episodes, rounds, r)
        n_kuka_one = _share(args.kuka_one_object_episodes, rounds, r)
        part = run_vrgrasp_episodes(env, good, names, start, n_vr, args.seed)
        start += n_vr
        for key in vr:
            vr[key] += part[key]
        runs["vrgrasp_good"].append(part)
        if bar is not None:
            bar.update(n_vr)
        _kuka_shim.set_num_objects(kuka_env, 5)
        kp = _kuka_shim.run_kuka_episodes(
            n_kuka, args.seed + 1000 * (r + 1), env=kuka_env, progress=tick
        )
        runs["kuka_defaults"].append(kp)
        kuka["episodes"] += n_kuka
        kuka["seconds"] += kp["seconds"]
        kuka["steps"] += kp["steps_per_episode"] * n_kuka
        kuka["successes"] += kp["grasp_success_rate"] * n_kuka
        kuka["reset_s"] += kp["reset_ms"] / 1000.0 * n_kuka
        runs["vrgrasp_random"].append(
            run_vrgrasp_random(env, names, random_start, n_random, args.seed)
        )
        runs["vrgrasp_perturbed"].append(
            run_vrgrasp_perturbed(env, good, names, random_start, n_vr, args.seed)
        )
        random_start += n_random
        if bar is not None:
            bar.update(n_random + n_vr)
        _kuka_shim.set_num_objects(kuka_env, 1)
        runs["kuka_one_object"].append(
            _kuka_shim.run_kuka_episodes(
                n_kuka_one, args.seed + 1000 * (r + 1) + 500, env=kuka_env, progress=tick
            )
        )
    _kuka_shim.set_num_objects(kuka_env, 5)
    if bar is not None:
        bar.close()
    peer = peer_summary(runs)

    # The pieces.
    trials = settled_trials(env, good, names, args.seed, repeats)
    reset_s = time_resets(env, names, args.seed, 2 * len(names) if args.quick else 70)
    render = time_render(env, n_render)
    split = instrumented_episodes(env, good, names, args.seed, n_instrumented)
    kuka_split = kuka_profile(kuka_env, args.seed + 77, 1 if args.quick else 2)
    memory = (
        memory_per_episode(env, args.seed, 2, args.memory_passes)
        if args.memory_passes > 0
        else None
    )
    env.close()
    kuka_env.close()

    vr_eps = vr["episodes"] / vr["seconds"]
    kuka_eps = kuka["episodes"] / kuka["seconds"]
    ratio = vr_eps / kuka_eps
    trial_ms = mean(t["trial_ms"] for t in trials.values())
    floor_ms = mean(t["floor_ms"] for t in trials.values())
    steps_per_trial = mean(t["steps"] for t in trials.values())
    held_step_us = mean(t["held_step_us"] for t in trials.values())
    rest_step_us = mean(t["rest_step_us"] for t in trials.values())
    settle_steps = split["detail"]["settle_steps"]
    # The floor: the time of the trial's own stepSimulation calls (measured inside run_trial),
    # scaled to the settled-scene trials' step count; `held_step_floor_ms` is the conservative
    # version, every step costing as much as one with the lifted object held.
    trial_step_us = 1000.0 * split["detail"]["trial_physics_ms"] / split["detail"]["trial_steps"]
    trial_physics_ms = steps_per_trial * trial_step_us / 1000.0
    episode_floor_ms = trial_physics_ms + settle_steps * rest_step_us / 1000.0
    report = {
        "vrgrasp_episodes_per_s": vr_eps,
        "kuka_episodes_per_s": kuka_eps,
        "ratio": ratio,
        "goal_ratio": GOAL_RATIO,
        "meets_goal": bool(ratio >= GOAL_RATIO),
        "vrgrasp_success_fraction": vr["successes"] / vr["episodes"],
        "vrgrasp_episode_ms": 1000.0 * vr["seconds"] / vr["episodes"],
        "vrgrasp_episode_reset_ms": 1000.0 * vr["reset_seconds"] / vr["episodes"],
        "vrgrasp_episode_step_ms": 1000.0 * vr["step_seconds"] / vr["episodes"],
        "vrgrasp_trials_per_s": 1000.0 / trial_ms,
        "vrgrasp_resets_per_s": 1.0 / reset_s,
        "trial_ms": trial_ms,
        "render_ms": render["observation_ms"],
        "reset_ms": 1000.0 * reset_s,
        "steps_per_trial": steps_per_trial,
        "trial_step_us": trial_step_us,
        "held_step_us": held_step_us,
        "rest_step_us": rest_step_us,
        "physics_floor_ms": trial_physics_ms,
        "trial_over_floor": trial_ms / trial_physics_ms,
        "held_step_floor_ms": floor_ms,
        "settle_steps_per_reset": settle_steps,
        "episode_physics_floor_ms": episode_floor_ms,
        "episode_floor_per_s": 1000.0 / (episode_floor_ms + render["get_camera_image_ms"]),
        "breakdown": {
            "physics_ms": split["physics_ms"],
            "render_ms": split["render_ms"],
            "other_ms": split["other_ms"],
            "episode_ms": split["episode_ms"],
            "success_fraction": split["success_fraction"],
            "detail": split["detail"],
        },
        "peer": peer,
        "memory": memory,
        "render": render,
        "trials_per_object": trials,
        "kuka": {
            "episodes": kuka["episodes"],
            "seconds": kuka["seconds"],
            "episode_ms": 1000.0 * kuka["seconds"] / kuka["episodes"],
            "reset_ms": 1000.0 * kuka["reset_s"] / kuka["episodes"],
            "steps_per_episode": kuka["steps"] / kuka["episodes"],
            "grasp_success_rate": kuka["successes"] / kuka["episodes"],
            "profile": kuka_split,
        },
        "vrgrasp": {
            "episodes": vr["episodes"],
            "seconds": vr["seconds"],
            "mean_trial_steps": vr["trial_steps"] / vr["episodes"],
            "warmup_seconds": warmup_s,
            "warmup_tries": {name: g["tries"] for name, g in good.items()},
            "skipped_objects_no_grasp_found": skipped,
        },
        "machine": machine_info(cpu),
        "config": {
            "env_id": "VRGrasp-v0",
            "protocol": u.protocol.name,
            "camera": {
                "width": u.camera.width,
                "height": u.camera.height,
                "renderer": u.camera.renderer,
            },
            "objects": names,
            "categories_without_a_grasp": sorted(
                set(by_category) - {g["category"] for g in good.values()}
            ),
            "good_grasps_per_object": {name: len(g["grasps"]) for name, g in good.items()},
            "episodes": args.episodes,
            "random_episodes": args.random_episodes,
            "rounds": rounds,
            "kuka_episodes": args.kuka_episodes,
            "kuka_one_object_episodes": args.kuka_one_object_episodes,
            "kuka_env": {**_kuka_shim.KUKA_CONFIG, "actions": "uniform random in [-1, 1]^3"},
            "seed": args.seed,
            "quick": bool(args.quick),
            "memory_passes": args.memory_passes,
        },
        "command": command,
    }
    summary = (
        f"VRGrasp-v0: {vr_eps:.1f} episodes/s/core (full trials, "
        f"{100 * report['vrgrasp_success_fraction']:.0f}% held) vs KukaDiverseObjectEnv "
        f"{kuka_eps:.2f} -> {ratio:.1f}x (goal {GOAL_RATIO:.0f}x); trial {trial_ms:.1f} ms "
        f"(physics floor {trial_physics_ms:.1f} ms = {steps_per_trial:.0f} steps x "
        f"{trial_step_us:.0f} us), "
        f"render {render['observation_ms']:.1f} ms, reset {1000 * reset_s:.1f} ms"
        + "\n"
        + peer_line(peer)
        + (
            f"\nmemory: {memory['growth_per_episode_kb']:.2f} kB per episode after warm-up "
            f"({memory['rss_growth_mb']:.2f} MB over {memory['episodes']} episodes, "
            f"{memory['scene_rebuilds']} scene rebuilds)"
            if memory
            else ""
        )
    )
    return report, summary


if __name__ == "__main__":
    main()
