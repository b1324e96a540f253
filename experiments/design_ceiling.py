"""How much of the novel objects an action design can hold at all: many random tries per scene.

For every episode of ``agents.evaluation.episode_set("test", N, seed=0)`` (the 21 novel
objects at the four elevations) the design's env is reset to the same scene ``--tries`` times
and tried with one uniformly random action each (drawn from ``numpy.random.default_rng`` of
the episode's seed). An episode that any try holds is one the design can grasp; per category
the share of such episodes bounds what a policy of the design can reach, and the per-try rate
is the random policy's. The top-down design holds no plate this way (issue 15, docs/rl.md).

    python experiments/design_ceiling.py --design top-down \
        --out experiments/records/design_ceiling.json

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from collections import defaultdict

import numpy as np

# benchmarks/ holds the helpers these studies share with the standing benchmarks.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from _machine import recorded_command, stdout_to_stderr  # noqa: E402
from _report import emit  # noqa: E402


def ceiling(design: str, tries: int, episodes: int, progress: bool) -> dict:
    """Per category: episodes, the share held by any try, and the per-try success rate."""
    from tqdm import tqdm

    from agents.evaluation import episode_set
    from agents.rl import RLConfig, make_env

    env = make_env(RLConfig(design=design), split="test")
    held = defaultdict(list)
    try:
        for ep in tqdm(episode_set("test", episodes, seed=0), disable=not progress, desc=design):
            actions = np.random.default_rng(ep.seed).uniform(
                -1.0, 1.0, (tries, *env.action_space.shape)
            )
            outcomes = []
            for action in actions.astype(np.float32):
                _, info = env.reset(
                    seed=ep.seed, options={"object": ep.object, "elevation": ep.elevation_deg}
                )
                _, reward, *_ = env.step(action)
                outcomes.append(bool(reward > 0.5))
            held[info["category"]].append(outcomes)
    finally:
        env.close()
    rows = {category: _row(v) for category, v in sorted(held.items())}
    rows["all"] = _row([o for v in held.values() for o in v])
    return rows


def _row(episodes: list[list[bool]]) -> dict:
    """Episodes, the share any try held, and the per-try rate, of per-episode try outcomes."""
    return {
        "episodes": len(episodes),
        "held_by_any_try": float(np.mean([any(o) for o in episodes])),
        "per_try": float(np.mean(episodes)),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="top-down", choices=["top-down", "object-centric"])
    parser.add_argument("--tries", type=int, default=60, help="random actions per episode")
    parser.add_argument("--episodes", type=int, default=84, help="novel episodes")
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    with stdout_to_stderr():  # pybullet prints on stdout
        rows = ceiling(args.design, args.tries, args.episodes, not args.quiet)
    report = {
        "benchmark": "design_ceiling",
        "command": recorded_command(["experiments/design_ceiling.py", *argv]),
        "design": args.design,
        "tries_per_episode": args.tries,
        "categories": rows,
    }
    emit(report, args.out)
    parts = ", ".join(f"{c} {100 * r['held_by_any_try']:.0f} %" for c, r in rows.items())
    print(f"design_ceiling ({args.design}, {args.tries} random tries per episode): {parts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
