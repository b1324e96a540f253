r"""RL learning curves: success on the novel objects against episodes and wall-clock time.

Every checkpoint of every run given (``vrgrasp rl train`` folders:
``checkpoints/model_N_steps.zip`` and the final ``model.zip``) is evaluated in its own design's
env on the novel objects' episodes (``agents.evaluation.episode_set("test", EPISODES,
seed=0)``, success with its 95 % Wilson interval). Each run's headline model (its last, or with
``--budget ALGO=N`` its checkpoint at N episodes, so that seeds compare at one budget and a run
stopped after it still counts) is also evaluated on the grasp-success benchmark's novel set
(``episode_set("test", 252, seed=0)``), so its figure stands beside the planners' rows. A
checkpoint's wall-clock time is when the run's Monitor logs (``monitor/*.monitor.csv``)
reached its episode count. Runs that differ only in their seed form one agent: its headline
success is given per seed, as the mean, the standard deviation and the range.

The plot (``--plot``) draws each agent against episodes and against minutes, with the
planners' success on the same 252 episodes from the grasp-success benchmark's JSON
(``--reference``: CEM with the recommended critic and the antipodal heuristic) as lines.

    python benchmarks/rl_learning_curves.py --runs runs/rl/qtopt-top-down-s0 ... \
        --out docs/benchmarks/rl_learning_curves.json --plot docs/images/rl_learning_curves.png

Prints the JSON and a one-line summary. Wall-clock times are those of the training runs; they
depend on what else ran on the cores (the runs' own records say).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import sys
from collections import defaultdict

import numpy as np
from _machine import machine_info, recorded_command, stdout_to_stderr
from _report import emit  # benchmarks/ is the script's folder, first on sys.path

from grasp_env.files import write_json_atomic

REFERENCE_METHODS = {
    "cem-geometry-aware-refined": "CEM + geometry-aware-refined critic",
    "antipodal": "antipodal heuristic",
}
"""The planners drawn as lines, from the grasp-success benchmark's JSON."""


