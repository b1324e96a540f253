"""The VRGrasp-v0 episodes that `env_throughput.py` times: grasps that hold, and timed runs.

Used only by `benchmarks/env_throughput.py` (and its round loop in `_kuka_peer.py`); it
drives a `gymnasium.make("VRGrasp-v0")` env and touches nothing else. Every run function
returns per-episode times, so a caller can take medians as well as means.
"""

from __future__ import annotations

import time

import numpy as np

PERTURB_POSITION_M = 0.02
PERTURB_ANGLE_DEG = 20.0
TRIED_PER_CATEGORY = 4  # objects of one category tried before the category is left out


def benchmark_objects() -> dict[str, list[str]]:
    """Per category, the objects to try in order: the test objects, then the train objects."""
    import grasp_env

    return {
        c: grasp_env.list_objects(split="test", category=c)
        + grasp_env.list_objects(split="train", category=c)
        for c in grasp_env.CATEGORIES
    }


def world_grasp(u, grasp, index: int = 0) -> tuple:
    """Map grasp `index` of an object-frame set to the world with the current object pose.

    Args:
        u: The unwrapped VRGrasp env, its object settled.
        grasp: Object-frame grasps (a `grasp_env.grasps` set).
        index: Which grasp of the set.

    Returns:
        The action, the position and quaternion `step` decodes from it, and the world-frame
        grasp.
    """
    from grasp_env.grasps import transform_grasps

    pos, quat = u.object_pose()
    world = transform_grasps(grasp[index : index + 1], pos, quat)
    action = np.asarray(u.pose_to_action(world.positions[0], world.quaternions[0]), np.float32)
    position, quaternion = u.action_to_pose(action)
    return action, np.asarray(position), np.asarray(quaternion), world


def candidate_grasps(name: str, rng: np.random.Generator):
    """Object-frame antipodal grasps from the mesh of `name`, in the order they are tried.

    Contact pairs are sampled on the mesh (3000 samples, at most the default gripper's
    `GripperConfig.max_grasp_width` apart), four approaches
    per pair up to 90 degrees of tilt, pulled back 0-3 cm along the approach so the
    fingertips, not the palm, reach the contacts.
    """
    from grasp_env import load_mesh
    from grasp_env.grasps import antipodal_pairs, grasps_from_pairs
    from grasp_env.gripper import GripperConfig

    width = GripperConfig().max_grasp_width
    pairs = antipodal_pairs(load_mesh(name), rng, n_samples=3000, max_width=width)
    return grasps_from_pairs(
        pairs, rng, approaches_per_pair=4, max_tilt_deg=90.0, depth_offset=(-0.03, 0.0)
    )


def first_successes(u, candidates, want: int, max_tries: int) -> tuple[list, list, int]:
    """Try candidates as full trials (`u.grasp`) until `want` succeed or `max_tries` are spent.

    A candidate the action space cannot reach (its decoded pose more than 1 mm off) counts as
    tried and is not run.

    Returns:
        The indices of the successful candidates, their trials' physics steps, the number tried.
    """
    found, steps, tried = [], [], 0
    for k in range(min(len(candidates), max_tries)):
        tried += 1
        _, position, quaternion, world = world_grasp(u, candidates, k)
        if np.linalg.norm(position - world.positions[0]) > 1e-3:
            continue  # outside the action space's workspace
        result = u.grasp(position, quaternion)
        if result["success"]:
            found.append(k)
            steps.append(result["steps"])
            if len(found) >= want:
                break
    return found, steps, tried


def find_good_grasps(env, by_category, seed: int, want: int, max_tries: int, bar) -> tuple:
    """Per category, one object and object-frame grasps that succeeded as full trials.

    Warm-up, not timed. For each category the objects are tried in order (up to
    `TRIED_PER_CATEGORY`): reset on the object, then `first_successes` over its
    `candidate_grasps`. An object with no success is skipped for the next; a category with
    none is left out (the caller reports it).

    Returns:
        `good` ({object: {"category", "grasps", "tries", "steps"}}) and `skipped`
        ({object: candidates tried}).
    """
    u = env.unwrapped
    good: dict = {}
    skipped: dict = {}
    for i, (category, names) in enumerate(by_category.items()):
        for name in names[:TRIED_PER_CATEGORY]:
            rng = np.random.default_rng(seed + 7919 * i)
            env.reset(seed=seed + 100_000 + i, options={"object": name})
            candidates = candidate_grasps(name, rng)
            found, steps, tried = first_successes(u, candidates, want, max_tries)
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
    """Time n episodes of reset plus one step with a known-good grasp, cycling over objects.

    Episode `k` resets on `names[k % len(names)]` with seed `seed + k` and steps with that
    object's known-good grasp number `(k // len(names)) % len(grasps)`, mapped to the world
    with the new object pose, so the trial runs the full close-lift-shake-hold sequence.

    Returns:
        Totals (`episodes`, `seconds`, `reset_seconds`, `step_seconds`, `successes`,
        `trial_steps`) and per episode `episode_seconds` and `episode_success`.
    """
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
    return {
        "episodes": n,
        "seconds": time.perf_counter() - t_start,
        "reset_seconds": reset_s,
        "step_seconds": step_s,
        "successes": successes,
        "trial_steps": steps,
        "episode_seconds": episode_seconds,
        "episode_success": episode_success,
    }


def episodes_record(episode_seconds: list[float], outcomes: list[str]) -> dict:
    """The record of a run of timed episodes: times, success flags and outcome names."""
    return {
        "episode_seconds": episode_seconds,
        "episode_success": [o == "success" for o in outcomes],
        "outcomes": outcomes,
    }


def random_perturbation(rng: np.random.Generator) -> tuple:
    """An offset uniform in a ball of `PERTURB_POSITION_M` and a turn up to `PERTURB_ANGLE_DEG`.

    Like the dataset's augmentation: the turn is about a uniformly random axis.

    Returns:
        The offset, (3,) float, metres, and the turn, a `scipy.spatial.transform.Rotation`.
    """
    from scipy.spatial.transform import Rotation

    direction = rng.normal(size=3)
    radius = PERTURB_POSITION_M * rng.random() ** (1 / 3)
    offset = direction / np.linalg.norm(direction) * radius
    axis = rng.normal(size=3)
    turn = Rotation.from_rotvec(
        axis / np.linalg.norm(axis) * np.radians(PERTURB_ANGLE_DEG) * rng.random()
    )
    return offset, turn


def run_vrgrasp_perturbed(env, good, names, start: int, n: int, seed: int) -> dict:
    """Time n episodes whose grasp is a known-good one perturbed (a dataset-like outcome mix).

    As `run_vrgrasp_episodes` (reset seeds `seed + 950_000 + k`), but the world-frame grasp is
    moved and turned by a `random_perturbation` drawn (untimed) before the reset.

    Returns:
        An `episodes_record`.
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
        offset, turn = random_perturbation(rng)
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
    return episodes_record(episode_seconds, outcomes)


def run_vrgrasp_random(env, names, start: int, n: int, seed: int) -> dict:
    """Time n episodes with uniformly random actions (mixed outcomes), cycling over objects.

    Each action is drawn (untimed) uniform in [-1, 1]^6; the reset seeds are
    `seed + 600_000 + k`.

    Returns:
        An `episodes_record`.
    """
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
    return episodes_record(episode_seconds, outcomes)
