"""CEM with the shipped critic plans the same pose in any process, whatever torch's thread count.

The benchmark, the demo and a user's script plan in their own processes, often with another
number of torch threads than the tests (the benchmark pins one). A plan must not depend on
either: two spawned processes (fresh interpreters, nothing inherited), one with one torch thread
and one with two, plan on the same real VRGrasp-v0 observation with the shipped generalist and
must return the same pose byte for byte, and the same as this process.
"""

import multiprocessing

import numpy as np
import pytest

pytest.importorskip("torch")

EPISODE = {"seed": 0, "options": {"object": "bottle_00", "elevation": 30}}


def _observation() -> dict:
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers VRGrasp-v0

    env = gym.make("VRGrasp-v0")
    try:
        obs, _ = env.reset(**EPISODE)
    finally:
        env.close()
    return obs


def _plan(threads: int, obs: dict) -> tuple[int, bytes, bytes]:
    """In a spawned process: plan with cem-generalist on torch `threads`; the pose's bytes."""
    import torch

    torch.set_num_threads(threads)
    from agents import planners

    planner = planners.build("cem-generalist", seed=0)
    planner.reseed(EPISODE["seed"])
    result = planner.search(obs)
    scores = np.concatenate([it.scores for it in result.history] + [result.robust.scores.ravel()])
    return torch.get_num_threads(), result.pose.tobytes(), scores.tobytes()


def test_plans_agree_byte_for_byte_across_processes_and_thread_counts():
    from critic.shipped import weights_dir

    if not (weights_dir() / "generalist.pt").is_file():
        pytest.skip("the shipped generalist's weights are not in this checkout")
    obs = _observation()
    context = multiprocessing.get_context("spawn")
    with context.Pool(2) as pool:
        one, two = pool.starmap(_plan, [(1, obs), (2, obs)])
    assert (one[0], two[0]) == (1, 2)  # each process ran with the thread count it was given
    pose = np.frombuffer(one[1])
    assert pose.shape == (7,) and np.all(np.isfinite(pose))
    assert abs(np.linalg.norm(pose[3:]) - 1.0) < 1e-9
    assert one[2] == two[2], "the critic's scores differ between 1 and 2 torch threads"
    assert one[1] == two[1], "the plans differ between 1 and 2 torch threads"
    # and the same as in this process, whatever its thread count
    assert _plan_here(obs) == one[1]


def _plan_here(obs: dict) -> bytes:
    import torch

    threads = torch.get_num_threads()
    try:
        return _plan(threads, obs)[1]
    finally:
        torch.set_num_threads(threads)
