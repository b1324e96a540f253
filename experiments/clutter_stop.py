r"""Choose a clutter planner's stop threshold on validation scenes (VGN's "no grasp found").

The question: below which score should a planner stop a clutter round instead of trying its
best grasp? A failed try costs an attempt and, twice in a row, the round; a stop leaves the
objects still on the table uncleared.

The rule, fixed before the run: the threshold in 0, 0.05, ..., 0.95 whose rounds have the
largest pooled GSR + DR over all the validation rounds below (`agents.clutter.choose_stop`;
the lowest of equals).

Validation rounds are never the benchmark's: 5-object rounds of the training objects (the
tableware's ``"train"`` and ``"diverse-train"``, objects no benchmark set holds), seeds from
10,000 (the benchmark's are 0-99), packed and pile, clean frames and `DepthNoise()`. The
planner plays them once without a stop, its score of every pose it tries recorded; each
threshold's rounds are those rounds cut where it would have stopped
(`agents.clutter.RoundResult.stopped_below`, exact: a stop only ends a round early).

    python experiments/clutter_stop.py --method cem-clutter --rounds 20
    python experiments/clutter_stop.py --method vgn --vgn runs/vgn --rounds 20

The record goes to ``experiments/records/clutter_stop_<method>.json`` unless ``--out`` says.

The same rounds judge a critic trained in clutter (``--critic``), by a second rule fixed on
2026-12-22 at 09:20 UTC, before its result: ``"cem-clutter"`` plans with it instead of the
recommended critic only if, over these rounds played without a stop and paired round by round
with the recommended critic's record (``--paired-with``), a one-sided exact sign test on the
rounds' DR is below 0.05 in its favour::

    python experiments/clutter_stop.py --method cem-clutter --critic runs/critic-clutter/best.pt \
        --paired-with experiments/records/clutter_stop_cem-clutter.json \
        --out experiments/records/clutter_stop_cem-clutter_critic-clutter.json
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
# benchmarks/ holds the helpers these studies share with the standing benchmarks.
if str(ROOT / "benchmarks") not in sys.path:
    sys.path.insert(0, str(ROOT / "benchmarks"))
from _machine import machine_info, recorded_command  # noqa: E402

POOLS = ("train", "diverse-train")
SCENES = ("packed", "pile")
NOISES = ("clean", "noisy")
SEED = 10_000
METHODS = ("cem-clutter", "vgn")


def make_planner(method: str, seed: int, vgn: str | None, critic_path: str | None = None):
    """The method's planner with its stop off (it plays every round to its end)."""
    from agents import planners

    if method == "cem-clutter":
        if critic_path is None:
            planner = planners.build("cem-clutter", seed=seed)
            planner.stop_below = None
            return planner
        import critic
        from agents.clutter_cem import SceneCEMPlanner

        # The shipped factory's planner (its default knobs) over another critic, no stop.
        return SceneCEMPlanner(critic.load(critic_path, aim="view"), seed=seed)
    if method == "vgn":
        if vgn is None:
            return planners.build("vgn").with_readout(threshold=0.0)
        from agents.vgn import load_vgn
        from agents.vgn.train import planner_from_run

        path = pathlib.Path(vgn)
        planner = planner_from_run(path) if path.is_dir() else load_vgn(path)
        return planner.with_readout(threshold=0.0)
    raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")


def run_cell(task: tuple) -> dict:
    """One (pool, frames) cell: its rounds of both scene types, played without a stop."""
    method, pool, noise, rounds, vgn, critic_path = task
    import gymnasium as gym
    import torch

    import grasp_env  # noqa: F401  registers the envs
    from agents.clutter import round_set, run_rounds
    from grasp_env.depth_noise import DepthNoise

    torch.set_num_threads(1)
    env = gym.make("VRGraspClutter-v0", depth_noise=DepthNoise() if noise == "noisy" else None)
    start = time.perf_counter()
    results = run_rounds(
        env,
        make_planner(method, SEED, vgn, critic_path),
        round_set(SCENES, pool, rounds, num_objects=5, seed=SEED),
        progress=False,
    )
    env.close()
    return {
        "pool": pool,
        "noise": noise,
        "seconds": round(time.perf_counter() - start, 1),
        "rounds": [r.to_dict() for r in results],
    }


