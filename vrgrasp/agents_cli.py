"""`vrgrasp agents ...`: list and evaluate planners by name, fit the grasp prior, mine.

Imports torch only when a command runs.
"""

from __future__ import annotations

import argparse
import json

__all__ = ["add_agents"]


def _mine(args: argparse.Namespace) -> int:
    from agents.cem import CEMConfig
    from agents.mining import MINING_CRITIC, MiningConfig, mine

    critic = args.critic or MINING_CRITIC
    out = args.out or f"data/mined/{MINING_CRITIC}"
    config = MiningConfig(
        cem=CEMConfig(prior_fraction=args.prior_fraction),
        scenes=args.scenes,
        grasps_per_scene=args.grasps_per_scene,
        part_scenes=args.part_scenes,
        seed=args.seed,
        splits=tuple(args.splits),
    )
    summary = mine(critic, out, config, workers=args.workers, progress=not args.quiet)
    print(json.dumps(summary, indent=1))
    print(
        f"mined {summary['scenes']} scenes into {out}: the planner's chosen pose held "
        f"{summary['chosen_success']:.1%}, its {summary['candidates']} labelled candidates "
        f"{summary['candidate_success']:.1%}"
    )
    return 0


def _prior(args: argparse.Namespace) -> int:
    from agents.prior import PRIOR_PATH, fit_prior

    prior = fit_prior(
        args.data, max_grasps=args.max_grasps, seed=args.seed, progress=not args.quiet
    )
    path = prior.save(args.out or PRIOR_PATH)
    print(json.dumps(prior.meta, indent=1))
    print(f"grasp prior of {len(prior)} successful training grasps written to {path}")
    return 0


def _planners(args: argparse.Namespace) -> int:
    from agents import planners

    rows = {name: planners.describe(name)["label"] for name in planners.names()}
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    width = max(len(name) for name in rows)
    for name, label in rows.items():
        print(f"{name:{width}s}  {label}")
    print(f"(also 'cem:<critic file>' and 'rl:<run folder>'; scorers: {planners.scorer_names()})")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents import planners
    from agents.evaluation import episode_set, run_episodes, summarize

    planner = planners.build(args.planner, seed=args.seed)  # a bad name fails before any episode
    episodes = episode_set(args.split, args.episodes, seed=args.seed)
    env = gym.make("VRGrasp-v0")
    try:
        results = run_episodes(env, planner, episodes, progress=not args.quiet, desc=args.planner)
    finally:
        env.close()
    summary = summarize(results)
    keys = ("episodes", "success", "ci95", "outcomes", "plan_ms", "by_category")
    report = {"planner": args.planner, "split": args.split, "seed": args.seed}
    report.update({k: summary[k] for k in keys})
    print(json.dumps(report, indent=1))
    low, high = summary["ci95"]
    print(
        f"{args.planner}: {100 * summary['success']:.1f} % held (95 % CI {100 * low:.1f}-"
        f"{100 * high:.1f}) over {summary['episodes']} {args.split} episodes, plan "
        f"{summary['plan_ms']['median']:.0f} ms (median)"
    )
    return 0


def add_agents(sub) -> None:
    """Add the ``agents`` subcommands to the `vrgrasp` parser."""
    agents = sub.add_parser("agents", help="planners that use the critic").add_subparsers(
        dest="agents_command", required=True
    )
    listing = agents.add_parser("planners", help="every planner name and its label")
    listing.add_argument("--json", action="store_true", help="print {name: label} as JSON")
    listing.set_defaults(func=_planners)
    evaluate = agents.add_parser(
        "evaluate", help="grasp success of a planner by name on the benchmark's episode set"
    )
    evaluate.add_argument("planner", help="a name from 'vrgrasp agents planners', cem:, rl:")
    evaluate.add_argument("--split", default="test", help="train, test or all")
    evaluate.add_argument("--episodes", type=int, default=84, help="default 84")
    evaluate.add_argument("--seed", type=int, default=0, help="which episode set")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(func=_evaluate)
    prior = agents.add_parser(
        "prior", help="fit the grasp prior CEM proposes from (agents/data/grasp_prior.npz)"
    )
    prior.add_argument("--data", default="data/full", help="dataset folder")
    prior.add_argument("--out", default=None, help="default: the shipped prior's path")
    prior.add_argument("--max-grasps", type=int, default=20_000)
    prior.add_argument("--seed", type=int, default=0)
    prior.add_argument("--quiet", action="store_true", help="no progress bar")
    prior.set_defaults(func=_prior)
    mine = agents.add_parser(
        "mine", help="label the poses CEM with a critic picks on training objects (resumes)"
    )
    mine.add_argument(
        "--critic",
        default=None,
        help="shipped name or path (default: agents.mining.MINING_CRITIC, geometry-aware, the "
        "critic the shipped refined critic was mined with)",
    )
    mine.add_argument(
        "--out", default=None, help="scene folder (default: data/mined/geometry-aware)"
    )
    mine.add_argument("--scenes", type=int, default=1200, help="episodes mined")
    mine.add_argument("--grasps-per-scene", type=int, default=16)
    mine.add_argument("--part-scenes", type=int, default=50, help="scenes per part file")
    mine.add_argument("--seed", type=int, default=1, help="which episodes (benchmark: 0)")
    mine.add_argument(
        "--splits",
        nargs="+",
        default=["train"],
        help="object splits mined: train (tableware, default) and/or diverse-train",
    )
    mine.add_argument(
        "--prior-fraction",
        type=float,
        default=0.8,
        help="share of CEM's proposals from the grasp prior (default 0.8, the planner's)",
    )
    mine.add_argument("--workers", type=int, default=1, help="processes")
    mine.add_argument("--quiet", action="store_true", help="no progress bar")
    mine.set_defaults(func=_mine)
