"""Where a VRGrasp-v0 episode's time goes: trials, resets, rendering, physics, memory.

Used only by `benchmarks/env_throughput.py`. Each function times one piece of an episode on
an env the caller made; the instrumented pass wraps the env's `World` methods for its
duration and puts the originals back.
"""

from __future__ import annotations

import contextlib
import functools
import time
from collections.abc import Callable

import numpy as np
from _vrgrasp_episodes import world_grasp

BARE_STEPS = 240  # bare physics steps timed per settled scene


def mean(values) -> float:
    """The mean of `values` as a float (NaN when empty)."""
    values = list(values)
    return float(np.mean(values)) if values else float("nan")


def seconds_per_call(fn: Callable[[], object], n: int) -> float:
    """Mean wall time of `fn()` over `n` back-to-back calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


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


# -- trials on settled scenes -----------------------------------------------------------------
def time_trials(u, poses: list, repeats: int) -> tuple[list[float], list[int]]:
    """Time `repeats` calls of `u.grasp` cycling over `poses` on the current settled scene.

    Returns:
        The wall time of every trial and the physics steps of the successful ones.
    """
    times, steps = [], []
    for r in range(repeats):
        position, quaternion = poses[r % len(poses)]
        t0 = time.perf_counter()
        result = u.grasp(position, quaternion)
        times.append(time.perf_counter() - t0)
        if result["success"]:
            steps.append(result["steps"])
    return times, steps


def held_step_seconds(u, poses: list) -> float:
    """Seconds per bare physics step with the gripper holding the lifted object.

    Re-runs the first pose whose trial succeeds (so the world is in the state a successful
    trial ends in), then times `BARE_STEPS` calls of `World._step`. NaN if none succeeds.
    """
    for position, quaternion in poses:
        if u.grasp(position, quaternion)["success"]:
            return seconds_per_call(u.world._step, BARE_STEPS)
    return float("nan")


def rest_step_seconds(u) -> float:
    """Seconds per bare physics step in the settled scene (object at rest, gripper parked).

    What one step of the reset's settle costs: restore the settled state, park the gripper,
    time `BARE_STEPS` calls of `World._step`.
    """
    u.world.restore()
    u.world.gripper.park()
    return seconds_per_call(u.world._step, BARE_STEPS)


def settled_trials(env, good, names, seed: int, repeats: int) -> dict:
    """Per object, the cost of `grasp()` with known-good grasps on a settled scene.

    One reset per object (seed `seed + 200_000 + i`), then `time_trials`,
    `held_step_seconds` and `rest_step_seconds` on that scene. `floor_ms` is the held step's
    cost times the successful trials' mean step count.
    """
    u = env.unwrapped
    per_object = {}
    for i, name in enumerate(names):
        env.reset(seed=seed + 200_000 + i, options={"object": name})
        grasps = good[name]["grasps"]
        poses = [world_grasp(u, grasps, j)[1:3] for j in range(len(grasps))]
        times, steps = time_trials(u, poses, repeats)
        held_cost = held_step_seconds(u, poses)
        rest_cost = rest_step_seconds(u)
        per_object[name] = {
            "trial_ms": 1000.0 * mean(times),
            "trial_ms_min": 1000.0 * float(np.min(times)),
            "steps": mean(steps),
            "success_fraction": len(steps) / repeats,
            "held_step_us": 1e6 * held_cost,
            "rest_step_us": 1e6 * rest_cost,
            "floor_ms": 1000.0 * held_cost * mean(steps),
        }
    return per_object


# -- resets and rendering ---------------------------------------------------------------------
def time_resets(env, names, seed: int, n: int) -> float:
    """Mean seconds per `env.reset` over `n` resets cycling over `names` (no steps between)."""
    t0 = time.perf_counter()
    for k in range(n):
        env.reset(seed=seed + 300_000 + k, options={"object": names[k % len(names)]})
    return (time.perf_counter() - t0) / n


def time_render(env, n: int) -> dict:
    """Milliseconds per observation, three ways, each the mean of `n` calls on the last scene.

    `observation_ms`: the env's whole observation (`_render_observation` at its viewpoint);
    `world_render_ms`: `World.render` with the same camera; `get_camera_image_ms`: pybullet's
    bare `getCameraImage` (tiny renderer, no shadow) with the same matrices.
    """
    import pybullet

    from grasp_env.camera import camera_matrices

    u = env.unwrapped
    cam = u.camera
    observation = seconds_per_call(functools.partial(u._render_observation, u.viewpoint), n)
    view, proj = camera_matrices(u.viewpoint, cam)
    world_render = seconds_per_call(
        functools.partial(u.world.render, view, proj, cam.width, cam.height, cam.renderer), n
    )
    raw_image = functools.partial(
        u.world.client.getCameraImage,
        cam.width,
        cam.height,
        viewMatrix=[float(v) for v in view],
        projectionMatrix=[float(v) for v in proj],
        renderer=pybullet.ER_TINY_RENDERER,
        shadow=0,
    )
    raw = seconds_per_call(raw_image, n)
    return {
        "observation_ms": 1000.0 * observation,
        "world_render_ms": 1000.0 * world_render,
        "get_camera_image_ms": 1000.0 * raw,
    }


# -- the instrumented pass --------------------------------------------------------------------
class PhaseClock:
    """Physics steps and their time, attributed to the phase they run in.

    Inside `instrument(world, stack)`, `World._step` is timed and counted under the current
    phase: "settle" while `World.settle` runs, "trial" while `World.run_trial` runs, "other"
    otherwise. `StepMeter`s time `render`, `load_object`, `settle` and `run_trial` as wholes.
    """

    def __init__(self) -> None:
        self.phase = "other"
        self.steps = {"settle": [0, 0.0], "trial": [0, 0.0], "other": [0, 0.0]}
        self.meters: dict[str, StepMeter] = {}

    def instrument(self, world, stack: contextlib.ExitStack) -> None:
        """Wrap `world`'s methods; `stack` puts the originals back when it closes."""
        clock = time.perf_counter
        raw_step = world._step
        stack.callback(setattr, world, "_step", raw_step)

        def step():
            t0 = clock()
            raw_step()
            entry = self.steps[self.phase]
            entry[1] += clock() - t0
            entry[0] += 1

        world._step = step
        for name in ("render", "load_object", "settle", "run_trial"):
            self.meters[name] = stack.enter_context(StepMeter(world, name))
        for name, label in (("settle", "settle"), ("run_trial", "trial")):
            setattr(world, name, self._in_phase(getattr(world, name), label))

    def _in_phase(self, fn, label: str):
        def in_phase(*args, **kwargs):
            self.phase = label
            try:
                return fn(*args, **kwargs)
            finally:
                self.phase = "other"

        return in_phase


