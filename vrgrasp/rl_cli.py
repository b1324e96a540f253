"""`vrgrasp rl ...`: train the stable-baselines3 baselines (PPO, SAC, ...) and evaluate them.

An algorithm's settings are set generically, as SB3 keyword arguments (``--set n_steps=128
--set ent_coef=0.01``, see `agents.rl.algorithms`); the action design and observation with
``--design top-down --observation compact`` (`grasp_env.envs.designs`), which ``rl eval``
reads back from the run. Imports torch and stable-baselines3 only when an rl command runs.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["add_rl", "parse_settings"]


def parse_settings(items: list[str] | None) -> dict[str, Any]:
    """``--set KEY=VALUE`` items as a dict; each value parsed as JSON, else kept as a string.

    Args:
        items: ``["n_steps=128", "ent_coef=auto", "policy_kwargs={...}"]``.

    Returns:
        ``{"n_steps": 128, "ent_coef": "auto", ...}``; a later item wins over an earlier one.

    Raises:
        ValueError: For an item without ``=`` or with an empty key.
    """
    settings: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set takes KEY=VALUE (an SB3 keyword argument), got {item!r}")
        try:
            settings[key.strip()] = json.loads(text)
        except ValueError:
            settings[key.strip()] = text  # a bare word such as auto
    return settings


def _run_name(config: Any) -> str:
    """``ALGO-REWARD``, ``-DESIGN-OBSERVATION`` unless both are full, ``-FEATURES`` unless grasp."""
    name = f"{config.algo}-{config.reward}"
    if (config.design, config.observation) != ("full", "full"):
        name += f"-{config.design}-{config.observation}"
    if config.features != "grasp":
        name += f"-{config.features}"
    return name


def _train(args: argparse.Namespace) -> int:
    from agents.rl import RLConfig, train
    from agents.rl.config import CLUTTER_DESIGNS

    fields = {
        "algo": args.algo,
        "reward": args.reward,
        "steps": args.steps,
        "critic": args.critic,
        "n_envs": args.n_envs,
        "vec": args.vec,
        "seed": args.seed,
        "checkpoint_every": args.checkpoint_every,
        "algo_kwargs": parse_settings(args.set),
        "design": args.design,
        "observation": args.observation,
        "features": args.features,
        "init": args.init,
        "split": args.split,
    }
    config = RLConfig(**{k: v for k, v in fields.items() if v is not None})
    out = args.out or f"runs/rl/{_run_name(config)}"
    try:
        path = train(config, out, progress=not args.quiet, resume=args.resume)
    except FileExistsError as err:  # the CLI reports ValueErrors as usage errors (exit 2)
        raise ValueError(str(err)) from err
    run = json.loads((path.parent / "config.json").read_text())
    summary = {k: run.get(k) for k in ("timesteps", "wall_s", "episodes_per_s")}
    summary.update(model=str(path), mean_reward_last_100=run.get("mean_reward_last_100"))
    print(json.dumps(summary, indent=1))
    reward = summary["mean_reward_last_100"]
    unit = "steps" if config.design in CLUTTER_DESIGNS else "episodes"  # a round: many steps
    shown = "n/a" if reward is None else f"{reward:.3f}"
    print(
        f"{_run_name(config)}: {summary['timesteps']} {unit}, {summary['episodes_per_s']} "
        f"{unit}/s, mean reward (last 100 episodes) {shown}; wrote {path}"
    )
    return 0


def _episodes_of(policy: Any, split: str, episodes: int, seed: int, quiet: bool) -> dict:
    """`agents.evaluation.summarize` of a policy on a seeded episode set, in its own env."""
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents.evaluation import episode_set, run_episodes, summarize

    episodes_set = episode_set(split, episodes, seed=seed)
    # A design's action and a compact observation only make sense in the policy's own env.
    full = (policy.config.design, policy.config.observation) == ("full", "full")
    env = gym.make("VRGrasp-v0") if full else policy.make_env()
    try:
        results = run_episodes(env, policy, episodes_set, progress=not quiet, desc="rl eval")
    finally:
        env.close()
    return summarize(results)


def _in_clutter(policy: Any) -> bool:
    from agents.rl.config import CLUTTER_DESIGNS

    return policy.config.design in CLUTTER_DESIGNS


def _rounds_of(policy: Any, split: str, rounds: int, seed: int, quiet: bool) -> dict:
    """`agents.clutter.summarize_rounds` of a clutter policy: ``rounds`` per scene type."""
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers VRGraspClutter-v0
    from agents.clutter import round_set, run_rounds, summarize_rounds
    from agents.rl.clutter import ClutterPolicyPlanner

    env = gym.make("VRGraspClutter-v0")
    try:
        results = run_rounds(
            env,
            ClutterPolicyPlanner(policy),
            round_set(("packed", "pile"), split, rounds, seed=seed),
            progress=not quiet,
            desc="rl eval",
        )
    finally:
        env.close()
    return summarize_rounds(results)


def _eval(args: argparse.Namespace) -> int:
    from agents.rl import load_policy

    # Before any episode: a bad path fails at once.
    policy = load_policy(args.model_dir, algo=args.algo)
    if _in_clutter(policy):
        return _eval_rounds(policy, args)
    summary = _episodes_of(policy, args.split, args.episodes, args.seed, args.quiet)
    report = {
        **_report_head(policy, args),
        "observation": policy.config.observation,
        "episodes": summary["episodes"],
        "success": summary["success"],
        "ci95": summary["ci95"],
        "outcomes": summary["outcomes"],
        "by_category": summary["by_category"],
    }
    print(json.dumps(report, indent=1))
    low, high = summary["ci95"]
    counts = ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items())
    print(
        f"{policy.algo} policy {args.model_dir}: {100 * summary['success']:.1f} % success "
        f"(95 % CI {100 * low:.1f}-{100 * high:.1f}) over {summary['episodes']} {args.split} "
        f"episodes; {counts}"
    )
    return 0


def _report_head(policy: Any, args: argparse.Namespace) -> dict:
    """What `rl eval` reports first: the model, how it was trained, what it was run on."""
    return {
        "model": str(args.model_dir),
        "algo": policy.algo,
        "trained": policy.run.get("config"),
        "design": policy.config.design,
        "split": args.split,
        "seed": args.seed,
    }


def _eval_rounds(policy: Any, args: argparse.Namespace) -> int:
    """`rl eval` of a clutter policy: ``--episodes`` rounds per scene type of ``--split``."""
    if args.split == "all":
        raise ValueError("a clutter policy is evaluated on --split train or test, got all")
    summary = _rounds_of(policy, args.split, args.episodes, args.seed, args.quiet)
    report = {
        **_report_head(policy, args),
        **{k: summary[k] for k in ("rounds", "gsr", "gsr_ci95", "dr", "dr_ci95", "outcomes")},
    }
    print(json.dumps(report, indent=1))
    print(
        f"{policy.algo} policy {args.model_dir}: GSR {100 * summary['gsr']:.1f} %, DR "
        f"{100 * summary['dr']:.1f} % over {summary['rounds']} {args.split} clutter rounds"
    )
    return 0


def _ship(args: argparse.Namespace) -> int:
    from agents.rl import load_policy, ship
    from agents.rl.shipped import CARD_EPISODE_SET, CARD_ROUND_SET, POLICIES_DIR

    policy = load_policy(args.model or args.run)
    if _in_clutter(policy):  # the card's rounds: agents.rl.shipped.CARD_ROUNDS
        summary = _rounds_of(policy, *CARD_ROUND_SET, args.quiet)
        shown = (
            f"GSR {100 * summary['gsr']:.1f} %, DR {100 * summary['dr']:.1f} % over "
            f"{summary['rounds']} novel clutter rounds"
        )
    else:  # the card's episodes: the novel objects, seed 1 (runs are compared on seed 0's)
        summary = _episodes_of(policy, *CARD_EPISODE_SET, args.quiet)
        low, high = summary["ci95"]
        shown = (
            f"{100 * summary['success']:.1f} % (95 % CI {100 * low:.1f}-{100 * high:.1f}) over "
            f"{summary['episodes']} novel episodes"
        )
    folder = ship(
        args.run, args.name, summary, args.notes, args.out_dir or POLICIES_DIR, args.model
    )
    print(f"shipped {args.name} in {folder}: {shown}")
    return 0


def add_rl(sub) -> None:
    """Add the ``rl`` subcommands to the `vrgrasp` parser."""
    rl = sub.add_parser("rl", help="stable-baselines3 baselines (PPO, SAC)").add_subparsers(
        dest="rl_command", required=True
    )
    train = rl.add_parser("train", help="train PPO, SAC, ... (resumable with --resume)")
    train.add_argument(
        "--algo", default="ppo", help="a registered algorithm: ppo (default), sac, qtopt"
    )
    train.add_argument("--reward", choices=["sim", "critic"], default="sim")
    train.add_argument("--steps", type=int, required=True, help="env steps (= episodes)")
    train.add_argument(
        "--critic",
        default=None,
        help="critic for --reward critic and --features critic-encoder: a shipped name or a "
        "checkpoint path (default: agents.rl.RLConfig's, geometry-aware, the critic the "
        "recorded RL figures were trained against; not critic.RECOMMENDED)",
    )
    train.add_argument("--n-envs", type=int, default=None, help="parallel envs (default 2)")
    train.add_argument("--vec", choices=["subproc", "dummy"], default=None)
    train.add_argument("--seed", type=int, default=None, help="default 0")
    train.add_argument(
        "--set",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="an SB3 setting of the algorithm, value as JSON (repeatable): --set n_steps=128 "
        "--set learning_rate=1e-3 --set 'policy_kwargs={\"net_arch\": [64]}'",
    )
    train.add_argument(
        "--design",
        choices=["full", "object-centric", "top-down", "clutter-object-centric"],
        default=None,
        help="action design: full (VRGrasp-v0's 6-DoF box, default), object-centric (6-DoF "
        "around the visible object), top-down (x, y, height, yaw) or clutter-object-centric "
        "(clutter rounds, object-centric on one visible object per step; --observation "
        "heightmap)",
    )
    train.add_argument(
        "--observation",
        choices=["full", "compact", "heightmap"],
        default=None,
        help="full (VRGrasp-v0's images, default), compact (64x64 depth crop + camera) or "
        "heightmap (64x64 top-down height map in the object frame; qtopt reads it)",
    )
    train.add_argument(
        "--features",
        choices=["grasp", "critic-encoder"],
        default=None,
        help="what the policy reads the observation through: grasp (a small CNN trained from "
        "scratch, default) or critic-encoder (--critic's pretrained image encoder, frozen; "
        "the full observation only)",
    )
    train.add_argument(
        "--split",
        choices=["train", "test", "all", "training"],
        default=None,
        help="objects trained on (default train; training, every trainable object, is a "
        "clutter pool for the clutter design)",
    )
    train.add_argument("--checkpoint-every", type=int, default=None, help="env steps")
    train.add_argument(
        "--init",
        default=None,
        help="start from this policy's weights (a shipped name, e.g. ppo-object-centric, or a "
        "run folder): a fine-tune, its step count from 0",
    )
    train.add_argument(
        "--out",
        default=None,
        help="run folder (default runs/rl/ALGO-REWARD, then -DESIGN-OBSERVATION unless full, "
        "then -critic-encoder for those features)",
    )
    train.add_argument("--resume", action="store_true", help="continue the run in --out")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_train)

    evaluate = rl.add_parser(
        "eval", help="success rate of a trained policy in simulation (in its design's env)"
    )
    evaluate.add_argument("model_dir", help="run folder (or a model .zip)")
    evaluate.add_argument(
        "--algo", default=None, help="the algorithm of a bare model .zip (no config.json)"
    )
    evaluate.add_argument(
        "--episodes",
        type=int,
        default=84,
        help="default 84; for a clutter policy, rounds per scene type (packed, pile)",
    )
    evaluate.add_argument("--split", choices=["train", "test", "all"], default="test")
    evaluate.add_argument("--seed", type=int, default=0, help="which episode set")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(func=_eval)

    ship = rl.add_parser(
        "ship",
        help="make a finished run a shipped policy (agents/rl/policies/NAME) with its card",
    )
    ship.add_argument("run", help="run folder (model.zip and config.json)")
    ship.add_argument("--name", required=True, help="shipped name, e.g. qtopt-top-down")
    ship.add_argument("--notes", default="", help="a line for the card: how the run was chosen")
    ship.add_argument(
        "--model", default=None, help="one of the run's checkpoints instead of its model.zip"
    )
    ship.add_argument("--out-dir", default=None, help="default: the package's agents/rl/policies")
    ship.add_argument("--quiet", action="store_true", help="no progress bar")
    ship.set_defaults(func=_ship)