def _checkpoints(run: pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    """(steps, file) of a run's checkpoints and its final model, by steps."""
    from agents.rl.records import run_checkpoints

    found = run_checkpoints(run)
    record = json.loads((run / "config.json").read_text())
    if (run / "model.zip").is_file():  # a finished run's last model
        found.append((int(record.get("timesteps", 0)), run / "model.zip"))
    return sorted(set(found))


def _evaluate(path: pathlib.Path, episodes, progress: bool, cache: pathlib.Path | None) -> dict:
    """A model's success on ``episodes``, from ``cache`` when this file met these episodes.

    The cache (``--cache``) names an evaluation by the model file's bytes and the episodes
    (sha256), so a retrained or changed file is evaluated afresh.
    """
    key = hashlib.sha256(path.read_bytes() + repr(tuple(episodes)).encode()).hexdigest()
    cached = None if cache is None else cache / f"{key}.json"
    if cached is not None and cached.is_file():
        return json.loads(cached.read_text())
    row = _run_model(path, episodes, progress)
    if cached is not None:
        write_json_atomic(cached, row)
    return row


def _run_model(path: pathlib.Path, episodes, progress: bool) -> dict:
    from agents.evaluation import run_episodes, summarize
    from agents.rl import load_policy

    policy = load_policy(path)
    env = policy.make_env(split="test")
    try:
        results = run_episodes(env, policy, episodes, progress=progress, desc=path.name)
    finally:
        env.close()
    summary = summarize(results)
    plan_ms = 1000.0 * np.median([r.plan_s for r in results])
    return {
        **{k: summary[k] for k in ("episodes", "success", "ci95", "outcomes", "by_category")},
        "plan_ms_median": round(float(plan_ms), 2),
    }


def _agent(record: dict) -> str:
    """The agent a run is a seed of: algorithm, reward, design, observation, features."""
    config = record["config"]
    agent = f"{config['algo']}-{config['reward']}-{config['design']}-{config['observation']}"
    features = config.get("features", "grasp")  # runs from before RLConfig.features: grasp
    return agent if features == "grasp" else f"{agent}-{features}"


def _model_at(run: pathlib.Path, budget: int | None) -> tuple[int, pathlib.Path]:
    """(steps, file) of the model the headline evaluates: at ``budget`` steps, else the last."""
    found = _checkpoints(run)
    if not found:
        raise ValueError(f"{run} has no model.zip and no checkpoint")
    if budget is None:
        return found[-1]
    at = [item for item in found if item[0] == budget]
    if not at:
        raise ValueError(f"{run} has no model at {budget} steps: {[n for n, _ in found]}")
    return at[-1]


def _curve(
    run: pathlib.Path,
    episodes,
    final_episodes,
    budgets: dict,
    progress: bool,
    cache: pathlib.Path | None,
) -> dict:
    record = json.loads((run / "config.json").read_text())
    budget = budgets.get(record["config"]["algo"])
    from agents.rl.records import episode_clock, seconds_at

    clock = episode_clock(run)
    points = []
    for steps, path in _checkpoints(run):
        row = _evaluate(path, episodes, progress, cache)
        ended = seconds_at(clock, steps) or 0.0
        points.append(
            {**row, "train_episodes": steps, "wall_s": round(ended, 1), "file": path.name}
        )
    steps, path = _model_at(run, budget)
    return {
        "agent": _agent(record),
        "seed": record["config"]["seed"],
        "config": record["config"],
        "train_wall_s": record.get("wall_s"),
        "timesteps": record.get("timesteps"),
        "finished": (run / "model.zip").is_file(),
        "curve": points,
        "headline": {
            "train_episodes": steps,
            "file": path.name,
            **_evaluate(path, final_episodes, progress, cache),
        },
    }


def _agents(curves: dict) -> dict:
    grouped = defaultdict(list)
    for run, row in curves.items():
        grouped[row["agent"]].append((run, row))
    out = {}
    for agent, rows in grouped.items():
        finals = np.array([r["headline"]["success"] for _, r in rows])
        out[agent] = {
            "runs": [run for run, _ in rows],
            "seeds": [r["seed"] for _, r in rows],
            "episodes": sorted({r["headline"]["train_episodes"] for _, r in rows}),
            "success_by_seed": [float(v) for v in finals],
            "success_mean": float(finals.mean()),
            "success_std": float(finals.std(ddof=1)) if len(finals) > 1 else 0.0,
            "success_min": float(finals.min()),
            "success_max": float(finals.max()),
        }
    return out


def _references(path: pathlib.Path) -> dict:
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    out = {}
    for method, label in REFERENCE_METHODS.items():
        novel = data.get("methods", {}).get(method, {}).get("sets", {}).get("novel")
        if novel:
            out[method] = {"label": label, "success": novel["success"], "ci95": novel["ci95"]}
    return out


def _plot(curves: dict, references: dict, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    agents = sorted({row["agent"] for row in curves.values()})
    for k, agent in enumerate(agents):
        colour = colours[k % len(colours)]
        for n, row in enumerate(r for r in curves.values() if r["agent"] == agent):
            xs = [p["train_episodes"] for p in row["curve"]]
            ts = [p["wall_s"] / 60.0 for p in row["curve"]]
            ys = [100.0 * p["success"] for p in row["curve"]]
            label = agent if n == 0 else None
            axes[0].plot(xs, ys, "o-", color=colour, alpha=0.8, label=label, markersize=3)
            axes[1].plot(ts, ys, "o-", color=colour, alpha=0.8, markersize=3)
    for k, ref in enumerate(references.values()):
        for ax in axes:
            ax.axhline(
                100.0 * ref["success"],
                color="k",
                linestyle=("--", ":")[k % 2],
                label=f"{ref['label']} ({100 * ref['success']:.1f} %)" if ax is axes[0] else None,
            )
    axes[0].set_xlabel("training episodes")
    axes[1].set_xlabel("training wall-clock, minutes (2 cores)")
    axes[0].set_ylabel("success on the 21 novel objects, %")
    for ax in axes:
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("RL agents on VRGrasp: one line per seed")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, help="run folders")
    parser.add_argument("--episodes", type=int, default=84, help="novel episodes per checkpoint")
    parser.add_argument(
        "--final-episodes", type=int, default=252, help="for each run's headline model"
    )
    parser.add_argument(
        "--budget",
        nargs="*",
        default=[],
        metavar="ALGO=N",
        help="the headline model of an algorithm's runs: their checkpoint at N episodes "
        "(default: each run's last), e.g. --budget qtopt=10000",
    )
    parser.add_argument(
        "--reference",
        default="docs/benchmarks/grasp_success.json",
        help="the grasp-success benchmark's JSON (the planners' lines)",
    )
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--plot", default=None, help="PNG path")
    parser.add_argument(
        "--cache",
        default="runs/rl/eval_cache",
        help="folder of finished evaluations, reused when the same file meets the same episodes "
        "(default runs/rl/eval_cache; '' for none)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv

    import torch

    torch.set_num_threads(1)
    from agents.evaluation import episode_set

    cache = pathlib.Path(args.cache) if args.cache else None
    budgets = {}
    for item in args.budget:
        algo, sep, steps = item.partition("=")
        if not sep or not steps.isdigit():
            parser.error(f"--budget takes ALGO=N, got {item!r}")
        budgets[algo] = int(steps)
    episodes = episode_set("test", args.episodes, seed=0)
    final_episodes = episode_set("test", args.final_episodes, seed=0)
    with stdout_to_stderr():  # pybullet prints on stdout
        curves = {
            run: _curve(pathlib.Path(run), episodes, final_episodes, budgets, not args.quiet, cache)
            for run in args.runs
        }
    references = _references(pathlib.Path(args.reference))
    report = {
        "benchmark": "rl_learning_curves",
        "command": recorded_command(["benchmarks/rl_learning_curves.py", *argv]),
        "machine": machine_info(None),
        "checkpoint_episodes": f'episode_set("test", {args.episodes}, seed=0)',
        "final_episodes": f'episode_set("test", {args.final_episodes}, seed=0)',
        "references": references,
        "agents": _agents(curves),
        "runs": curves,
    }
    if args.plot:
        _plot(curves, references, pathlib.Path(args.plot))
    emit(report, args.out)
    parts = [
        f"{agent} {100 * row['success_mean']:.1f} % (sd {100 * row['success_std']:.1f}, "
        f"{len(row['seeds'])} seed(s), {'/'.join(map(str, row['episodes']))} episodes)"
        for agent, row in report["agents"].items()
    ]
    print(f"rl_learning_curves ({args.final_episodes} novel episodes): " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
