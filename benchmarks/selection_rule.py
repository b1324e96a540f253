"""Whether a candidate critic passes the generalist's selection rule, from its measured JSONs.

The rule (fixed on 2026-12-19, before any candidate's result; the README's "Training under
camera randomization"): a candidate replaces the shipped generalist only if

1. at the default camera CEM with it holds at least `MIN_VALIDATION` of the 302 validation
   episodes (``proposal_ablation.py --critic X --sets validation diverse-validation
   --antipodal-weights 0 --proposals shipped``; the shipped generalist held 275), and
2. it holds more than `SHIPPED_GRID` of the 1,512 episodes at the 9 non-default cameras of the
   grid on the validation objects (``camera_grid.py --planner cem:X --aims view --objects
   validation``, and ``diverse-validation``; 84 each).

This reads those three JSONs and counts; it runs nothing. For the record it also counts every
validation episode they hold, the grid's default camera included (1,982 episodes), which the
rule does not use.

    python benchmarks/selection_rule.py --validation docs/benchmarks/mined_validation_a.json \
        --grids docs/benchmarks/mined_grid_validation_a.json \
        docs/benchmarks/mined_grid_diverse-validation_a.json

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from _report import emit  # benchmarks/ is the script's folder, first on sys.path

MIN_VALIDATION = 273
"""Rule 1: the shipped generalist's 275 validation episodes minus 2."""
SHIPPED_GRID = 1413
"""Rule 2: what the shipped generalist held at the grid's non-default cameras."""
ROW = "critic / shipped"
"""The proposal ablation's row of CEM with the candidate and the shipped proposals."""


def held(rows: dict) -> int:
    """Episodes held over report rows that carry ``success`` (a rate) and ``episodes``."""
    return sum(round(r["success"] * r["episodes"]) for r in rows.values())


def validation_held(path: str | pathlib.Path) -> dict[str, int]:
    """Per validation set, the episodes CEM with the candidate held (a proposal_ablation JSON)."""
    sets = json.loads(pathlib.Path(path).read_text())["rows"][ROW]["sets"]
    return {name: held({name: row}) for name, row in sets.items()}


def grid_held(path: str | pathlib.Path, default_camera: bool = False) -> int:
    """Episodes held at a camera_grid JSON's cameras other than the default (or at all)."""
    cameras = json.loads(pathlib.Path(path).read_text())["cameras"]
    return held(
        {k: v for k, v in cameras.items() if default_camera or k.split("/")[0] != "default"}
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--validation", required=True, help="the proposal_ablation JSON")
    parser.add_argument("--grids", nargs=2, required=True, help="the two camera_grid JSONs")
    parser.add_argument("--out", default=None, help="JSON path")
    args = parser.parse_args(argv)
    validation = validation_held(args.validation)
    grid = {path: grid_held(path) for path in args.grids}
    grid_all = {path: grid_held(path, default_camera=True) for path in args.grids}
    passes = {
        "validation": sum(validation.values()) >= MIN_VALIDATION,
        "grid": sum(grid.values()) > SHIPPED_GRID,
    }
    report = {
        "command": "python benchmarks/selection_rule.py " + " ".join(argv or sys.argv[1:]),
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
    emit(report, args.out)
    print(
        f"selection_rule: validation {report['validation_total']} (>= {MIN_VALIDATION}: "
        f"{passes['validation']}), grid {report['grid_total']} (> {SHIPPED_GRID}: "
        f"{passes['grid']}): {'replaces' if report['replaces_shipped'] else 'keeps'} the shipped"
        f" (every validation episode: {report['all_validation_episodes_held']})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
