"""The clutter-removal benchmark: GSR and DR of every method on the same seeded rounds.

Each method plays the same rounds of `VRGraspClutter-v0` (`agents.clutter.round_set`: for each
object set, `--rounds` rounds of 5 objects per scene type, seeds 0, 1, ...), on clean frames
and with the default depth noise (`grasp_env.depth_noise.DepthNoise()`, as GIGA measures on
noisy depth). A round ends when the table is clear, after 2 failed attempts in a row (VGN's
rule), or at the attempt cap. Reported per cell (method x set x noise x scene): GSR (successes
/ attempts) and DR (cleared / placed), pooled and as a mean over rounds with a 95 % interval,
outcomes by kind, how rounds ended, plan time; and round-by-round sign tests between methods
(`agents.clutter.paired_rounds`). Every round's record is kept in the JSON.

Methods (`METHODS`):
- ``random``: random poses near the scene's visible points (`agents.planners` "random").
- ``antipodal``: the antipodal heuristic on the scene's points (every object under the mask).
- ``cem-generalist``: CEM with the shipped generalist critic as it is, its grid placed on the
  visible object nearest the workspace centre (`agents.clutter.TargetedPlanner`).
- ``cem-clutter``: CEM over the whole scene (`agents.planners` "cem-clutter",
  `agents.clutter_cem.SceneCEMPlanner`): proposals on every visible object, the recommended
  critic's grid over the workspace, its stop threshold chosen on validation scenes.
- ``vgn``: the VGN peer trained on the clutter dataset (`agents.planners` "vgn", `agents.vgn`),
  its threshold chosen on validation scenes.
- ``ppo-clutter``: the shipped PPO policy trained in clutter rounds (`agents.planners`
  "ppo-clutter", `agents.rl.clutter.ClutterPolicyPlanner`): one visible object per attempt.

    python benchmarks/clutter.py --out docs --workers 2 --pictures  # the full measurement
    python benchmarks/clutter.py --quick                         # a smoke run, ~1 min

Each (method, set, noise) cell is checkpointed under ``--work`` (default ``runs/clutter``) as it
finishes, so a stopped run resumes where it was. Writes ``docs/benchmarks/clutter.json`` and
``docs/clutter_results.md`` with its figure of outcomes (``docs/images/clutter_outcomes.png``);
prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _machine import machine_info, recorded_command  # noqa: E402
from _report import emit  # noqa: E402

from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
SETS = {"novel": "test", "kuka-test": "kuka-test", "families-test": "families-test"}
SET_TITLES = {
    "novel": "The 21 novel tableware objects",
    "kuka-test": "Kuka's 100 test objects",
    "families-test": "The diverse-test families' 85 objects",
}
SCENES = ("packed", "pile")
NOISES = ("clean", "noisy")
METHODS = ("random", "antipodal", "cem-generalist", "cem-clutter", "vgn", "ppo-clutter")
PAIRS = (
    ("cem-clutter", "antipodal"),
    ("cem-clutter", "vgn"),
    ("cem-clutter", "cem-generalist"),
    ("cem-clutter", "ppo-clutter"),
    ("vgn", "antipodal"),
    ("ppo-clutter", "antipodal"),
    ("ppo-clutter", "vgn"),
    ("ppo-clutter", "cem-clutter"),  # the other tail: where PPO clears more
    ("cem-generalist", "antipodal"),
    ("antipodal", "random"),
)
MEASURE = "python benchmarks/clutter.py --out docs --workers 2"


def make_planner(method: str, seed: int):
    """The clutter planner of a method (see the module docstring)."""
    from agents import planners
    from agents.clutter import ScenePlanner, TargetedPlanner

    if method == "random":
        return ScenePlanner(planners.build("random", seed=seed))
    if method == "antipodal":
        return ScenePlanner(planners.build("antipodal", seed=seed))
    if method == "cem-generalist":
        return TargetedPlanner(planners.build("cem-generalist", seed=seed))
    if method in ("cem-clutter", "vgn", "ppo-clutter"):  # they read the whole frame
        return planners.build(method, seed=seed)
    raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")


def run_cell(task: tuple) -> dict:
    """Play one (method, set, noise) cell's rounds; returns its JSON-ready rows."""
    method, set_name, noise, rounds, num_objects, seed = task
    import gymnasium as gym

    import grasp_env  # noqa: F401  registers the envs
    from agents.clutter import round_set, run_rounds
    from grasp_env.depth_noise import DepthNoise

    env = gym.make("VRGraspClutter-v0", depth_noise=DepthNoise() if noise == "noisy" else None)
    start = time.perf_counter()
    results = run_rounds(
        env,
        make_planner(method, seed),
        round_set(SCENES, SETS[set_name], rounds, num_objects=num_objects, seed=seed),
        progress=False,
    )
    env.close()
    return {
        "method": method,
        "set": set_name,
        "noise": noise,
        "seconds": time.perf_counter() - start,
        "rounds": [r.to_dict() for r in results],
    }


