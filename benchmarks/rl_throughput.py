"""Episodes per second of RL's vector envs: each action design, both rewards, 1 and 2 workers.

For each design and the observation it trains on (``full``/``full``, ``object-centric``/
``heightmap``, ``top-down``/``heightmap``, ``top-down``/``compact``) and each worker count,
the benchmark builds these vector envs and times random-action episodes through them, in
interleaved rounds (so the rows of a group share the machine's load):

| row | vector env | reward |
|---|---|---|
| ``sim sb3`` | `agents.rl.make_vec_env` (`SubprocVecEnv`) | the trial |
| ``sim gym-async`` | ``gym.make_vec(id, n, vectorization_mode="async")`` | the trial |
| ``critic sb3 per-env`` | `agents.rl.make_vec_env(..., batch_critic=False)` | a critic per env |
| ``critic sb3 batched`` | `agents.rl.make_vec_env` (`BatchedCriticReward`) | one, batched |
| ``critic gym-async`` | ``gym.make_vec("VRGraspCritic-v0", ..., wrappers=[design])`` | per env |
| ``sim 1-process``, ``critic 1-process`` | none: `agents.rl.make_env` in this process | |

(the 1-process rows only in the groups of one worker). An episode is a reset and one step
with a uniformly random action (mostly misses: a missed trial is cheap, see
`benchmarks/reward_throughput.py`). Per row and round: the episodes ended over a fixed number
of vector steps divided by their wall time; a few steps of warm-up first, untimed; the figure
is the median over the rounds. Gymnasium's async env autoresets in the same step
(``AutoresetMode.SAME_STEP``, as SB3's vector envs do), with workers started by
``forkserver`` (`agents.rl.START_METHOD`). Torch runs on one thread in every process. The
load average is recorded at the start and end of the run and of each group: the machine is
shared, so compare rows within a group.

    python benchmarks/rl_throughput.py --out docs/benchmarks/rl_throughput.json
    python benchmarks/rl_throughput.py --quick        # a smoke test, tiny counts

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
from _machine import machine_info, progress_bar, recorded_command, stdout_to_stderr
from _report import emit  # benchmarks/ is the script's folder, first on sys.path
from reward_throughput import seconds_per_random_episode

COMBOS: tuple[tuple[str, str], ...] = (
    ("full", "full"),
    ("object-centric", "heightmap"),
    ("top-down", "heightmap"),
    ("top-down", "compact"),
)
"""(design, observation) pairs timed: each design with the observation it trains on."""
ROWS: tuple[str, ...] = (
    "sim sb3",
    "sim gym-async",
    "critic sb3 per-env",
    "critic sb3 batched",
    "critic gym-async",
)
SINGLE_ROWS: tuple[str, ...] = ("sim 1-process", "critic 1-process")


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (empty where the platform has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on Linux
        return []


# -- the vector envs -------------------------------------------------------------------------
class _Timed:
    """One row's env and how to step it: ``step() -> episodes ended``."""

    def __init__(self, env, step: Callable[[], int], close: Callable[[], None]) -> None:
        self.env, self.step, self.close = env, step, close


def _sb3(config, batch_critic: bool, seed: int) -> _Timed:
    from agents.rl import make_vec_env

    venv = make_vec_env(config, batch_critic=batch_critic)
    venv.reset()
    venv.action_space.seed(seed)
    n = venv.num_envs

    def step() -> int:
        actions = np.stack([venv.action_space.sample() for _ in range(n)])
        return int(np.sum(venv.step(actions)[2]))

    return _Timed(venv, step, venv.close)


def _one_torch_thread(env):
    """A gym.make_vec wrapper that only sets torch to one thread in the env's process.

    As `agents.rl.make_vec_env` does: with torch's default (a thread per core) a critic in
    each of several processes on a shared machine runs many times slower.
    """
    import torch

    torch.set_num_threads(1)
    return env


def _gym_async(config, seed: int) -> _Timed:
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    from agents.rl import START_METHOD
    from grasp_env.envs.designs import DESIGN_IDS, wrap

    vector = {"context": START_METHOD, "autoreset_mode": AutoresetMode.SAME_STEP}
    if config.reward == "critic":
        envs = gym.make_vec(
            "VRGraspCritic-v0",
            config.n_envs,
            vectorization_mode="async",
            vector_kwargs=vector,
            wrappers=[
                _one_torch_thread,
                functools.partial(wrap, design=config.design, observation=config.observation),
            ],
            critic=config.critic,
            split=config.split,
        )
    else:
        kwargs = {} if config.design == "full" else {"observation": config.observation}
        envs = gym.make_vec(
            DESIGN_IDS[config.design],
            config.n_envs,
            vectorization_mode="async",
            vector_kwargs=vector,
            split=config.split,
            **kwargs,
        )
    envs.reset(seed=seed)
    envs.action_space.seed(seed)

    def step() -> int:
        _, _, terminated, truncated, _ = envs.step(envs.action_space.sample())
        return int(np.sum(terminated | truncated))

    return _Timed(envs, step, envs.close)