def breakdown(clock: PhaseClock, n: int, total: float, reset_s: float, successes: int) -> dict:
    """The per-episode split of an instrumented pass of `n` episodes taking `total` seconds."""
    steps, meters = clock.steps, clock.meters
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


def instrumented_episodes(env, good, names, seed: int, n: int) -> dict:
    """Where an episode's time goes: `n` known-good-grasp episodes under a `PhaseClock`.

    Episode `k` resets on `names[k % len(names)]` (seed `seed + 400_000 + k`) and steps with
    grasp `k % len(grasps)`. Physics is every `World._step`; render is `World.render`; "other"
    is the rest (Python, loading the URDF, saving/restoring state, contact queries).

    Returns:
        The `breakdown` of the pass.
    """
    from grasp_env.grasps import transform_grasps

    u = env.unwrapped
    clock = PhaseClock()
    reset_s = 0.0
    successes = 0
    with contextlib.ExitStack() as stack:
        clock.instrument(u.world, stack)
        t_start = time.perf_counter()
        for k in range(n):
            name = names[k % len(names)]
            grasps = good[name]["grasps"]
            t0 = time.perf_counter()
            env.reset(seed=seed + 400_000 + k, options={"object": name})
            reset_s += time.perf_counter() - t0
            pos, quat = u.object_pose()
            j = k % len(grasps)
            wg = transform_grasps(grasps[j : j + 1], pos, quat)
            _, reward, _, _, _ = env.step(u.pose_to_action(wg.positions[0], wg.quaternions[0]))
            successes += int(reward > 0)
        total = time.perf_counter() - t_start
    # (ExitStack restored the meters' originals in reverse order, then World._step.)
    return breakdown(clock, n, total, reset_s, successes)


# -- memory ------------------------------------------------------------------------------------
def memory_per_episode(env, seed: int, warmup_passes: int, passes: int) -> dict:
    """Resident memory growth per reset/step cycle over all objects, after a warm-up.

    `warmup_passes` passes over every object, then `passes` more, each episode a reset and one
    uniformly random action; psutil's RSS is read before the measured passes and after each.
    """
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
