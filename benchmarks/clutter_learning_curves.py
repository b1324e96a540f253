r"""RL in clutter: GSR and DR on validation rounds against training steps, beside CEM and VGN.

Every checkpoint of every run given (``vrgrasp rl train --design clutter-object-centric``
folders: ``checkpoints/model_N_steps.zip`` and the final ``model.zip``), and the policy a run
started from (``RLConfig.init``, at step 0), plays the same clutter validation rounds through
`agents.rl.clutter.ClutterPolicyPlanner`: 5-object rounds of the training objects (the pools
``"train"`` and ``"diverse-train"``), packed and pile, clean frames, the first ``--rounds``
seeds from 10,000 of each (pool, scene): the rounds on which ``experiments/clutter_stop.py``
chose the CEM and VGN stops, never the benchmark's. The lines beside the curves are CEM's and
VGN's records of those same rounds (``--reference``, the stop studies' records, cut at their
chosen stop exactly as `agents.clutter.RoundResult.stopped_below` does) and any shipped policy
played on them as it is (``--policy-line``), so every point and line is over the same rounds.

A checkpoint's wall-clock time is when the run's Monitor logs reached its step count. Rounds
played are cached under ``--work`` by the model file's digest, so a stopped run resumes.

    python benchmarks/clutter_learning_curves.py --runs runs/rl/ppo-clutter-s0 \
        runs/rl/ppo-clutter-s1 runs/rl/ppo-clutter-s2 --workers 2 --every 4000 \
        --policy-line qtopt-object-centric --out docs/benchmarks/clutter_learning_curves.json \
        --plot docs/images/clutter_learning_curves.png

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _machine import machine_info, recorded_command  # noqa: E402
from _report import emit  # noqa: E402

from grasp_env.files import write_json_atomic  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
POOLS = ("train", "diverse-train")
SCENES = ("packed", "pile")
SEED = 10_000
REFERENCES = {
    "cem-clutter": ROOT / "experiments" / "records" / "clutter_stop_cem-clutter.json",
    "vgn": ROOT / "experiments" / "records" / "clutter_stop_vgn.json",
}
LABELS = {"cem-clutter": "CEM clutter (its stop)", "vgn": "VGN (its threshold)"}


def validation_rounds(rounds: int, pools: tuple[str, ...] = POOLS) -> list:
    """The rounds every model plays: ``rounds`` per (pool, scene), seeds from `SEED`."""
    from agents.clutter import round_set

    return [r for pool in pools for r in round_set(SCENES, pool, rounds, seed=SEED)]


def _key(row: dict) -> tuple:
    return (row["split"], row["scene"], int(row["seed"]))


def _digest(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def play(task: tuple) -> list[dict]:
    """One model's rounds: (model file, rounds per cell, pools) -> the rounds' records."""
    path, rounds, pools = task
    import gymnasium as gym
    import torch

    import grasp_env  # noqa: F401  registers the envs
    from agents.clutter import run_rounds
    from agents.rl import load_policy
    from agents.rl.clutter import ClutterPolicyPlanner

    torch.set_num_threads(1)
    env = gym.make("VRGraspClutter-v0")
    try:
        planner = ClutterPolicyPlanner(load_policy(path))
        results = run_rounds(env, planner, validation_rounds(rounds, pools), progress=False)
    finally:
        env.close()
    return [r.to_dict() for r in results]


def _models(run: pathlib.Path, every: int = 1) -> list[tuple[int, pathlib.Path]]:
    """(steps, file) of a run's start (its init policy), checkpoints and final model.

    With ``every`` > 1 only the first model at or past each multiple of ``every`` steps (and
    the start and the last) are kept: a curve's points cost a model's rounds each.
    """
    from agents.rl.records import run_checkpoints
    from agents.rl.training import init_model_path

    record = json.loads((run / "config.json").read_text())
    found = run_checkpoints(run)
    if (run / "model.zip").is_file():
        found.append((int(record.get("timesteps", 0)), run / "model.zip"))
    init = record["config"].get("init")
    if init:
        found.append((0, init_model_path(init)))
    models = sorted({steps: path for steps, path in found}.items())
    kept, mark = [], -1
    for k, (steps, path) in enumerate(models):
        if steps == 0 or k == len(models) - 1 or steps // every > mark:
            kept.append((steps, path))
            mark = steps // every
    return kept


def _summary(rows: list[dict]) -> dict:
    from agents.clutter import RoundResult, summarize_rounds

    pooled = summarize_rounds([RoundResult.from_dict(r) for r in rows])
    out = {k: pooled[k] for k in ("gsr", "dr", "gsr_ci95", "dr_ci95")}
    out["plan_ms_median"] = pooled["plan_ms"]["median"]
    return out


def references(rounds: list, paths: dict) -> dict:
    """CEM's and VGN's summaries over ``rounds`` (clean cells), cut at their chosen stops."""
    from agents.clutter import RoundResult

    wanted = {(r.split, r.scene, r.seed) for r in rounds}
    out = {}
    for name, path in paths.items():
        record = json.loads(pathlib.Path(path).read_text())
        rows = [
            RoundResult.from_dict(row).stopped_below(record["chosen"]).to_dict()
            for cell in record["cells"]
            if cell["noise"] == "clean"
            for row in cell["rounds"]
            if _key(row) in wanted
        ]
        if len(rows) != len(wanted):
            raise SystemExit(f"{path} holds {len(rows)} of the {len(wanted)} validation rounds")
        label = LABELS.get(name, name)
        out[name] = {"label": label, "stop": record["chosen"], **_summary(rows)}
    return out


def _plot(curves: dict, refs: dict, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, rate in zip(axes, ("gsr", "dr"), strict=True):
        for n, (name, run) in enumerate(curves.items()):
            xs = [p["steps"] for p in run["curve"]]
            ys = [100.0 * p[rate] for p in run["curve"]]
            ax.plot(xs, ys, "o-", color=f"C{n % 10}", alpha=0.85, markersize=3, label=name)
        for k, ref in enumerate(refs.values()):
            ax.axhline(
                100.0 * ref[rate],
                color="k" if ref["stop"] is not None else "grey",
                linestyle=("--", ":", "-.")[k % 3],
                label=f"{ref['label']} {100 * ref[rate]:.1f} %",
            )
        ax.set_xlabel("training steps (grasp attempts)")
        ax.set_title({"gsr": "grasp success rate", "dr": "declutter rate"}[rate])
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("% on validation rounds (training objects, clean)")
    fig.suptitle("RL in clutter rounds (step 0: the policy each run starts from): one line a run")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    """Evaluate the runs' models on the validation rounds, write and print the report."""
    from multiprocessing import get_context

    from agents.rl.records import seconds_at, step_clock

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, help="run folders")
    parser.add_argument("--rounds", type=int, default=10, help="rounds per pool and scene")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument(
        "--every", type=int, default=1, help="a point per this many steps (default: every model)"
    )
    parser.add_argument("--work", default="runs/clutter-curves", help="cache of played rounds")
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--plot", default=None, help="PNG path")
    parser.add_argument(
        "--reference",
        nargs=2,
        action="append",
        metavar=("METHOD", "RECORD"),
        help="a line's stop-study record (repeatable; default: cem-clutter's and vgn's)",
    )
    parser.add_argument(
        "--policy-line",
        action="append",
        metavar="POLICY",
        help="a shipped policy (or run folder) played as it is on the same rounds, as a line "
        "(repeatable)",
    )
    parser.add_argument(
        "--pools",
        nargs="+",
        default=list(POOLS),
        choices=list(POOLS),
        help="the rounds' object pools (default both; one is quicker where diverse-train's "
        "objects are not built yet)",
    )
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.workers < 1 or args.every < 1:
        parser.error("--rounds, --workers and --every must be at least 1")
    pools = tuple(args.pools)
    runs = [pathlib.Path(r) for r in args.runs]
    for run in runs:
        if not (run / "config.json").is_file():
            parser.error(f"{run} is not a run folder (no config.json)")
    work = pathlib.Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    models = {run: _models(run, args.every) for run in runs}
    from agents.rl.training import init_model_path

    lines = {name: init_model_path(name) for name in args.policy_line or []}
    files = {path: _digest(path) for found in models.values() for _, path in found}
    files.update({path: _digest(path) for path in lines.values()})
    from grasp_env.envs.clutter_designs import TARGET_ORDER

    tag = f"{TARGET_ORDER}_{args.rounds}" + ("" if pools == POOLS else "_" + "+".join(pools))
    cached = {d: work / f"{d[:16]}_{tag}.json" for d in set(files.values())}
    # One play per distinct file not played yet.
    todo = list({d: p for p, d in files.items() if not cached[d].is_file()}.values())
    tasks = [(str(p), args.rounds, pools) for p in todo]

    def keep(path: pathlib.Path, rows: list[dict]) -> None:
        write_json_atomic(cached[files[path]], rows)
        print(f"played {path}", file=sys.stderr)

    if args.workers == 1 or len(tasks) == 1:
        for path, task in zip(todo, tasks, strict=True):
            keep(path, play(task))
    elif tasks:
        with get_context("spawn").Pool(min(args.workers, len(tasks))) as pool:
            for path, rows in zip(todo, pool.imap(play, tasks), strict=True):
                keep(path, rows)
    curves = {}
    for run, found in models.items():
        record = json.loads((run / "config.json").read_text())
        clock = step_clock(run)
        points = []
        for steps, path in found:
            rows = json.loads(cached[files[path]].read_text())
            wall = seconds_at(clock, steps) if steps else 0.0
            points.append(
                {
                    "steps": steps,
                    "wall_s": round(wall or 0.0, 1),
                    "file": path.name,
                    **_summary(rows),
                }
            )
        curves[run.name] = {
            "seed": record["config"]["seed"],
            "config": record["config"],
            "curve": points,
        }
    rounds = validation_rounds(args.rounds, pools)
    refs = references(rounds, dict(args.reference) if args.reference else REFERENCES)
    for name, path in lines.items():  # a policy played as it is, on the same rounds
        rows = json.loads(cached[files[path]].read_text())
        refs[name] = {"label": f"{name} as it is", "stop": None, **_summary(rows)}
    report = {
        "command": recorded_command(sys.argv[:1] + (sys.argv[1:] if argv is None else argv)),
        "rounds": {
            "pools": pools,
            "scenes": SCENES,
            "per_cell": args.rounds,
            "seed": SEED,
            "total": len(rounds),
            "frames": "clean",
        },
        "runs": curves,
        "references": refs,
        "machine": machine_info(None),
    }
    if args.plot:
        _plot(curves, refs, pathlib.Path(args.plot))
    emit(report, args.out)
    last = [run["curve"][-1] for run in curves.values()]
    shown = ", ".join(f"{100 * p['gsr']:.1f} / {100 * p['dr']:.1f}" for p in last)
    lines = ", ".join(
        f"{name} {100 * ref['gsr']:.1f} / {100 * ref['dr']:.1f}" for name, ref in refs.items()
    )
    print(
        f"clutter curves: {len(curves)} runs on {len(rounds)} validation rounds; last GSR / DR "
        f"% {shown}; {lines}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
