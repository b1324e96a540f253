"""The headline benchmark: grasp success in simulation for every planner, on one fixed episode set.

Methods: random poses, the antipodal heuristic, CEM over the baseline critic, CEM over the
geometry-aware critic, and any RL policies trained with ``vrgrasp rl train`` (``--rl``), each
on the same seeded episodes (`agents.evaluation.episode_set`): the 21 novel objects, the
training objects, and objects outside the 101 (pybullet_data's random objects, the duck and
the teddy). Every episode is a real VRGrasp-v0 trial; success is reported with a 95 % Wilson
interval, with the outcome reasons and the planning time per grasp.

    python benchmarks/grasp_success.py --out docs            # ~10 min on 2 cores
    python benchmarks/grasp_success.py --rl runs/rl/ppo-critic runs/rl/ppo-sim --out docs
    python benchmarks/grasp_success.py --quick               # a smoke run, ~1 min

Writes ``docs/benchmarks/grasp_success.json``, ``docs/grasp_success.md`` (the table) and
``docs/images/grasp_success.png``; prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
SETS = ("novel", "train", "kuka-test", "extra")
SET_TITLES = {
    "novel": "21 novel objects",
    "train": "training objects",
    "kuka-test": "Kuka's 100 test objects",
    "extra": "duck, teddy, mug",
}


def held_by_object(results) -> dict[str, list[int]]:
    """``{object: [episodes held, episodes]}`` over a set's episode results, sorted by object."""
    counts: dict[str, list[int]] = {}
    for r in results:
        row = counts.setdefault(r.episode.object, [0, 0])
        row[0] += int(r.success)
        row[1] += 1
    return dict(sorted(counts.items()))


def failure_split(report: dict, set_name: str, method: str) -> dict[str, int] | None:
    """A method's failed episodes on a set, split by whose failure they are.

    ``"planner"``: episodes on an object that some method of the report held at least once;
    ``"object"``: on an object no method held (too large, too flat, or a collision model
    that is not its visual mesh). Only rows with per-object counts take part (rows from
    before them have none); None for such a row itself.
    """
    rows = [r["sets"].get(set_name, {}) for r in report["methods"].values()]
    rows = [r for r in rows if "by_object" in r]
    held_somewhere = {o for r in rows for o, (held, _) in r["by_object"].items() if held}
    mine = report["methods"][method]["sets"].get(set_name)
    if mine is None or "by_object" not in mine:
        return None
    split = {"planner": 0, "object": 0}
    for obj, (held, episodes) in mine["by_object"].items():
        split["planner" if obj in held_somewhere else "object"] += episodes - held
    return split


def run_method(method: str, episode_sets: dict, progress: bool) -> dict:
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents import planners
    from agents.evaluation import run_episodes, summarize

    planner = planners.build(method)
    # An RL policy acts in its own env (its action design and observation); planners in VRGrasp-v0.
    make_env = getattr(planner, "make_env", None)
    env = make_env() if callable(make_env) else gym.make("VRGrasp-v0")
    out = {**planners.describe(method), "sets": {}}
    try:
        for name, episodes in episode_sets.items():
            start = time.perf_counter()
            results = run_episodes(env, planner, episodes, progress, desc=f"{method} {name}")
            summary = summarize(results)
            summary["by_object"] = held_by_object(results)
            summary["wall_s"] = round(time.perf_counter() - start, 1)
            out["sets"][name] = summary
            print(
                f"  {method:20s} {name:7s} {summary['success']:6.1%} "
                f"[{summary['ci95'][0]:.1%}, {summary['ci95'][1]:.1%}]  "
                f"plan {summary['plan_ms']['median']:.0f} ms",
                file=sys.stderr,
            )
    finally:
        env.close()
    return out


