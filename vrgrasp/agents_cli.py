"""`vrgrasp agents ...`: fit the planners' grasp prior; mine the grasps a planner over-rates.

Imports torch only when a command runs.
"""

from __future__ import annotations

import argparse
import json

__all__ = ["add_agents"]


def _mine(args: argparse.Namespace) -> int:
    from agents.cem import CEMConfig
    from agents.mining import MiningConfig, mine

    config = MiningConfig(
        cem=CEMConfig(prior_fraction=args.prior_fraction),
        scenes=args.scenes,
        grasps_per_scene=args.grasps_per_scene,
        part_scenes=args.part_scenes,
        seed=args.seed,
    )
    summary = mine(args.critic, args.out, config, workers=args.workers, progress=not args.quiet)
    print(json.dumps(summary, indent=1))
    print(
        f"mined {summary['scenes']} scenes into {args.out}: the planner's chosen pose held "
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


def add_agents(sub) -> None:
    """Add the ``agents`` subcommands to the `vrgrasp` parser."""
    agents = sub.add_parser("agents", help="planners that use the critic").add_subparsers(
        dest="agents_command", required=True
    )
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
    mine.add_argument("--critic", default="geometry-aware", help="shipped name or path")
    mine.add_argument("--out", default="data/mined/geometry-aware", help="scene folder")
    mine.add_argument("--scenes", type=int, default=1200, help="episodes mined")
    mine.add_argument("--grasps-per-scene", type=int, default=16)
    mine.add_argument("--part-scenes", type=int, default=50, help="scenes per part file")
    mine.add_argument("--seed", type=int, default=1, help="which episodes (benchmark: 0)")
    mine.add_argument(
        "--prior-fraction",
        type=float,
        default=0.8,
        help="share of CEM's proposals from the grasp prior (default 0.8, the planner's)",
    )
    mine.add_argument("--workers", type=int, default=1, help="processes")
    mine.add_argument("--quiet", action="store_true", help="no progress bar")
    mine.set_defaults(func=_mine)