def _cell_path(work: pathlib.Path, method: str, set_name: str, noise: str) -> pathlib.Path:
    return work / f"{method}__{set_name}__{noise}.json"


def seed_from_report(path: str | os.PathLike, work: pathlib.Path, settings: dict) -> int:
    """Write an earlier report's cells into `work` as checkpoints; returns how many.

    A method added later is then measured alone and paired with the others' recorded rounds.
    Only a report of the same settings (rounds per scene, objects, first seed) is taken;
    cells already checkpointed under `work` are kept.

    Raises:
        ValueError: the report's settings differ from this run's.
    """
    report = json.loads(pathlib.Path(path).read_text())
    given = report.get("settings", {})
    theirs = {
        "rounds": given.get("rounds_per_scene"),
        "num_objects": given.get("num_objects"),
        "seed": given.get("seed"),
    }
    if theirs != settings:
        raise ValueError(f"{path} was measured with {theirs}, this run asks for {settings}")
    written = 0
    for method, by_set in report["results"].items():
        for set_name, by_noise in by_set.items():
            for noise, entry in by_noise.items():
                target = _cell_path(work, method, set_name, noise)
                if target.is_file() or "rounds" not in entry:
                    continue
                cell = {
                    "method": method,
                    "set": set_name,
                    "noise": noise,
                    "seconds": entry["seconds"],
                    "rounds": entry["rounds"],
                    "settings": settings,
                }
                target.write_text(json.dumps(cell))
                written += 1
    return written


def run_all(args: argparse.Namespace) -> list[dict]:
    """Every cell, from its checkpoint where one matches the run's settings, else measured."""
    from multiprocessing import get_context

    from tqdm import tqdm

    work = pathlib.Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    settings = {"rounds": args.rounds, "num_objects": args.num_objects, "seed": args.seed}
    if args.from_report:
        seed_from_report(args.from_report, work, settings)
    cells, todo = {}, []
    for noise in args.noise:  # clean cells first, then noisy ones
        for set_name in args.sets:
            for method in args.methods:
                path = _cell_path(work, method, set_name, noise)
                if path.is_file():
                    saved = json.loads(path.read_text())
                    if saved.get("settings") == settings:
                        cells[(method, set_name, noise)] = saved
                        continue
                if args.collect:
                    continue
                todo.append((method, set_name, noise, args.rounds, args.num_objects, args.seed))
    bar = tqdm(total=len(todo), desc="clutter cells", disable=args.quiet, dynamic_ncols=True)

    def keep(cell: dict) -> None:
        cell["settings"] = settings
        path = _cell_path(work, cell["method"], cell["set"], cell["noise"])
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(cell))
        tmp.replace(path)
        cells[(cell["method"], cell["set"], cell["noise"])] = cell
        bar.update(1)

    if args.workers > 1 and len(todo) > 1:
        with get_context("spawn").Pool(args.workers) as pool:
            for cell in pool.imap_unordered(run_cell, todo):
                keep(cell)
    else:
        for task in todo:
            keep(run_cell(task))
    bar.close()
    return [cells[key] for key in sorted(cells)]