def _pct(summary: dict | None) -> str:
    if summary is None:
        return "-"
    low, high = summary["ci95"]
    return f"{100 * summary['success']:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def write_markdown(report: dict, path: pathlib.Path) -> None:
    sets = report["sets"]
    lines = [
        "# Grasp success in simulation",
        "",
        "Written by "
        + "; then ".join(f"`{c}`" for c in report.get("commands", [report["command"]]))
        + f" on {report['machine']}. Every episode is one "
        "VRGrasp-v0 trial (the fast protocol); the same seeded episodes for every method "
        "(`agents.evaluation.episode_set`, seed 0). Success in % with its 95 % Wilson "
        "interval; planning time is the median wall time of one `plan` call.",
        "",
        "| method | " + " | ".join(f"{SET_TITLES[s]} ({sets[s]} ep.)" for s in sets) + " | "
        "plan ms | novel: collision / empty / dropped |",
        "|---|" + "---|" * len(sets) + "---|---|",
    ]
    for row in report["methods"].values():
        novel = row["sets"].get("novel", next(iter(row["sets"].values())))
        outcomes = novel["outcomes"]
        lines.append(
            f"| {row['label']} | "
            + " | ".join(_pct(row["sets"].get(s)) for s in sets)
            + f" | {novel['plan_ms']['median']:.0f} | "
            f"{outcomes['collision']} / {outcomes['empty']} / {outcomes['dropped']} |"
        )
    lines += ["", "## Novel objects by category (%)", ""]
    categories = sorted(
        {
            c
            for row in report["methods"].values()
            for c in row["sets"].get("novel", {}).get("by_category", {})
        }
    )
    if categories:
        lines.append("| method | " + " | ".join(categories) + " |")
        lines.append("|---|" + "---|" * len(categories))
        for row in report["methods"].values():
            by = row["sets"].get("novel", {}).get("by_category", {})
            lines.append(
                f"| {row['label']} | "
                + " | ".join(
                    f"{100 * by[c]['success']:.0f}" if c in by else "-" for c in categories
                )
                + " |"
            )
    lines += [
        "",
        "## Failures by set",
        "",
        "Failed episodes as collision / empty / dropped, then split by whose failure they are: "
        "on an object some method of this table held at least once (the planner's), or on one "
        "no method held (the object's: too large or flat for the gripper, or a collision model "
        "that is not its visual mesh).",
        "",
        "| method | set | collision / empty / dropped | planner's / object's |",
        "|---|---|---|---|",
    ]
    for method, row in report["methods"].items():
        for set_name, summary in row["sets"].items():
            outcomes = summary["outcomes"]
            split = failure_split(report, set_name, method)
            whose = "-" if split is None else f"{split['planner']} / {split['object']}"
            lines.append(
                f"| {row['label']} | {SET_TITLES[set_name]} | {outcomes['collision']} / "
                f"{outcomes['empty']} / {outcomes['dropped']} | {whose} |"
            )
    budgets = [(row["label"], row["budget"]) for row in report["methods"].values() if row["budget"]]
    if budgets:
        lines += ["", "## Budgets", ""]
        lines += [f"- {label}: {json.dumps(budget)}" for label, budget in budgets]
    lines += ["", "![grasp success](images/grasp_success.png)", ""]
    path.write_text("\n".join(lines))


def plot(report: dict, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(report["methods"])
    sets = list(report["sets"])
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [3, 2]})
    width = 0.8 / len(sets)
    x = np.arange(len(methods))
    for k, name in enumerate(sets):
        # A row run on fewer sets (--update with a set's size 0) draws no bar there.
        missing = {"success": np.nan, "ci95": [np.nan, np.nan]}
        rows = [report["methods"][m]["sets"].get(name, missing) for m in methods]
        rate = np.array([100 * r["success"] for r in rows])
        err = np.array(
            [
                [rate[i] - 100 * r["ci95"][0], 100 * r["ci95"][1] - rate[i]]
                for i, r in enumerate(rows)
            ]
        ).T
        ax.bar(
            x + (k - (len(sets) - 1) / 2) * width,
            rate,
            width,
            yerr=err,
            capsize=3,
            label=SET_TITLES[name],
        )
    short = [report["methods"][m].get("short", m) for m in methods]
    ax.set_xticks(x, short, rotation=25, ha="right", fontsize=8)
    ax.set_ylabel("grasp success (%), 95 % CI")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    ax.set_title("Grasp success in VRGrasp-v0")
    bottom = np.zeros(len(methods))
    for outcome in ("success", "collision", "empty", "dropped"):
        counts = np.array(
            [
                report["methods"][m]["sets"]["novel"]["outcomes"][outcome]
                if "novel" in report["methods"][m]["sets"]
                else 0
                for m in methods
            ]
        )
        ax2.barh(x, counts, left=bottom, label=outcome)
        bottom += counts
    ax2.set_yticks(x, short, fontsize=8)
    ax2.invert_yaxis()
    ax2.set_xlabel("novel-object episodes")
    ax2.set_title("Outcomes on the novel objects")
    ax2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table_order(rows: dict) -> dict:
    """Rows in table order: the planners (`agents.planners.BENCHMARK` first), then RL policies.

    Within each group a row keeps its place, so an ``--update`` run's rows do not move the
    older ones around.
    """
    from agents.planners import BENCHMARK

    def key(item: tuple[str, dict]) -> tuple[int, int]:
        method = item[0]
        if method.startswith("rl:"):
            return (2, 0)
        return (0, BENCHMARK.index(method)) if method in BENCHMARK else (1, 0)

    return dict(sorted(rows.items(), key=key))