def _one_process(config, seed: int) -> _Timed:
    from agents.rl import make_env

    env = make_env(config)
    counter = iter(range(10**9))

    def step() -> int:
        seconds_per_random_episode(env, 1, seed + 1000 * next(counter))
        return 1

    return _Timed(env, step, env.close)


def build_rows(design: str, observation: str, workers: int, args) -> dict[str, _Timed]:
    """The group's rows (`ROWS`, and `SINGLE_ROWS` for one worker), built and reset."""
    from agents.rl import RLConfig

    sim = RLConfig(design=design, observation=observation, n_envs=workers, seed=args.seed)
    critic = RLConfig(
        reward="critic",
        critic=args.critic,
        design=design,
        observation=observation,
        n_envs=workers,
        seed=args.seed,
    )
    makers: dict[str, Callable[[], _Timed]] = {
        "sim sb3": lambda: _sb3(sim, True, args.seed),
        "sim gym-async": lambda: _gym_async(sim, args.seed),
        "critic sb3 per-env": lambda: _sb3(critic, False, args.seed),
        "critic sb3 batched": lambda: _sb3(critic, True, args.seed),
        "critic gym-async": lambda: _gym_async(critic, args.seed),
    }
    if workers == 1:
        makers["sim 1-process"] = lambda: _one_process(sim, args.seed)
        makers["critic 1-process"] = lambda: _one_process(critic, args.seed)
    rows: dict[str, _Timed] = {}
    try:
        for name, make in makers.items():
            rows[name] = make()
    except BaseException:
        for row in rows.values():
            row.close()
        raise
    return rows


# -- timing ----------------------------------------------------------------------------------
def episodes_per_s(row: _Timed, steps: int) -> tuple[float, int]:
    """(episodes per second, episodes) over ``steps`` vector steps of random actions."""
    start = time.perf_counter()
    episodes = sum(row.step() for _ in range(steps))
    return episodes / (time.perf_counter() - start), episodes


def time_group(design: str, observation: str, workers: int, args, bar) -> dict:
    """One group's rows in interleaved rounds: the median episodes/s of each, and the load."""
    load_start = load_average()
    built = time.perf_counter()
    rows = build_rows(design, observation, workers, args)
    build_s = time.perf_counter() - built
    try:
        for row in rows.values():
            for _ in range(args.warmup):
                row.step()
        rounds: dict[str, list[float]] = {name: [] for name in rows}
        counts: dict[str, int] = dict.fromkeys(rows, 0)
        for _ in range(args.rounds):
            for name, row in rows.items():
                steps = args.episodes if name in SINGLE_ROWS else math.ceil(args.episodes / workers)
                rate, episodes = episodes_per_s(row, steps)
                rounds[name].append(rate)
                counts[name] += episodes
                if bar is not None:
                    bar.update(1)
    finally:
        for row in rows.values():
            row.close()
    table = {
        name: {
            "episodes_per_s": round(statistics.median(values), 2),
            "rounds_episodes_per_s": [round(v, 2) for v in values],
            "episodes": counts[name],
        }
        for name, values in rounds.items()
    }
    per_env = table["critic sb3 per-env"]["episodes_per_s"]
    return {
        "design": design,
        "observation": observation,
        "workers": workers,
        "rows": table,
        "batched_over_per_env": round(table["critic sb3 batched"]["episodes_per_s"] / per_env, 2),
        "batched_over_sim": round(
            table["critic sb3 batched"]["episodes_per_s"] / table["sim sb3"]["episodes_per_s"], 2
        ),
        "build_s": round(build_s, 1),
        "load_average": {"start": load_start, "end": load_average()},
    }


# -- why the critic costs what it costs ------------------------------------------------------
def critic_encoding(args, batches: tuple[int, ...] = (1, 2, 4, 8)) -> dict:
    """The critic's image encoding per observation at batch sizes ``batches`` (one thread).

    Milliseconds per observation of `critic.GraspCritic.encode_many` (median over the rounds)
    and how many of the networks' convolutions ran through torch's slow reference kernels
    (``aten::slow_conv3d_forward``, ``aten::slow_conv_transpose3d``) rather than oneDNN in one
    encoding, from torch's profiler.
    """
    import gymnasium as gym
    from torch.profiler import profile

    import critic
    import grasp_env  # noqa: F401 - registers VRGrasp-v0

    scorer = critic.load(args.critic)
    env = gym.make("VRGrasp-v0")
    observations = [env.reset(seed=args.seed + k)[0] for k in range(max(batches))]
    env.close()
    repeats = 2 if args.quick else 8
    out = {}
    for size in batches:
        batch = observations[:size]
        scorer.encode_many(batch)  # warm-up
        times = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            for _ in range(repeats):
                scorer.encode_many(batch)
            times.append((time.perf_counter() - start) / repeats / size)
        with profile() as prof:
            scorer.encode_many(batch)
        slow = sum(
            e.count
            for e in prof.key_averages()
            if e.key in ("aten::slow_conv3d_forward", "aten::slow_conv_transpose3d")
        )
        out[str(size)] = {
            "ms_per_observation": round(1000.0 * statistics.median(times), 2),
            "slow_kernel_convolutions": int(slow),
        }
    return {"critic": args.critic, "torch_threads": 1, "batch": out}