def build_report(cells: list[dict], args: argparse.Namespace) -> dict:
    """Summaries per cell and scene, paired comparisons, settings and the machine."""
    from agents.clutter import RoundResult, paired_rounds, summarize_rounds

    def results_of(rows):
        return [RoundResult.from_dict(row) for row in rows]

    results: dict = {}
    for cell in cells:
        by_scene = {scene: [r for r in cell["rounds"] if r["scene"] == scene] for scene in SCENES}
        entry = {"all": summarize_rounds(results_of(cell["rounds"])), "seconds": cell["seconds"]}
        for scene, rows in by_scene.items():
            if rows:
                entry[scene] = summarize_rounds(results_of(rows))
        entry["rounds"] = cell["rounds"]
        results.setdefault(cell["method"], {}).setdefault(cell["set"], {})[cell["noise"]] = entry
    paired = {}
    for a, b in PAIRS:
        if a not in results or b not in results:
            continue
        for set_name in results[a]:
            for noise in results[a][set_name]:
                if noise not in results[b].get(set_name, {}):
                    continue
                rows_a, rows_b = results[a][set_name][noise], results[b][set_name][noise]
                for scene in SCENES:
                    ra = [r for r in rows_a["rounds"] if r["scene"] == scene]
                    rb = [r for r in rows_b["rounds"] if r["scene"] == scene]
                    if ra:
                        key = f"{a} vs {b}"
                        paired.setdefault(key, {}).setdefault(set_name, {}).setdefault(noise, {})[
                            scene
                        ] = paired_rounds(ra, rb)
    return {
        "results": results,
        "paired": paired,
        "settings": {
            "rounds_per_scene": args.rounds,
            "num_objects": args.num_objects,
            "seed": args.seed,
            "sets": {name: SETS[name] for name in args.sets},
            "scenes": list(SCENES),
            "noise": list(args.noise),
            "methods": list(args.methods),
            "rule": "a round ends when clear, after 2 failures in a row, or at 2 x objects + 2 "
            "attempts",
        },
        "machine": machine_info(None),
    }


def _cell(summary: dict) -> str:
    gsr, dr = summary["gsr_ci95"], summary["dr_ci95"]
    return (
        f"{100 * summary['gsr']:.1f} [{100 * gsr[0]:.0f}, {100 * gsr[1]:.0f}] / "
        f"{100 * summary['dr']:.1f} [{100 * dr[0]:.0f}, {100 * dr[1]:.0f}]"
    )


