"""Whether a candidate critic passes the generalist's selection rule, from its measured JSONs.

The rule (fixed on 2026-12-19, before any candidate's result; experiments/README.md,
"Camera randomization"): a candidate replaces the shipped generalist only if

1. at the default camera CEM with it holds at least `MIN_VALIDATION` of the 302 validation
   episodes (``proposal_ablation.py --critic X --sets validation diverse-validation
   --antipodal-weights 0 --proposals shipped``; the shipped generalist held 275), and
2. it holds more than `SHIPPED_GRID` of the 1,512 episodes at the 9 non-default cameras of the
   grid on the validation objects (``camera_grid.py --planner cem:X --aims view --objects
   validation``, and ``diverse-validation``; 84 each).

This reads those three JSONs and counts; it runs nothing. For the record it also counts every
validation episode they hold, the grid's default camera included (1,982 episodes), which the
rule does not use.

The paired rule (fixed on 2026-12-21 at 17:15 UTC, before any result of a candidate judged by
it): rules 1 and 2 compare totals, and two candidates within a few episodes of each other
pass or fail by chance. With ``--baseline-validation`` and ``--baseline-grids`` (the same three
measurements of stage 2, whose JSONs carry per-episode records) a candidate replaces the
recommended planner only if

P1. over all 1,982 validation episodes, paired episode by episode with stage 2, it holds
    episodes stage 2 drops more often than the reverse, with a one-sided exact sign test
    (`agents.evaluation.paired_comparison`) below `PAIRED_ALPHA`;
P2. rule 1 holds (at least `MIN_VALIDATION` of the 302 at the default camera); and
P3. its median plan is at most 100 ms on an idle core (``grasp_success.py --methods ...``;
    not read here, the report says so).

Stage 2's three measurements with their records are committed as
``experiments/records/paired_stage2_*.json``; ``make -C experiments critic-select CRITIC=X
NAME=x PAIRED=1`` measures a candidate and judges it against them::

    python experiments/selection_rule.py --validation runs/select/validation_x.json \
        --grids runs/select/grid_validation_x.json runs/select/grid_diverse-validation_x.json \
        --baseline-validation experiments/records/paired_stage2_validation.json --baseline-grids \
        experiments/records/paired_stage2_grid_validation.json \
        experiments/records/paired_stage2_grid_diverse-validation.json

    python experiments/selection_rule.py --validation experiments/records/mined_validation_a.json \
        --grids experiments/records/mined_grid_validation_a.json \
        experiments/records/mined_grid_diverse-validation_a.json

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

# benchmarks/ holds the helpers these studies share with the standing benchmarks.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from _report import emit  # noqa: E402

MIN_VALIDATION = 273
"""Rule 1: the shipped generalist's 275 validation episodes minus 2."""
SHIPPED_GRID = 1413
"""Rule 2: what the shipped generalist held at the grid's non-default cameras."""
ROW = "critic / shipped"
"""The proposal ablation's row of CEM with the candidate and the shipped proposals."""
PAIRED_ALPHA = 0.05
"""Rule P1: the one-sided sign test's p-value must be below this."""


def held(rows: dict) -> int:
    """Episodes held over report rows that carry ``success`` (a rate) and ``episodes``."""
    return sum(round(r["success"] * r["episodes"]) for r in rows.values())


Source = str | pathlib.Path | dict
"""A benchmark's JSON: its path, or the report already read."""


def _read(source: Source) -> dict:
    return source if isinstance(source, dict) else json.loads(pathlib.Path(source).read_text())


def validation_held(source: Source) -> dict[str, int]:
    """Per validation set, the episodes CEM with the candidate held (a proposal_ablation JSON)."""
    sets = _read(source)["rows"][ROW]["sets"]
    return {name: held({name: row}) for name, row in sets.items()}


def grid_held(source: Source, default_camera: bool = False) -> int:
    """Episodes held at a camera_grid JSON's cameras other than the default (or at all)."""
    cameras = _read(source)["cameras"]
    return held(
        {k: v for k, v in cameras.items() if default_camera or k.split("/")[0] != "default"}
    )


def _grid_records(source: Source, prefix: str) -> dict[str, str | None]:
    return {
        f"{prefix}/{camera}": row.get("record") for camera, row in _read(source)["cameras"].items()
    }


def records(validation: Source, grids: list[Source], label: str = "") -> dict[str, str]:
    """Every episode record of the three measurements, keyed by set and camera, in order.

    ``label`` names the measurements in the error (their paths, when given as paths).

    Raises:
        SystemExit: for a JSON written before benchmarks kept records.
    """
    label = label or ", ".join(str(s) for s in (validation, *grids) if not isinstance(s, dict))
    out = {
        f"validation/{name}": row.get("record")
        for name, row in _read(validation)["rows"][ROW]["sets"].items()
    }
    for i, grid in enumerate(grids):
        out.update(_grid_records(grid, f"grid{i}"))
    missing = sorted(k for k, v in out.items() if v is None)
    if missing:
        raise SystemExit(
            f"no per-episode record at {missing[:3]} of {label}: measure again with this "
            "version's proposal_ablation.py and camera_grid.py"
        )
    return out