def merge_sets(old: dict, new: dict, parser: argparse.ArgumentParser) -> dict:
    """The report an ``--update`` run writes into: ``old`` with ``new``'s sets merged in.

    A set both have must have the same size (and the seed must match), or the rows would not
    compare. A set only ``new`` has is added (the old rows show "-" there); a set the
    benchmark no longer runs (not in `SETS`, e.g. the former ``"custom"``) is dropped from the
    report and from every old row.
    """
    clash = {s: (old["sets"][s], n) for s, n in new["sets"].items() if old["sets"].get(s, n) != n}
    if old["seed"] != new["seed"] or clash:
        parser.error(
            f"--update: the report has seed {old['seed']} and sets {old['sets']}, this run "
            f"{new['seed']} and {new['sets']} (a set may be left out with size 0)"
        )
    sets = {s: n for s, n in {**old["sets"], **new["sets"]}.items() if s in SETS}
    for row in old["methods"].values():
        row["sets"] = {s: summary for s, summary in row["sets"].items() if s in sets}
    merged = {k: v for k, v in old.items() if k != "custom_objects"}
    return {**merged, "sets": dict(sorted(sets.items(), key=lambda item: SETS.index(item[0])))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--methods",
        nargs="*",
        default=None,
        help="planners by name (agents.planners; default: agents.planners.BENCHMARK)",
    )
    parser.add_argument("--rl", nargs="*", default=[], help="RL run folders (vrgrasp rl train)")
    parser.add_argument("--novel", type=int, default=252, help="episodes on the novel objects")
    parser.add_argument("--train", type=int, default=200, help="episodes on training objects")
    parser.add_argument("--kuka", type=int, default=400, help="episodes on Kuka's test objects")
    parser.add_argument("--extra", type=int, default=24, help="episodes on duck, teddy and mug")
    parser.add_argument("--seed", type=int, default=0, help="which episode set")
    parser.add_argument("--quick", action="store_true", help="21 / 14 / 20 / 6 episodes")
    parser.add_argument("--out", default=None, help="docs folder to write the report into")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--from-json", default=None, help="re-render --out's table and plot from a report"
    )
    parser.add_argument(
        "--update",
        action="store_true",
        help="add or replace only these methods' rows in --out's report (same seed and sets)",
    )
    args = parser.parse_args(argv)
    if args.from_json:
        if not args.out:
            parser.error("--from-json needs --out")
        report = json.loads(pathlib.Path(args.from_json).read_text())
        for row in report["methods"].values():
            row.setdefault("short", row["label"])
        out = pathlib.Path(args.out)
        write_markdown(report, out / "grasp_success.md")
        plot(report, out / "images" / "grasp_success.png")
        return 0

    import torch

    torch.set_num_threads(1)
    from agents.evaluation import episode_set, evaluation_objects
    from agents.planners import BENCHMARK

    if args.quick:
        args.novel, args.train, args.kuka, args.extra = 21, 14, 20, 6
    methods = list(BENCHMARK if args.methods is None else args.methods)
    methods += [f"rl:{run}" for run in args.rl]
    sizes = {"novel": args.novel, "train": args.train, "kuka-test": args.kuka, "extra": args.extra}
    episode_sets = {
        name: episode_set(evaluation_objects(name), n, seed=args.seed)
        for name, n in sizes.items()
        if n > 0
    }
    command = "python benchmarks/grasp_success.py " + " ".join(argv or sys.argv[1:])
    report = {
        "benchmark": "grasp_success",
        "command": command.strip(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, torch 1 thread",
        "seed": args.seed,
        "sets": {name: len(episodes) for name, episodes in episode_sets.items()},
        "methods": {},
    }
    if args.update:
        if not args.out:
            parser.error("--update needs --out")
        old = json.loads((pathlib.Path(args.out) / "benchmarks" / "grasp_success.json").read_text())
        report = {**merge_sets(old, report, parser), "methods": {}}
        report["methods"] = {m: row for m, row in old["methods"].items() if m not in methods}
        earlier = [c for c in old.get("commands", [old["command"]]) if c != command.strip()]
        report["commands"] = [*earlier, command.strip()]  # a rerun's command moves to the end
    start = time.perf_counter()
    for method in methods:
        report["methods"][method] = run_method(method, episode_sets, not args.quiet)
    report["methods"] = table_order(report["methods"])
    report["wall_s"] = round(
        report.get("wall_s", 0.0) * args.update + time.perf_counter() - start, 1
    )
    if args.out:
        out = pathlib.Path(args.out)
        (out / "benchmarks").mkdir(parents=True, exist_ok=True)
        (out / "images").mkdir(parents=True, exist_ok=True)
        (out / "benchmarks" / "grasp_success.json").write_text(json.dumps(report, indent=1))
        write_markdown(report, out / "grasp_success.md")
        plot(report, out / "images" / "grasp_success.png")
    print(json.dumps(report, indent=1))
    from critic import RECOMMENDED

    rows = report["methods"]
    best = rows.get(f"cem-{RECOMMENDED}") or next(iter(rows.values()))
    first = next(iter(best["sets"]))
    print(
        f"grasp_success: {best['label']} {best['sets'][first]['success']:.1%} on "
        f"{SET_TITLES[first]} ({report['sets'][first]} episodes), plan "
        f"{best['sets'][first]['plan_ms']['median']:.0f} ms; "
        + ", ".join(
            f"{row['label']} {row['sets'][first]['success']:.1%}"
            for row in rows.values()
            if row is not best and first in row["sets"]
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
