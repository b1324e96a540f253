"""Label stability: FAST vs REFERENCE protocol agreement, and label flips under pose noise.

Run: `python benchmarks/label_stability.py` (about 2-4 minutes on one core; `--quick` for a
smoke run). For objects of every category it draws mesh grasps perturbed by 6 mm / 6
degrees (pre-grasp collisions skipped: geometry labels them the same under any protocol),
labels each with both protocols, and re-tries each with +-0.5 mm / +-1 degree noise to
measure how often the label flips. Prints JSON, then one line.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pybullet
from tqdm import tqdm

from grasp_env.labels import compare_protocols, flip_rate, sample_trial_poses
from grasp_env.objects import CATEGORIES, get_object, list_objects
from grasp_env.sim import FAST, World


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects-per-category", type=int, default=2)
    parser.add_argument("--trials-per-object", type=int, default=40)
    parser.add_argument("--flip-poses-per-object", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    parser.add_argument("--quick", action="store_true", help="tiny counts, for a smoke test")
    parser.add_argument(
        "--fast-changes",
        type=json.loads,
        default={},
        help="JSON of FAST fields to change, e.g. '{\"solver_iterations\": 30}'",
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.objects_per_category, args.trials_per_object, args.flip_poses_per_object = 1, 6, 2

    fast = FAST.with_changes(**args.fast_changes)
    rng = np.random.default_rng(args.seed)
    names = [n for c in CATEGORIES for n in list_objects(category=c)[: args.objects_per_category]]
    per_category: dict[str, dict] = {}
    totals = {"n": 0, "agree": 0, "n_contact": 0, "agree_contact": 0, "flips": 0, "trials": 0}
    start = time.perf_counter()
    world = World(fast)
    for name in tqdm(names, desc="objects", file=sys.stderr):
        asset = get_object(name)
        world.load_object(str(asset.urdf_path), (0.0, 0.0, 0.0005))
        world.settle()
        sample = sample_trial_poses(world, name, args.trials_per_object, rng)
        agreement = compare_protocols(world, sample, first=fast)
        flip_sample = sample_trial_poses(world, name, args.flip_poses_per_object, rng)
        flips = flip_rate(world, flip_sample, rng, protocol=fast)
        cat = per_category.setdefault(
            asset.category,
            {
                "n": 0,
                "agree": 0,
                "n_contact": 0,
                "agree_contact": 0,
                "successes_reference": 0,
                "flips": 0,
                "trials": 0,
            },
        )
        for key in ("n", "agree", "n_contact", "agree_contact"):
            cat[key] += agreement[key]
            totals[key] += agreement[key]
        cat["successes_reference"] += agreement["successes"]["reference"]
        for key in ("flips", "trials"):
            cat[key] += flips[key]
            totals[key] += flips[key]
    world.close()
    for cat in per_category.values():
        cat["agreement"] = cat["agree"] / max(1, cat["n"])
        cat["agreement_contact"] = cat["agree_contact"] / max(1, cat["n_contact"])
        cat["flip_rate"] = cat["flips"] / max(1, cat["trials"])
    result = {
        "benchmark": "label_stability",
        "agreement": totals["agree"] / max(1, totals["n"]),
        "agreement_non_collision": totals["agree_contact"] / max(1, totals["n_contact"]),
        "goal_agreement": 0.97,
        "flip_rate_0p5mm_1deg": totals["flips"] / max(1, totals["trials"]),
        "trials": totals["n"],
        "non_collision_trials": totals["n_contact"],
        "flip_trials": totals["trials"],
        "per_category": per_category,
        "objects": names,
        "seconds": round(time.perf_counter() - start, 1),
        "config": vars(args) | {"out": str(args.out) if args.out else None},
        "machine": {"python": platform.python_version(), "pybullet": pybullet.getAPIVersion()},
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(
        f"label stability: FAST agrees with REFERENCE on {100 * result['agreement']:.1f} % of "
        f"{result['trials']} trials ({100 * result['agreement_non_collision']:.1f} % of the "
        f"{result['non_collision_trials']} non-collision ones; goal 97 %); labels flip in "
        f"{100 * result['flip_rate_0p5mm_1deg']:.1f} % of re-tries under +-0.5 mm / +-1 deg"
    )
    return result


if __name__ == "__main__":
    main()
