"""Where CEM's proposals come from, and what it ranks them by, on objects beyond tableware.

CEM with a critic (default: the refined one), varying two things (issue 13, section 3):

- the first round's proposals: the shipped mix (80 % from the grasp prior, 20 % geometric),
  or with a share replaced by the antipodal heuristic's picks from the depth cloud
  (`CEMConfig.antipodal_fraction`);
- the score: the critic alone, or the critic times a power of the antipodal score
  (`agents.scoring.ProductScorer`; ``--antipodal-weights``, default the square root).

Sets (``--sets``): the 21 novel tableware objects; KukaDiverseObjectEnv's test objects
(pybullet_data's `random_urdfs` numbered ...0, never trained on); pybullet_data's duck, teddy and
mug; and, to choose a mix on, the critics' validation objects, held out of training, of the
grasp prior and of mining (``validation``: the 7 tableware ones,
`grasp_env.objects.VALIDATION_OBJECTS`; ``diverse-validation``: the 67 diverse-train ones,
`grasp_env.objects.DIVERSE_VALIDATION_OBJECTS`). The antipodal heuristic alone is the
reference row. Every set is a fixed seeded episode set
(`agents.evaluation.episode_set`), the same for every row; success carries its 95 % Wilson
interval and does not depend on what else runs on the machine.

    python experiments/proposal_ablation.py --out experiments/records/proposal_ablation.json
    python experiments/proposal_ablation.py --critic generalist --sets validation \
        diverse-validation --antipodal-weights 0 --proposals shipped antipodal-10 antipodal-20 \
        antipodal-40 --out experiments/records/proposal_validation_generalist.json
        # how the generalist's mix was checked on objects it was not chosen on

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

# benchmarks/ holds the helpers these studies share with the standing benchmarks.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from _report import CEM_HELP, cem_changes, emit  # noqa: E402
from _sets import SETS, set_objects  # noqa: E402

PROPOSALS: dict[str, dict] = {
    "shipped": {},
    "antipodal-10": {"prior_fraction": 0.7, "antipodal_fraction": 0.1},
    "antipodal-20": {"prior_fraction": 0.6, "antipodal_fraction": 0.2},
    "antipodal-30": {"prior_fraction": 0.5, "antipodal_fraction": 0.3},
    "antipodal-40": {"prior_fraction": 0.4, "antipodal_fraction": 0.4},
}
"""First-round mixes: prior / antipodal / geometric shares (geometric: the rest, 20 %)."""


def make_planner(critic_obj, antipodal_weight: float, proposals: str, cem: dict | None = None):
    """CEM over the critic times ``antipodal ** antipodal_weight`` (0: the critic alone).

    ``cem``: further `agents.cem.CEMConfig` fields changed (``--cem``).
    """
    from agents import AntipodalScorer, CEMConfig, CEMPlanner
    from agents.cem import reconfigured
    from agents.scoring import ProductScorer

    target = critic_obj
    if antipodal_weight > 0:
        target = ProductScorer(critic_obj, AntipodalScorer(), (1.0, antipodal_weight))
    planner = CEMPlanner(target, CEMConfig(**PROPOSALS[proposals]))
    return reconfigured(planner, cem) if cem else planner


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--critic",
        default="geometry-aware-refined",
        help="a shipped critic's name, a critic file, or an ensemble of them joined by '+' "
        "(agents.planners.build_scorer)",
    )
    parser.add_argument("--novel", type=int, default=84, help="episodes on the novel objects")
    parser.add_argument("--kuka", type=int, default=100, help="episodes on Kuka's test objects")
    parser.add_argument("--extra", type=int, default=12, help="episodes on duck, teddy, mug")
    parser.add_argument(
        "--validation", type=int, default=168, help="episodes on the 7 tableware validation objects"
    )
    parser.add_argument(
        "--diverse-validation",
        type=int,
        default=134,
        help="episodes on the 67 diverse validation objects",
    )
    parser.add_argument("--sets", nargs="+", default=["novel", "kuka-test", "extra"], choices=SETS)
    parser.add_argument(
        "--antipodal-weights",
        nargs="+",
        type=float,
        default=[0.0, 0.5],
        help="exponents of the antipodal score in the product (0: the critic alone)",
    )
    parser.add_argument("--proposals", nargs="+", default=list(PROPOSALS), choices=PROPOSALS)
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--cem", default=None, help=CEM_HELP)
    args = parser.parse_args(argv)
    cem = cem_changes(args.cem)

    import gymnasium as gym
    import torch

    torch.set_num_threads(1)
    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents import AntipodalPlanner, planners
    from agents.evaluation import episode_record, episode_set, run_episodes, summarize

    sizes = {
        "novel": args.novel,
        "kuka-test": args.kuka,
        "extra": args.extra,
        "validation": args.validation,
        "diverse-validation": args.diverse_validation,
    }
    sets = {name: episode_set(set_objects(name), sizes[name], seed=0) for name in args.sets}
    loaded = planners.build_scorer(args.critic)  # a critic's name or file, or "a+b"
    rows: dict = {"antipodal heuristic": {"planner": AntipodalPlanner(seed=0)}}
    for weight in args.antipodal_weights:
        scorer = "critic" if weight == 0 else f"critic x antipodal^{weight:g}"
        for proposals in args.proposals:
            rows[f"{scorer} / {proposals}"] = {
                "planner": make_planner(loaded, weight, proposals, cem),
                "proposals": PROPOSALS[proposals],
                "antipodal_weight": weight,
            }
    env = gym.make("VRGrasp-v0")
    report_rows: dict = {}
    try:
        for name, row in rows.items():
            out = {
                "proposals": row.get("proposals"),
                "antipodal_weight": row.get("antipodal_weight"),
                "sets": {},
            }
            for set_name, episodes in sets.items():
                results = run_episodes(
                    env, row["planner"], episodes, not args.quiet, desc=f"{name} {set_name}"
                )
                s = summarize(results)
                out["sets"][set_name] = {
                    k: s[k] for k in ("episodes", "success", "ci95", "outcomes")
                }
                out["sets"][set_name]["plan_ms_median"] = s["plan_ms"]["median"]
                out["sets"][set_name]["record"] = episode_record(results)
                print(f"  {name:40s} {set_name:9s} {s['success']:6.1%}", file=sys.stderr)
            report_rows[name] = out
    finally:
        env.close()
    report = {
        "benchmark": "proposal_ablation",
        "command": "python experiments/proposal_ablation.py " + " ".join(argv or sys.argv[1:]),
        "critic": args.critic,
        "cem": cem,
        "episodes": {k: len(v) for k, v in sets.items()},
        "rows": report_rows,
    }
    emit(report, args.out)
    print(
        "proposal_ablation: "
        + "; ".join(
            f"{name} " + " / ".join(f"{r['sets'][s]['success']:.1%}" for s in sets)
            for name, r in report_rows.items()
        )
        + f" ({' / '.join(sets)})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