def results_page(report: dict, command: str) -> str:
    """The results page (Markdown): one table per object set, then the paired tests."""
    settings = report["settings"]
    lines = [
        "# Clutter removal: results",
        "",
        f"Measured by `{MEASURE}` (each cell checkpointed under `runs/clutter/`); this page "
        f"and `docs/benchmarks/clutter.json`, which keeps every round's record, were written by "
        f"`{command}`.",
        "",
        f"{settings['rounds_per_scene']} rounds of {settings['num_objects']} objects per scene "
        "type and object set, the same seeded rounds for every method, on clean frames and with "
        "`DepthNoise()`. Each cell: GSR / DR in %, pooled over the rounds (successes / "
        "attempts, cleared / placed), each with its 95 % interval by resampling rounds. "
        "Outcomes count attempts: success, collision, empty, dropped, multiple. The protocol "
        "and what differs from VGN and GIGA: [the clutter guide](clutter.md).",
        "",
    ]
    methods = report["results"]
    for set_name in settings["sets"]:
        lines += [f"## {SET_TITLES.get(set_name, set_name)}", ""]
        lines += [
            "| method | frames | packed GSR / DR | pile GSR / DR | outcomes (s/c/e/d/m) "
            "| plan, ms (median) |"
        ]
        lines += ["|---|---|---|---|---|---|"]
        missing = []
        for method in settings["methods"]:
            for noise in settings["noise"]:
                entry = methods.get(method, {}).get(set_name, {}).get(noise)
                if entry is None:
                    missing.append(f"{method} ({noise})")
                    continue
                outcomes = "/".join(str(v) for v in entry["all"]["outcomes"].values())
                cells = [_cell(entry[s]) if s in entry else "-" for s in SCENES]
                plan = entry["all"].get("plan_ms", {}).get("median")
                plan = "-" if plan is None else f"{plan:.0f}"
                lines.append(
                    f"| {method} | {noise} | {cells[0]} | {cells[1]} | {outcomes} | {plan} |"
                )
        if missing:
            lines += ["", f"Not measured on this set yet: {', '.join(missing)}."]
        lines.append("")
    lines += [
        "## Where each method fails",
        "",
        "Attempts by outcome and rounds by how they ended, per object set and scene type "
        "(`benchmarks/clutter.py` draws it from the same records):",
        "",
        f"![Outcomes and endings of every method]({FIGURE})",
        "",
    ]
    if report.get("pictures"):
        shown = report["pictures"]
        lines += [
            f"The first failed attempt of each method and scene type on "
            f"{SET_TITLES.get(shown['set'], shown['set']).lower()}, {shown['noise']} frames: "
            "the round replayed from its record, the frame its planner saw, the gripper it "
            f"tried in red ({shown['matching']} of {shown['count']} replays gave the recorded "
            "outcome):",
            "",
            f"![First failed attempts]({PICTURES})",
            "",
        ]
    if report["paired"]:
        lines += ["## Round by round", "", "One-sided sign tests over the rounds whose DR differ:"]
        lines += ["", "| comparison | set | frames | scene | DR wins / losses / ties | p |"]
        lines += ["|---|---|---|---|---|---|"]
        for key, by_set in report["paired"].items():
            for set_name, by_noise in by_set.items():
                for noise, by_scene in by_noise.items():
                    for scene, test in by_scene.items():
                        dr = test["dr"]
                        lines.append(
                            f"| {key} | {set_name} | {noise} | {scene} | {dr['wins']} / "
                            f"{dr['losses']} / {dr['ties']} | {dr['p_one_sided']:.3g} |"
                        )
        lines.append("")
    return "\n".join(lines)


FIGURE = "images/clutter_outcomes.png"  # under the docs folder


