"""What each RL action design gives for free: random-policy success and episodes per second.

For each design of `grasp_env.envs.designs` (the full 6-DoF box of VRGrasp-v0, the
object-centric 6-DoF box and the top-down 4-DoF box around the visible object) a uniformly
random policy (`agents.rl.RandomPolicy`, reseeded with each episode's seed) acts on the 21
novel objects' episodes (`agents.evaluation.episode_set("test", 84, seed=0)`: every object at
each of the four elevations), stepping the design's own env (`agents.evaluation.run_episodes`);
success with its 95 % Wilson interval. Then random-action episodes per second (a reset and one
simulated trial, median over rounds, one process) for each design with the full and the compact
observation. ``--rl RUN ...`` adds trained runs (``vrgrasp rl train``), evaluated on the same
episodes in their own design's env, with their budget and training wall time.

    python experiments/rl_designs.py --out experiments/records/rl_designs.json --rl RUN_FOLDER

Prints the JSON and a one-line summary. The machine's load average at the start and the end is
recorded: other jobs on the cores slow the timings.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

import numpy as np

# benchmarks/ holds the helpers these studies share with the standing benchmarks.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from _machine import machine_info, recorded_command, stdout_to_stderr  # noqa: E402
from _report import emit  # noqa: E402
from reward_throughput import seconds_per_random_episode  # noqa: E402


def _random_success(design: str, episodes, progress: bool) -> dict:
    from agents.evaluation import run_episodes, summarize
    from agents.rl import RandomPolicy, RLConfig, make_env

    env = make_env(RLConfig(design=design), split="test")
    try:
        results = run_episodes(
            env, RandomPolicy(env.action_space), episodes, progress=progress, desc=design
        )
    finally:
        env.close()
    summary = summarize(results)
    return {k: summary[k] for k in ("episodes", "success", "ci95", "outcomes", "by_category")}


def _throughput(designs, episodes: int, rounds: int) -> dict:
    from agents.rl import RLConfig, make_env

    envs = {
        (d, o): make_env(RLConfig(design=d, observation=o))
        for d in designs
        for o in ("full", "compact")
    }
    try:
        for env in envs.values():  # warm-up: meshes cached
            seconds_per_random_episode(env, 3, 10_000)
        times: dict = {key: [] for key in envs}
        for r in range(rounds):  # alternating rows, so they share the machine's state
            for key, env in envs.items():
                times[key].append(seconds_per_random_episode(env, episodes, 1000 * r))
    finally:
        for env in envs.values():
            env.close()
    return {
        design: {
            observation: round(1.0 / float(np.median(times[(design, observation)])), 2)
            for observation in ("full", "compact")
        }
        for design in designs
    }


def _trained(run: str, episodes, progress: bool) -> dict:
    import gymnasium as gym

    from agents.evaluation import run_episodes, summarize
    from agents.rl import load_policy

    policy = load_policy(run)
    record = json.loads((pathlib.Path(run) / "config.json").read_text())
    config = policy.config
    if (config.design, config.observation) == ("full", "full"):
        env = gym.make("VRGrasp-v0")  # as vrgrasp rl eval does
    else:
        env = policy.make_env(split="test")
    try:
        results = run_episodes(
            env, policy, episodes, progress=progress, desc=pathlib.Path(run).name
        )
    finally:
        env.close()
    summary = summarize(results)
    return {
        "config": record.get("config"),
        "algorithm": record.get("algorithm", {}).get("name"),
        "timesteps": record.get("timesteps"),
        "train_wall_s": record.get("wall_s"),
        "train_episodes_per_s": record.get("episodes_per_s"),
        "train_mean_reward_last_100": record.get("mean_reward_last_100"),
        **{k: summary[k] for k in ("episodes", "success", "ci95", "outcomes", "by_category")},
    }


def _percent(row: dict) -> str:
    low, high = row["ci95"]
    return f"{100 * row['success']:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=84, help="novel episodes per design")
    parser.add_argument("--timing-episodes", type=int, default=100, help="per row and round")
    parser.add_argument("--rounds", type=int, default=3, help="timing rounds")
    parser.add_argument("--rl", nargs="*", default=[], help="trained run folders to evaluate")
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv

    import torch

    torch.set_num_threads(1)
    from agents.evaluation import episode_set
    from grasp_env.envs.designs import ACTION_BOXES, DESIGN_IDS, DESIGNS

    load_start = os.getloadavg()
    episodes = episode_set("test", args.episodes, seed=0)
    with stdout_to_stderr():  # pybullet prints on stdout
        randoms = {d: _random_success(d, episodes, not args.quiet) for d in DESIGNS}
        rates = _throughput(DESIGNS, args.timing_episodes, args.rounds)
        trained = {run: _trained(run, episodes, not args.quiet) for run in args.rl}
    report = {
        "benchmark": "rl_designs",
        "command": recorded_command(["experiments/rl_designs.py", *argv]),
        "machine": machine_info(None),
        "load_average_1_5_15min": {
            "start": [round(x, 2) for x in load_start],
            "end": [round(x, 2) for x in os.getloadavg()],
        },
        "episodes": f'episode_set("test", {args.episodes}, seed=0): the 21 novel objects',
        "random_policy": "uniform in the design's action box, reseeded with each episode's seed",
        "timing": (
            f"median seconds of a reset and one random-action trial, {args.timing_episodes} "
            f"episodes x {args.rounds} rounds per row, one process, simulated reward"
        ),
        "designs": {
            design: {
                "env_id": DESIGN_IDS[design],
                "action_box": list(ACTION_BOXES[design]),
                "random": randoms[design],
                "episodes_per_s": rates[design],
            }
            for design in DESIGNS
        },
        "trained": trained,
    }
    emit(report, args.out)
    parts = [
        f"{d} random {_percent(randoms[d])}, {rates[d]['full']:.0f} / "
        f"{rates[d]['compact']:.0f} episodes/s (full / compact obs)"
        for d in DESIGNS
    ]
    parts += [f"{pathlib.Path(run).name} {_percent(row)}" for run, row in trained.items()]
    print(f"rl_designs ({args.episodes} novel episodes): " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