def main(argv: list[str] | None = None) -> dict:
    """Play the cells, sweep the thresholds, write the record, print the choice."""
    from multiprocessing import get_context

    from agents.clutter import RoundResult, choose_stop, stop_sweep

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=METHODS, required=True)
    parser.add_argument(
        "--vgn", help="for vgn: a training run folder or a VGN file (default: the shipped)"
    )
    parser.add_argument("--critic", help="for cem-clutter: another critic (a name or .pt file)")
    parser.add_argument(
        "--paired-with",
        help="another record of this study: compare its rounds with these, round by round",
    )
    parser.add_argument("--rounds", type=int, default=20, help="rounds per scene type and cell")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", help="the record's JSON path (default: see the module doc)")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.workers < 1:
        parser.error("--rounds and --workers must be at least 1")
    tasks = [
        (args.method, pool, noise, args.rounds, args.vgn, args.critic)
        for pool in POOLS
        for noise in NOISES
    ]
    if args.workers == 1:
        cells = [run_cell(t) for t in tasks]
    else:
        with get_context("spawn").Pool(min(args.workers, len(tasks))) as pool:
            cells = pool.map(run_cell, tasks)
    results = [RoundResult.from_dict(r) for cell in cells for r in cell["rounds"]]
    sweep = stop_sweep(results)
    chosen = choose_stop(sweep)
    by_cell = {
        f"{cell['pool']}/{cell['noise']}": {
            row["threshold"]: [round(row["gsr"], 4), round(row["dr"], 4)]
            for row in stop_sweep([RoundResult.from_dict(r) for r in cell["rounds"]])
            if row["threshold"] in (0.0, chosen)
        }
        for cell in cells
    }
    paired = None
    if args.paired_with:
        from agents.clutter import paired_rounds

        other = json.loads(pathlib.Path(args.paired_with).read_text())
        mine = [r for cell in cells for r in cell["rounds"]]
        theirs = [r for cell in other["cells"] for r in cell["rounds"]]
        paired = {"with": args.paired_with, **paired_rounds(mine, theirs)}
    record = {
        "command": recorded_command(sys.argv[:1] + (sys.argv[1:] if argv is None else argv)),
        "method": args.method,
        "vgn": args.vgn,
        "critic": args.critic,
        "paired": paired,
        "rule": "the threshold with the largest pooled GSR + DR over every validation round",
        "rounds": len(results),
        "chosen": chosen,
        "sweep": sweep,
        "by_cell_at_0_and_chosen": by_cell,
        "cells": cells,
        "machine": machine_info(None),
    }
    out = pathlib.Path(
        args.out or ROOT / "experiments" / "records" / f"clutter_stop_{args.method}.json"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    at = {row["threshold"]: row for row in sweep}
    print(json.dumps({k: record[k] for k in ("method", "rounds", "chosen")}))
    print(
        f"{args.method}: stop below {chosen:g} on {len(results)} validation rounds: GSR "
        f"{at[0.0]['gsr']:.1%} -> {at[chosen]['gsr']:.1%}, DR {at[0.0]['dr']:.1%} -> "
        f"{at[chosen]['dr']:.1%}"
    )
    if paired is not None:
        dr = paired["dr"]
        print(
            f"against {args.paired_with}, stop-free, round by round: DR {dr['wins']} won, "
            f"{dr['losses']} lost, {dr['ties']} tied, one-sided p = {dr['p_one_sided']:.3g}"
        )
    return record


if __name__ == "__main__":
    main()