# -- main ------------------------------------------------------------------------------------
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line (see `--help`); `--quick` overrides the counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--episodes", type=int, default=48, help="episodes per row and round (default 48)")
    add("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    add("--warmup", type=int, default=3, help="untimed vector steps per row first (default 3)")
    add("--workers", type=int, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    add(
        "--designs",
        nargs="+",
        default=[f"{d}/{o}" for d, o in COMBOS],
        help="design/observation pairs (default: all four)",
    )
    add("--critic", default="geometry-aware", help="the critic reward's critic")
    add("--seed", type=int, default=0)
    add("--out", default=None, help="also write the JSON to this path")
    add("--quick", action="store_true", help="tiny counts, a smoke test")
    add("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.quick:
        args.episodes, args.rounds, args.warmup = 4, 1, 1
    combos = []
    for pair in args.designs:
        design, _, observation = pair.partition("/")
        if (design, observation) not in COMBOS:
            parser.error(f"--designs takes pairs of {[f'{d}/{o}' for d, o in COMBOS]}, got {pair}")
        combos.append((design, observation))
    args.combos = combos
    if any(w < 1 for w in args.workers) or args.episodes < 1 or args.rounds < 1:
        parser.error("--workers, --episodes and --rounds must be positive")
    return args


def summary_line(report: dict) -> str:
    """The human line: the batched critic's gain and where it stands against physics."""
    parts = []
    for workers in report["config"]["workers"]:
        groups = [g for g in report["groups"] if g["workers"] == workers]
        gains = [g["batched_over_per_env"] for g in groups]
        batched = [g["rows"]["critic sb3 batched"]["episodes_per_s"] for g in groups]
        per_env = [g["rows"]["critic sb3 per-env"]["episodes_per_s"] for g in groups]
        sim = [g["rows"]["sim sb3"]["episodes_per_s"] for g in groups]
        parts.append(
            f"{workers} worker(s): critic batched {min(batched):.0f}-{max(batched):.0f} vs "
            f"per-env {min(per_env):.0f}-{max(per_env):.0f} episodes/s "
            f"(x{min(gains):.2f}-{max(gains):.2f}), sim {min(sim):.0f}-{max(sim):.0f}"
        )
    load = report["load_average"]
    encode = report["critic_encoding"]["batch"]
    parts.append(
        "critic encoding "
        + ", ".join(f"B={b} {row['ms_per_observation']:.1f}" for b, row in encode.items())
        + " ms/observation"
    )
    return (
        "rl_throughput: "
        + "; ".join(parts)
        + f" (random actions, load {load['start'][:1]} -> {load['end'][:1]})"
    )


def measure(args: argparse.Namespace, argv: list[str] | None) -> dict:
    """Every group in turn; the report."""
    import torch

    torch.set_num_threads(1)
    load_start = load_average()
    started = time.perf_counter()
    groups_n = len(args.combos) * len(args.workers)
    total = args.rounds * sum(len(ROWS) + (2 if w == 1 else 0) for w in args.workers)
    bar = progress_bar(total * len(args.combos), "rl_throughput", not args.no_progress)
    encoding = critic_encoding(args)
    groups = []
    for design, observation in args.combos:
        for workers in args.workers:
            groups.append(time_group(design, observation, workers, args, bar))
    if bar is not None:
        bar.close()
    return {
        "benchmark": "rl_throughput",
        "command": recorded_command(sys.argv[:1] + (sys.argv[1:] if argv is None else argv)),
        "machine": {**machine_info(None), "torch_threads": 1},
        "load_average": {"start": load_start, "end": load_average()},
        "wall_s": round(time.perf_counter() - started, 1),
        "config": {
            "episodes_per_round": args.episodes,
            "rounds": args.rounds,
            "warmup_steps": args.warmup,
            "workers": args.workers,
            "designs": [f"{d}/{o}" for d, o in args.combos],
            "critic": args.critic,
            "seed": args.seed,
            "quick": bool(args.quick),
            "groups": groups_n,
            "actions": "uniform random in the design's action box",
        },
        "critic_encoding": encoding,
        "groups": groups,
    }


def main(argv: list[str] | None = None) -> int:
    """Measure, then write and print the JSON (`_report.emit`) and print the summary."""
    args = parse_args(argv)
    with stdout_to_stderr():
        report = measure(args, argv)
    emit(report, args.out)
    print(summary_line(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