def paired(candidate: dict[str, str], baseline: dict[str, str]) -> dict:
    """`agents.evaluation.paired_comparison` of two `records` over all their episodes."""
    from agents.evaluation import paired_comparison

    if list(candidate) != list(baseline):
        raise SystemExit(
            "the candidate's and the baseline's measurements differ in sets or cameras: "
            f"{list(candidate)} against {list(baseline)}"
        )
    unequal = [k for k in candidate if len(candidate[k]) != len(baseline[k])]
    if unequal:
        raise SystemExit(f"the two measured different numbers of episodes at {unequal}")
    return paired_comparison("".join(candidate.values()), "".join(baseline.values()))


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--validation", required=True, help="the proposal_ablation JSON")
    parser.add_argument("--grids", nargs=2, required=True, help="the two camera_grid JSONs")
    parser.add_argument(
        "--baseline-validation", default=None, help="stage 2's proposal_ablation JSON (rule P)"
    )
    parser.add_argument(
        "--baseline-grids", nargs=2, default=None, help="stage 2's two camera_grid JSONs (rule P)"
    )
    parser.add_argument(
        "--novel",
        nargs=2,
        default=None,
        metavar=("CANDIDATE", "BASELINE"),
        help="two camera_grid JSONs of the novel objects: also report their paired comparison, "
        "for the record (the rule never reads it)",
    )
    parser.add_argument("--out", default=None, help="JSON path")
    args = parser.parse_args(argv)
    if (args.baseline_validation is None) != (args.baseline_grids is None):
        parser.error("the paired rule needs both --baseline-validation and --baseline-grids")
    read = {path: _read(path) for path in {args.validation, *args.grids}}  # each file once
    validation = validation_held(read[args.validation])
    grid = {path: grid_held(read[path]) for path in args.grids}
    grid_all = {path: grid_held(read[path], default_camera=True) for path in args.grids}
    passes = {
        "validation": sum(validation.values()) >= MIN_VALIDATION,
        "grid": sum(grid.values()) > SHIPPED_GRID,
    }
    report = {
        "command": "python experiments/selection_rule.py " + " ".join(argv or sys.argv[1:]),
        "validation_held": validation,
        "validation_total": sum(validation.values()),
        "grid_non_default_held": grid,
        "grid_total": sum(grid.values()),
        "grid_all_cameras_held": grid_all,
        "all_validation_episodes_held": sum(validation.values()) + sum(grid_all.values()),
        "thresholds": {"validation_at_least": MIN_VALIDATION, "grid_more_than": SHIPPED_GRID},
        "passes": passes,
        "replaces_shipped": all(passes.values()),
    }
    if args.baseline_validation is not None:
        candidate = records(
            read[args.validation], [read[p] for p in args.grids], f"{args.validation}, {args.grids}"
        )
        comparison = paired(candidate, records(args.baseline_validation, args.baseline_grids))
        report["paired"] = {
            **comparison,
            "alpha": PAIRED_ALPHA,
            "passes": {
                "P1_sign_test": comparison["p_one_sided"] < PAIRED_ALPHA,
                "P2_validation": passes["validation"],
            },
            "also_needs": "P3: the median plan at most 100 ms on an idle core (grasp_success.py)",
        }
        report["paired"]["passes_P1_P2"] = all(report["paired"]["passes"].values())
    if args.novel:  # measured after the verdict, for the record: the rule never reads it
        report["novel_for_the_record"] = paired(
            _grid_records(args.novel[0], "novel"), _grid_records(args.novel[1], "novel")
        )
    emit(report, args.out)
    if "paired" in report:
        p = report["paired"]
        print(
            f"selection_rule, paired: {p['held']} against {p['baseline_held']} of "
            f"{p['episodes']} episodes, {p['wins']} won / {p['losses']} lost, p = "
            f"{p['p_one_sided']:.3g} (< {PAIRED_ALPHA}: {p['passes']['P1_sign_test']}); "
            f"{'passes P1-P2' if p['passes_P1_P2'] else 'fails'} (P3: plan time)"
        )
    if "novel_for_the_record" in report:
        n = report["novel_for_the_record"]
        print(
            f"selection_rule, novel (for the record): {n['held']} against {n['baseline_held']} "
            f"of {n['episodes']}, {n['wins']} won / {n['losses']} lost, p = {n['p_one_sided']:.3g}"
        )
    print(
        f"selection_rule: validation {report['validation_total']} (>= {MIN_VALIDATION}: "
        f"{passes['validation']}), grid {report['grid_total']} (> {SHIPPED_GRID}: "
        f"{passes['grid']}): {'replaces' if report['replaces_shipped'] else 'keeps'} the shipped"
        f" (every validation episode: {report['all_validation_episodes_held']})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