def outcomes_figure(report: dict, path: pathlib.Path) -> None:
    """Where each method fails: its attempts' outcomes by kind, and how its rounds ended.

    One column per (object set, scene type), one bar per method and frames; the top row stacks
    the shares of attempts by outcome, the bottom row the shares of rounds by ending.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = report["settings"]
    columns = [(set_name, scene) for set_name in settings["sets"] for scene in SCENES]
    bars = [(m, n) for m in settings["methods"] for n in settings["noise"]]
    endings = sorted(
        {
            e
            for m in report["results"].values()
            for by_noise in m.values()
            for entry in by_noise.values()
            for e in entry["all"]["ended"]
        }
    )
    fig, axes = plt.subplots(2, len(columns), figsize=(3.2 * len(columns), 6.5), squeeze=False)
    colours = plt.get_cmap("tab10")
    for col, (set_name, scene) in enumerate(columns):
        for row, kinds in enumerate((None, endings)):
            ax = axes[row, col]
            labels = [f"{method}\n{noise}" for method, noise in bars]
            bottoms = np.zeros(len(bars))
            names = list(CLUTTER_OUTCOMES) if kinds is None else kinds
            for k, name in enumerate(names):
                shares = []
                for method, noise in bars:
                    entry = report["results"].get(method, {}).get(set_name, {}).get(noise, {})
                    summary = entry.get(scene)
                    if summary is None:
                        shares.append(0.0)
                        continue
                    counts = summary["outcomes"] if kinds is None else summary["ended"]
                    total = sum(counts.values())
                    shares.append(counts.get(name, 0) / total if total else 0.0)
                ax.bar(range(len(bars)), shares, bottom=bottoms, color=colours(k), label=name)
                bottoms += np.asarray(shares)
            ax.set_xticks(range(len(bars)), labels, rotation=90, fontsize=6)
            ax.set_ylim(0, 1)
            title = SET_TITLES.get(set_name, set_name).replace("The ", "")
            ax.set_title(f"{title}, {scene}" if row == 0 else "", fontsize=7)
            if col == 0:
                ax.set_ylabel("share of attempts" if row == 0 else "share of rounds, by ending")
            if col == len(columns) - 1:
                ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


PICTURES = "images/clutter_failures.png"  # under the docs folder
_JAW = 0.045  # metres: half the drawn gripper's opening
_GRIPPER = np.array(  # the open gripper as segments, gripper frame: fingers, palm, stem
    [
        [[0, -_JAW, -0.02], [0, -_JAW, 0.02]],
        [[0, _JAW, -0.02], [0, _JAW, 0.02]],
        [[0, -_JAW, -0.02], [0, _JAW, -0.02]],
        [[0, 0, -0.02], [0, 0, -0.07]],
    ]
)


def replay_failures(report: dict, set_name: str, noise: str = "clean") -> list[dict]:
    """The first failed attempt of every method and scene type, replayed from its record.

    Each method's first round (in seed order) with a failure is played again, the same way
    the benchmark played it (a fresh planner, reseeded by the round); the frame the planner
    saw before its first failed attempt is kept with the pose it tried. Rounds are
    deterministic, so the replayed outcome is the recorded one; a replay that differs is kept
    and says so (``"matches": False``) rather than being left out.
    """
    import gymnasium as gym

    import grasp_env  # noqa: F401  registers the envs
    from agents.clutter import CLUTTER_RECORD_CODES, RoundResult, run_rounds
    from grasp_env.depth_noise import DepthNoise

    letter_of = {letter: name for name, letter in CLUTTER_RECORD_CODES.items()}
    env = gym.make("VRGraspClutter-v0", depth_noise=DepthNoise() if noise == "noisy" else None)
    pictures = []
    for method in report["settings"]["methods"]:
        entry = report["results"].get(method, {}).get(set_name, {}).get(noise)
        for scene in SCENES:
            rows = [r for r in (entry or {}).get("rounds", []) if r["scene"] == scene]
            failed = next((r for r in rows if set(r["record"]) - {"s"}), None)
            if failed is None:
                continue
            spec = RoundResult.from_dict(failed).round
            k = next(i for i, letter in enumerate(failed["record"]) if letter != "s")
            seen: dict = {}

            def observe(_round, index, obs, pose, info, k=k, seen=seen):
                if index == k:
                    seen.update(obs=obs, pose=pose, outcome=str(info["outcome"]))

            run_rounds(
                env, make_planner(method, spec.seed), [spec], progress=False, observe=observe
            )
            if not seen:
                continue
            recorded = letter_of[failed["record"][k]]
            pictures.append(
                {
                    "method": method,
                    "scene": scene,
                    "seed": spec.seed,
                    "attempt": k + 1,
                    "recorded": recorded,
                    "matches": seen["outcome"] == recorded,
                    **seen,
                }
            )
    env.close()
    return pictures


def failures_figure(pictures: list[dict], path: pathlib.Path) -> None:
    """The frames of `replay_failures`, the tried gripper drawn on each (red), with its outcome."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial.transform import Rotation

    from grasp_env.camera import project_points

    columns = max(1, len(SCENES))
    rows = max(1, -(-len(pictures) // columns))
    fig, axes = plt.subplots(rows, columns, figsize=(3.4 * columns, 3.6 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, pic in zip(axes.ravel(), pictures, strict=False):
        obs, pose = pic["obs"], pic["pose"]
        rgb = np.asarray(obs["rgb"])
        h, w = rgb.shape[:2]
        ax.imshow(rgb, interpolation="nearest")
        points = Rotation.from_quat(pose[3:]).apply(_GRIPPER.reshape(-1, 3)) + pose[:3]
        uv, _ = project_points(points, obs["view_matrix"], obs["projection_matrix"], w, h)
        for a in range(0, len(uv), 2):
            ax.plot(uv[a : a + 2, 0] - 0.5, uv[a : a + 2, 1] - 0.5, color="red", lw=1.2)
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        note = "" if pic["matches"] else f" (recorded: {pic['recorded']})"
        ax.set_title(
            f"{pic['method']}, {pic['scene']} round {pic['seed']}\n"
            f"attempt {pic['attempt']}: {pic['outcome']}{note}",
            fontsize=8,
        )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def summary_line(report: dict) -> str:
    """One line: each method's pooled GSR / DR over every set, clean and noisy."""
    parts = []
    for method, by_set in report["results"].items():
        for noise in report["settings"]["noise"]:
            rows = [e[noise]["all"] for e in by_set.values() if noise in e]
            attempts = sum(r["attempts"] for r in rows)
            successes = sum(r["outcomes"]["success"] for r in rows)
            placed = sum(r["placed"] for r in rows)
            cleared = sum(r["cleared"] for r in rows)
            if attempts and placed:
                parts.append(
                    f"{method} {noise} GSR {100 * successes / attempts:.1f} % DR "
                    f"{100 * cleared / placed:.1f} %"
                )
    return "clutter: " + "; ".join(parts)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see `--help`)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add = parser.add_argument
    add("--rounds", type=int, default=100, help="rounds per scene type and set (default 100)")
    add("--num-objects", type=int, default=5, help="objects per round (default 5, VGN's)")
    add("--sets", nargs="+", default=list(SETS), choices=list(SETS))
    add("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    add("--noise", nargs="+", default=list(NOISES), choices=list(NOISES))
    add("--seed", type=int, default=0, help="the first round's seed (default 0)")
    add("--workers", type=int, default=1, help="processes, one cell each (default 1)")
    add("--work", default=str(ROOT / "runs" / "clutter"), help="checkpoint folder")
    add("--out", default=None, help="a docs folder: writes benchmarks/clutter.json and the page")
    add("--quick", action="store_true", help="2 rounds per scene on Kuka's objects, clean only")
    add("--quiet", action="store_true", help="no progress bar")
    add(
        "--pictures",
        action="store_true",
        help="with --out: replay each method's first failed attempt on the novel tableware "
        "(or the first set measured; clean frames) and draw it on the page",
    )
    add(
        "--from-report",
        default=None,
        metavar="JSON",
        help="take the cells of an earlier report (e.g. docs/benchmarks/clutter.json) as "
        "checkpoints, so only the methods it lacks are played",
    )
    add(
        "--collect",
        action="store_true",
        help="measure nothing: report the cells already checkpointed under --work",
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.rounds, args.sets, args.noise = 2, ["kuka-test"], ["clean"]
        args.work = str(pathlib.Path(args.work) / "quick")
    return args


def main(argv: list[str] | None = None) -> dict:
    """Measure (or resume), then write the JSON and the page, print the JSON and a summary."""
    args = parse_args(argv)
    command = recorded_command(sys.argv[:1] + (sys.argv[1:] if argv is None else argv))
    cells = run_all(args)
    report = build_report(cells, args)
    report["command"] = command
    out = None
    shown_set = "novel" if "novel" in args.sets else args.sets[0]
    pictures = replay_failures(report, shown_set) if args.out and args.pictures else []
    if pictures:
        report["pictures"] = {
            "set": shown_set,
            "noise": "clean",
            "count": len(pictures),
            "matching": sum(p["matches"] for p in pictures),
            "shown": [
                {k: p[k] for k in ("method", "scene", "seed", "attempt", "outcome", "recorded")}
                for p in pictures
            ],
        }
    if args.out:
        out = pathlib.Path(args.out) / "benchmarks" / "clutter.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        (pathlib.Path(args.out) / "clutter_results.md").write_text(results_page(report, command))
        outcomes_figure(report, pathlib.Path(args.out) / FIGURE)
        if pictures:
            failures_figure(pictures, pathlib.Path(args.out) / PICTURES)
    emit(report, out)
    print(summary_line(report))
    return report


if __name__ == "__main__":
    main()
