"""Episodes per second with the critic as the reward against the simulated trial.

`VRGraspCritic-v0` (``mode="critic"``) ends each episode with one critic call instead of the
grasp trial: an episode costs a reset (placement, settling, a render) and the critic. This
times random-action episodes of VRGrasp-v0 and of VRGraspCritic-v0 with each shipped critic,
in alternating rounds on one process and one torch thread, so the rows share the machine's
state. Random actions mostly miss, and a missed trial is the cheapest kind (the gripper
closes on nothing and stops early); `benchmarks/env_throughput.py` times trials that hold.

    python benchmarks/reward_throughput.py --out docs/benchmarks/reward_throughput.json

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import numpy as np
from _report import emit  # benchmarks/ is the script's folder, first on sys.path


def seconds_per_random_episode(env, episodes: int, seed: int) -> float:
    """Seconds per episode (median over the round's episodes) of random actions."""
    env.action_space.seed(seed)
    times = []
    for k in range(episodes):
        start = time.perf_counter()
        env.reset(seed=seed + k)
        env.step(env.action_space.sample())
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes per row and round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default=None, help="JSON path")
    args = parser.parse_args(argv)

    import gymnasium as gym
    import torch

    torch.set_num_threads(1)
    import agents  # noqa: F401 - registers VRGraspCritic-v0
    import grasp_env  # noqa: F401 - registers VRGrasp-v0

    envs = {
        "sim": gym.make("VRGrasp-v0"),
        "critic geometry-aware": gym.make("VRGraspCritic-v0", critic="geometry-aware"),
        "critic baseline": gym.make("VRGraspCritic-v0", critic="baseline"),
    }
    for env in envs.values():  # warm-up: object meshes cached, torch initialized
        seconds_per_random_episode(env, 5, 10_000)
    rounds: dict[str, list[float]] = {name: [] for name in envs}
    for r in range(args.rounds):
        for name, env in envs.items():
            rounds[name].append(seconds_per_random_episode(env, args.episodes, 1000 * r))
    for env in envs.values():
        env.close()
    rows = {
        name: {
            "median_episode_ms": 1000.0 * float(np.median(values)),
            "episodes_per_s": 1.0 / float(np.median(values)),
            "rounds_ms": [round(1000.0 * v, 2) for v in values],
        }
        for name, values in rounds.items()
    }
    sim = rows["sim"]["episodes_per_s"]
    for row in rows.values():
        row["vs_sim"] = row["episodes_per_s"] / sim
    report = {
        "benchmark": "reward_throughput",
        "command": "python benchmarks/reward_throughput.py " + " ".join(argv or sys.argv[1:]),
        "machine": f"{platform.machine()}, 1 process, torch 1 thread",
        "episodes_per_round": args.episodes,
        "rounds": args.rounds,
        "actions": "uniform random in the action box (mostly misses: cheap trials)",
        "rows": rows,
    }
    emit(report, args.out)
    print(
        "reward_throughput: "
        + ", ".join(f"{name} {row['episodes_per_s']:.1f} episodes/s" for name, row in rows.items())
        + " (random actions, 1 core)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
