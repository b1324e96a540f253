r"""Which visible object should an object-centric policy act on in clutter?

The question: the object-centric design (`grasp_env.envs.clutter_designs`) acts on one visible
object per step; which order of the visible objects (`TARGET_ORDERS`: nearest the workspace
centre, highest visible point, most pixels) makes the single-object policy clear most?

The rule, fixed before the run (2026-12-22, 12:36 UTC): the order whose rounds have the
largest pooled GSR + DR, played by the shipped ``ppo-object-centric`` policy as it is (the
policy every clutter run starts from), over the validation rounds of
``benchmarks/clutter_learning_curves.py`` (5-object rounds of the training objects, pools
``"train"`` and ``"diverse-train"``, packed and pile, clean frames, seeds from 10,000; never the
benchmark's); ties go to ``"centre"``, the order `agents.clutter.TargetedPlanner` uses. The
chosen order is the clutter design's default from then on, for training and planning alike.

    python experiments/clutter_targets.py --rounds 10 --workers 2

The record goes to ``experiments/records/clutter_targets.json`` unless ``--out`` says.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
# benchmarks/ holds the helpers these studies share with the standing benchmarks.
if str(ROOT / "benchmarks") not in sys.path:
    sys.path.insert(0, str(ROOT / "benchmarks"))
from _machine import machine_info, recorded_command  # noqa: E402
from clutter_learning_curves import validation_rounds  # noqa: E402

POLICY = "ppo-object-centric"


def run_order(task: tuple) -> dict:
    """One order's validation rounds, played by the policy: (order, rounds per cell)."""
    order, rounds = task
    import time

    import gymnasium as gym
    import torch

    import grasp_env  # noqa: F401  registers the envs
    from agents.clutter import run_rounds
    from agents.rl import load_policy
    from agents.rl.clutter import ClutterPolicyPlanner

    torch.set_num_threads(1)
    env = gym.make("VRGraspClutter-v0")
    start = time.perf_counter()
    try:
        planner = ClutterPolicyPlanner(load_policy(POLICY), target=order)
        results = run_rounds(env, planner, validation_rounds(rounds), progress=False)
    finally:
        env.close()
    return {
        "order": order,
        "seconds": round(time.perf_counter() - start, 1),
        "rounds": [r.to_dict() for r in results],
    }


def main(argv: list[str] | None = None) -> dict:
    """Play every order, apply the rule, write the record, print the choice."""
    from multiprocessing import get_context

    from agents.clutter import RoundResult, summarize_rounds
    from grasp_env.envs.clutter_designs import TARGET_ORDERS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=10, help="rounds per pool and scene")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", help="the record's JSON path (default: see the module doc)")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.workers < 1:
        parser.error("--rounds and --workers must be at least 1")
    tasks = [(order, args.rounds) for order in TARGET_ORDERS]
    if args.workers == 1:
        played = [run_order(t) for t in tasks]
    else:
        with get_context("spawn").Pool(min(args.workers, len(tasks))) as pool:
            played = pool.map(run_order, tasks)
    summaries = {}
    for row in played:
        pooled = summarize_rounds([RoundResult.from_dict(r) for r in row["rounds"]])
        summaries[row["order"]] = {k: pooled[k] for k in ("gsr", "dr", "outcomes", "ended")}
    chosen = max(
        TARGET_ORDERS,
        key=lambda o: (round(summaries[o]["gsr"] + summaries[o]["dr"], 12), o == "centre"),
    )
    record = {
        "command": recorded_command(sys.argv[:1] + (sys.argv[1:] if argv is None else argv)),
        "policy": POLICY,
        "rule": "the order with the largest pooled GSR + DR over the validation rounds; "
        "ties to centre",
        "rounds": len(played[0]["rounds"]),
        "chosen": chosen,
        "summaries": summaries,
        "played": played,
        "machine": machine_info(None),
    }
    out = pathlib.Path(args.out or ROOT / "experiments" / "records" / "clutter_targets.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    print(json.dumps({k: record[k] for k in ("rounds", "chosen")}))
    shown = ", ".join(
        f"{o} {100 * v['gsr']:.1f} / {100 * v['dr']:.1f}" for o, v in summaries.items()
    )
    print(
        f"target orders on {record['rounds']} validation rounds, GSR / DR %: {shown}; "
        f"chosen: {chosen}"
    )
    return record


if __name__ == "__main__":
    main()
