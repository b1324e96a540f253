"""The clutter row of `env_throughput.py`: VRGraspClutter-v0's resets and attempts on one core.

Used only by `benchmarks/env_throughput.py`. Measured:

- **resets**: `env.reset` of 5-object rounds, packed and pile, of Kuka's test objects (5-10
  convex hulls each) and of the novel tableware (60-300 hulls each), per scene and set: median,
  90th percentile and largest wall time, how many came to rest, objects placed.
- **attempts**: one `env.step` with a grasp known to hold (found first, not timed: antipodal
  grasps from each object's mesh, mapped to its settled pose, tried with `env.grasp`), so the
  step runs the full close-lift-shake-hold trial, carries the object out, lets the rest settle
  and renders the next observation. Its median beside the single-object trial of the same run
  is the issue's ratio (goal: at most twice).
"""

from __future__ import annotations

import time

import numpy as np
from _vrgrasp_episodes import candidate_grasps

CLUTTER_SETS = ("kuka-test", "test")
ATTEMPT_GOAL_RATIO = 2.0
PILE_RESET_GOAL_MS = 300.0
MAX_TRIES_PER_OBJECT = 60


def _stats(ms: list[float]) -> dict:
    values = np.asarray(ms, dtype=np.float64)
    return {
        "n": int(values.size),
        "median_ms": float(np.median(values)),
        "p90_ms": float(np.percentile(values, 90)),
        "max_ms": float(values.max()),
    }


def time_clutter_resets(rounds: int, seed: int) -> dict:
    """Reset times of 5-object rounds per set and scene (see the module docstring)."""
    import gymnasium as gym

    env = gym.make("VRGraspClutter-v0")
    out: dict = {}
    for split in CLUTTER_SETS:
        for scene in ("packed", "pile"):
            env.reset(seed=seed + 10_000, options={"scene": scene, "split": split})  # warm-up
            ms, settled, placed = [], 0, []
            for k in range(rounds):
                start = time.perf_counter()
                _, info = env.reset(seed=seed + k, options={"scene": scene, "split": split})
                ms.append(1000.0 * (time.perf_counter() - start))
                settled += int(info["settled"])
                placed.append(info["placed"])
            out[f"{split}/{scene}"] = {
                **_stats(ms),
                "settled": settled,
                "placed_mean": float(np.mean(placed)),
            }
    env.close()
    return out


def _held_action(env, rng: np.random.Generator):
    """An action that holds some object of the current scene (tried with `grasp`), or None."""
    from grasp_env.grasps import transform_grasps

    u = env.unwrapped
    for sid, (position, quaternion) in u.object_poses().items():
        candidates = candidate_grasps(u.objects[sid], rng)
        world = transform_grasps(candidates, position, quaternion)
        for k in range(min(len(world.positions), MAX_TRIES_PER_OBJECT)):
            try:
                action = np.asarray(u.pose_to_action(world.positions[k], world.quaternions[k]))
            except ValueError:
                continue  # outside the action space's box
            pose = u.action_to_pose(action)
            if np.linalg.norm(pose[0] - world.positions[k]) > 1e-3:
                continue  # outside the action space
            if u.grasp(*pose)["outcome"] == "success":
                return action
    return None


def time_clutter_attempts(rounds: int, seed: int) -> dict:
    """Step times of attempts that hold, in pile rounds per set (see the module docstring)."""
    import gymnasium as gym

    env = gym.make("VRGraspClutter-v0")
    rng = np.random.default_rng(seed)
    out: dict = {}
    for split in CLUTTER_SETS:
        step_ms, trial_ms, found = [], [], 0
        for k in range(rounds):
            env.reset(seed=seed + k, options={"scene": "pile", "split": split})
            action = _held_action(env, rng)
            if action is None:
                continue
            found += 1
            pose = env.unwrapped.action_to_pose(action)
            start = time.perf_counter()
            env.unwrapped.grasp(*pose)
            trial_ms.append(1000.0 * (time.perf_counter() - start))
            start = time.perf_counter()
            env.step(action)
            step_ms.append(1000.0 * (time.perf_counter() - start))
        out[split] = {
            "rounds": rounds,
            "with_a_held_grasp": found,
            "attempt": _stats(step_ms) if step_ms else None,
            "trial_alone": _stats(trial_ms) if trial_ms else None,
        }
    env.close()
    return out


def clutter_section(resets: dict, attempts: dict, single_trial_ms: float) -> dict:
    """The report's ``clutter`` entry: the figures and their goals."""
    ratios = {
        split: (row["attempt"]["median_ms"] / single_trial_ms if row["attempt"] else None)
        for split, row in attempts.items()
    }
    return {
        "resets": resets,
        "attempts": attempts,
        "single_object_trial_ms": single_trial_ms,
        "attempt_over_single_trial": ratios,
        "goals": {
            "pile_reset_ms": PILE_RESET_GOAL_MS,
            "attempt_over_single_trial": ATTEMPT_GOAL_RATIO,
        },
    }


def clutter_line(section: dict) -> str:
    """One summary line of the clutter row."""
    resets = section["resets"]
    piles = ", ".join(
        f"{key.split('/')[0]} {row['median_ms']:.0f} ms"
        for key, row in resets.items()
        if key.endswith("/pile")
    )
    ratios = ", ".join(
        f"{split} {ratio:.1f}x"
        for split, ratio in section["attempt_over_single_trial"].items()
        if ratio is not None
    )
    return (
        f"clutter: 5-object pile reset (median) {piles} (goal {PILE_RESET_GOAL_MS:.0f} ms); "
        f"held attempt over a single-object trial {ratios} (goal {ATTEMPT_GOAL_RATIO:.0f}x)"
    )
