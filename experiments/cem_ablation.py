r"""What closes the gap between the critic's score and the simulator: CEM variants, measured.

A planner exploits its scorer's blind spots, so CEM's choice fails more often than the critic's
accuracy suggests. This runs CEM with the geometry-aware critic in the configurations the
issue asked to compare, on the critic's 7 validation objects (held out of training, of the
grasp prior and of mining: where the configuration was chosen) and on the 21 novel objects
(reported, never tuned on):

- ``plain``: geometric proposals, the single best pose (no robust selection, no prior);
- ``robust``: + re-scoring the best poses' neighbourhoods (`CEMConfig.robust_candidates`);
- ``prior``: + proposals from the grasp prior (`agents.prior`), the shipped default;
- ``prior-only``: every proposal from the prior;
- ``refined``: the default planner over a critic refined on mined failures (``--refined``: the
  shipped ``geometry-aware-refined`` or a checkpoint of ``vrgrasp critic train-outcome --init
  geometry-aware --extra-data ...``).

    python experiments/cem_ablation.py --refined geometry-aware-refined \
        --out experiments/records/cem_ablation.json
    python experiments/cem_ablation.py --refined geometry-aware-refined --sets validation \
        --episodes 168          # how the shipped refined critic was chosen

Prints the JSON and a one-line summary. Planning time is the business of
`benchmarks/grasp_success.py`; this script reports success only, which does not depend on
what else runs on the machine (every plan is seeded).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

# benchmarks/ holds the helpers these studies share with the standing benchmarks.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from _report import emit  # noqa: E402

VARIANTS = {
    "plain": {"prior_fraction": 0.0, "robust_candidates": 0},
    "robust": {"prior_fraction": 0.0},
    "prior": {},
    "prior-only": {"prior_fraction": 1.0},
}


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=84, help="per set (default 84)")
    parser.add_argument("--refined", default=None, help="a refined critic's checkpoint")
    parser.add_argument("--sets", nargs="+", default=["validation", "novel"])
    parser.add_argument("--out", default=None, help="JSON path")
    args = parser.parse_args(argv)

    import gymnasium as gym
    import torch

    torch.set_num_threads(1)
    import critic
    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents.cem import CEMConfig, CEMPlanner
    from agents.evaluation import episode_set, run_episodes, summarize
    from grasp_env.objects import VALIDATION_OBJECTS

    sources = {"validation": list(VALIDATION_OBJECTS), "novel": "test"}
    runs = {name: ("geometry-aware", CEMConfig(**kw)) for name, kw in VARIANTS.items()}
    if args.refined:
        runs["refined"] = (args.refined, CEMConfig())
    env = gym.make("VRGrasp-v0")
    critics = {spec: critic.load(spec) for spec, _ in runs.values()}
    rows: dict = {}
    for name, (spec, config) in runs.items():
        rows[name] = {
            "critic": spec,
            "config": {
                "prior_fraction": config.prior_fraction,
                "robust_candidates": config.robust_candidates,
            },
        }
        for set_name in args.sets:
            episodes = episode_set(sources[set_name], args.episodes, seed=0)
            results = run_episodes(
                env, CEMPlanner(critics[spec], config), episodes, desc=f"{name} {set_name}"
            )
            s = summarize(results)
            rows[name][set_name] = {k: s[k] for k in ("episodes", "success", "ci95", "outcomes")}
            rows[name][set_name]["by_category"] = {
                c: round(v["success"], 3) for c, v in s["by_category"].items()
            }
            print(f"  {name:10s} {set_name:10s} {s['success']:.1%}", file=sys.stderr)
    env.close()
    report = {
        "benchmark": "cem_ablation",
        "command": "python experiments/cem_ablation.py " + " ".join(argv or sys.argv[1:]),
        "sets": {k: sources[k] for k in args.sets},
        "rows": rows,
    }
    emit(report, args.out)
    print(
        "cem_ablation: "
        + "; ".join(
            f"{name} " + " / ".join(f"{row[s]['success']:.1%}" for s in args.sets)
            for name, row in rows.items()
        )
        + f" ({' / '.join(args.sets)})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
