"""Throughput of VRGrasp-v0 on one core, side by side with pybullet's KukaDiverseObjectEnv.

Run::

    python benchmarks/env_throughput.py                      # ~1 minute on one core
    python benchmarks/env_throughput.py --out docs/benchmarks/env_throughput.json
    python benchmarks/env_throughput.py --quick              # smoke test, a few seconds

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
    seconds = time.perf_counter() - t_start
    return {
        "episodes": n,
        "seconds": seconds,
        "reset_seconds": reset_s,
        "step_seconds": step_s,
        "successes": successes,
        "trial_steps": steps,
    }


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
        "--kuka-episodes",
        type=int,
        default=12,
        help="timed KukaDiverseObjectEnv episodes (default 12)",
    )
    parser.add_argument(
        "--rounds",
        type=int,
        default=2,
        help="alternate VRGrasp and Kuka in this many rounds (default 2)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: first)")
    parser.add_argument("--out", default=None, help="also write the JSON to this path")
    parser.add_argument("--quick", action="store_true", help="tiny counts, a smoke test")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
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


def measure(args: argparse.Namespace) -> tuple[dict, str]:
    if args.quick:
        args.episodes, args.kuka_episodes, args.rounds = 14, 2, 1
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
    start = 0
    bar = progress_bar(args.episodes + args.kuka_episodes, "timing", show)
    for r in range(rounds):
        n_vr = args.episodes // rounds + (1 if r < args.episodes % rounds else 0)
        n_kuka = args.kuka_episodes // rounds + (1 if r < args.kuka_episodes % rounds else 0)
        part = run_vrgrasp_episodes(env, good, names, start, n_vr, args.seed)
        start += n_vr
        for key in vr:
            vr[key] += part[key]
        if bar is not None:
            bar.update(n_vr)
        if n_kuka:
            kp = _kuka_shim.run_kuka_episodes(
                n_kuka,
                args.seed + 1000 * (r + 1),
                env=kuka_env,
                progress=(lambda: bar.update(1)) if bar is not None else None,
            )
            kuka["episodes"] += n_kuka
            kuka["seconds"] += kp["seconds"]
            kuka["steps"] += kp["steps_per_episode"] * n_kuka
            kuka["successes"] += kp["grasp_success_rate"] * n_kuka
            kuka["reset_s"] += kp["reset_ms"] / 1000.0 * n_kuka
    if bar is not None:
        bar.close()

    # The pieces.
    trials = settled_trials(env, good, names, args.seed, repeats)
    reset_s = time_resets(env, names, args.seed, 2 * len(names) if args.quick else 70)
    render = time_render(env, n_render)
    split = instrumented_episodes(env, good, names, args.seed, n_instrumented)
    kuka_split = kuka_profile(kuka_env, args.seed + 77, 1 if args.quick else 2)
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
            "rounds": rounds,
            "kuka_episodes": args.kuka_episodes,
            "kuka_env": {**_kuka_shim.KUKA_CONFIG, "actions": "uniform random in [-1, 1]^3"},
            "seed": args.seed,
            "quick": bool(args.quick),
        },
    }
    summary = (
        f"VRGrasp-v0: {vr_eps:.1f} episodes/s/core (full trials, "
        f"{100 * report['vrgrasp_success_fraction']:.0f}% held) vs KukaDiverseObjectEnv "
        f"{kuka_eps:.2f} -> {ratio:.1f}x (goal {GOAL_RATIO:.0f}x); trial {trial_ms:.1f} ms "
        f"(physics floor {trial_physics_ms:.1f} ms = {steps_per_trial:.0f} steps x "
        f"{trial_step_us:.0f} us), "
        f"render {render['observation_ms']:.1f} ms, reset {1000 * reset_s:.1f} ms"
    )
    return report, summary


if __name__ == "__main__":
    main()
