"""Dataset generation throughput: labelled grasps per second (renders included), 1 vs 2 workers.

Runs a representative sample of the `full` preset's own work units (one training unit per
category, styles cycling, plus novel-object units of three categories) with the full preset's
settings, once on 1 worker and once on 2, and projects the time of the whole `full` preset from
the per-split rates (train and test units cost differently) and the measured speed-up. For a
clutter preset (`--preset clutter`) the sample is `--clutter-units` units spread evenly over the
preset (packed and pile alternate), and the projection is the sample's mean grasps and seconds
per unit times the preset's units. Prints JSON, then a one-line summary.

    python benchmarks/dataset_throughput.py --out docs/benchmarks/dataset_throughput.json
    python benchmarks/dataset_throughput.py --preset clutter \
        --out docs/benchmarks/dataset_throughput_clutter.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import pathlib
import platform
import sys
import tempfile
import time

from _machine import recorded_command  # benchmarks/ is the script's folder, first on sys.path

from grasp_env.dataset.presets import load_preset
from grasp_env.dataset.runner import generate_dataset
from grasp_env.dataset.units import expected_grasps, plan_units, unit_pool
from grasp_env.objects import CATEGORIES, build_all

TEST_CATEGORIES = ("bowl", "mug", "teapot", "plate", "bottle", "cup", "sugarbowl")


def _spin(n: int = 20_000_000) -> float:
    start = time.perf_counter()
    x = 0
    for i in range(n):
        x += i
    return time.perf_counter() - start


def cpu_capacity() -> float:
    """How many cores the machine delivers right now to two busy processes (1.0 to 2.0).

    The cores are shared with other work; this puts the measured speed-up in context.
    """
    one = _spin()
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [1000, 1000])  # start both before timing
        start = time.perf_counter()
        pool.map(_spin, [20_000_000, 20_000_000])
        both = time.perf_counter() - start
    return 2.0 * one / both


def sample_units(preset, n_test: int, per_category: int) -> list[int]:
    """Unit ids: `per_category` training objects per category and `n_test` novel objects."""
    units = plan_units(preset)
    chosen, k = [], 0
    for category in CATEGORIES:  # the first training objects, styles cycling
        objects = sorted({u.object for u in units if u.category == category and not u.is_test})
        for name in objects[:per_category]:
            style = preset.styles[k % len(preset.styles)]
            k += 1
            chosen.append(next(u for u in units if u.object == name and u.style == style))
    for category in TEST_CATEGORIES[:n_test]:
        style = preset.styles[k % len(preset.styles)]
        k += 1
        chosen.append(
            next(u for u in units if u.category == category and u.is_test and u.style == style)
        )
    return [u.unit_id for u in chosen]


def sample_clutter_units(preset, n: int) -> list[int]:
    """`n` unit ids spread evenly over a clutter preset.

    At each of ``n // 2`` evenly spaced places an even and an odd unit: a packed and a pile one.
    """
    units = plan_units(preset)
    starts = [round(k * (len(units) - 2) / max(n // 2 - 1, 1)) for k in range(max(n // 2, 1))]
    return sorted({i + j for i in starts for j in (0, 1) if i + j < len(units)})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="full")
    parser.add_argument("--n-test", type=int, default=4, help="novel-object units in the sample")
    parser.add_argument("--per-category", type=int, default=2, help="training units/category")
    parser.add_argument(
        "--clutter-units", type=int, default=6, help="units sampled from a clutter preset"
    )
    parser.add_argument("--out", default=None, help="also write the JSON here")
    args = parser.parse_args()
    preset = load_preset(args.preset)
    units = plan_units(preset)
    clutter = preset.clutter is not None
    if clutter:
        ids = sample_clutter_units(preset, args.clutter_units)
        build_all(sorted({n for i in ids for n in unit_pool(preset, units[i])}), progress=False)
    else:
        ids = sample_units(preset, args.n_test, args.per_category)
        build_all(sorted({units[i].object for i in ids}), progress=False)
    runs = {}
    capacity = [cpu_capacity()]
    with tempfile.TemporaryDirectory(prefix="vrgrasp-bench-") as tmp:
        for workers in (1, 2):
            start = time.perf_counter()
            result = generate_dataset(
                preset,
                pathlib.Path(tmp) / f"w{workers}",
                workers=workers,
                progress=False,
                unit_ids=ids,
            )
            runs[workers] = (result, time.perf_counter() - start)
            capacity.append(cpu_capacity())
    one, wall1 = runs[1]
    two, wall2 = runs[2]
    if one["digest"] != two["digest"]:
        raise RuntimeError("1 and 2 workers produced different data")
    grasps = {"train": 0, "test": 0}
    seconds = {"train": 0.0, "test": 0.0}
    for key, entry in one["units"].items():
        grasps[entry["split"]] += entry["n_grasps"]
        seconds[entry["split"]] += one["unit_seconds"][int(key)]
    total = sum(grasps.values())
    rate1, rate2 = total / wall1, total / wall2
    speedup = rate2 / rate1
    split_rate = {s: grasps[s] / seconds[s] for s in grasps if seconds[s] > 0}
    full_grasps = {"train": 0, "test": 0}
    for u in units:
        full_grasps[u.split] += expected_grasps(preset, u)
    if clutter:  # a unit's grasps depend on its scenes: project from the sample's means
        full_grasps = {"train": round(total / len(ids) * len(units)), "test": 0}
        serial_s = seconds["train"] / len(ids) * len(units)
    else:
        serial_s = sum(full_grasps[s] / split_rate[s] for s in full_grasps)
    projected_min = serial_s / min(speedup, 2.0) / 60.0
    report = {
        "benchmark": "dataset_throughput",
        "preset": preset.name,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "sample_units": [f"{units[i].unit_id}:{units[i].object}/{units[i].style}" for i in ids],
        "command": recorded_command(sys.argv),
        "sample_grasps": grasps,
        "sample_views": one["totals"]["n_views"],
        "workers_1": {"wall_s": round(wall1, 2), "grasps_per_s": round(rate1, 2)},
        "workers_2": {"wall_s": round(wall2, 2), "grasps_per_s": round(rate2, 2)},
        "speedup_2_vs_1": round(speedup, 3),
        "cpu_capacity_cores_before_during_after": [round(c, 2) for c in capacity],
        "grasps_per_s_per_worker_by_split": {s: round(r, 2) for s, r in split_rate.items()},
        "full_preset_grasps": full_grasps,
        "projected_full_minutes_1_worker": round(serial_s / 60.0, 1),
        "projected_full_minutes_2_workers": round(projected_min, 1),
        "goal": (
            {"grasps_min": 300_000, "full_minutes_max": 150, "speedup_min": 1.8}
            if clutter
            else {"full_minutes_max": 60, "speedup_min": 1.8}
        ),
    }
    text = json.dumps(report, indent=1)
    print(text)
    if args.out:
        pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(args.out).write_text(text + "\n")
    print(
        f"dataset throughput: {rate1:.1f} grasps/s on 1 worker, {rate2:.1f} on 2 "
        f"({speedup:.2f}x); full preset ({sum(full_grasps.values())} grasps) projected "
        f"{projected_min:.0f} min on 2 workers"
    )


if __name__ == "__main__":
    main()
