"""The critics' accuracy on the novel tableware at the dataset's camera and at random cameras.

The camera grid (`camera_grid.py`) measures whole plans, 84 episodes a camera, so its intervals
are about 10 points wide. This measures the critic alone on every grasp of the novel objects'
evaluation sets (50 % successes each), twice: through the dataset's own camera (``--data``,
e.g. ``data/full``) and through the random cameras of its reshoot (``--cams``, made by
``vrgrasp dataset reshoot``: the same scenes and labels, every view rendered again at a distance
of 0.3-1.0 m and a field of view of 30-80 degrees, its aim moved by up to 3 cm). Every view is
resampled into the critic's camera as an observation would be (`critic.views`), so the gap
between the two columns is what camera variation costs the critic; rows at random cameras are
also split by the view's distance (eye to the point 10 cm above the placement point, metres)
and field of view.

``--aim view`` (this script's default, the aim its first records were measured with)
places the critic's grid where the optical axis meets the trained aim height (9 cm), so a
reshoot whose aim height varies (``reshoot``'s default 5-15 cm) puts the grid centimetres off
the object, the more so the lower the camera (a median 9.4 cm at 15 degrees, 2.7 cm at 60, on
`data/full`'s reshoot; ``--placement-only`` prints these): that column then measures the aim as
much as the camera. ``--aim content`` places the grid from the object's visible points instead,
and a reshoot made with ``--target-height 0.09 0.09`` keeps the trained aim height, so either
separates what distance and field of view cost from what the aim costs. ``--aim auto``, the
shipped critics' own default (`critic.api.scoring_aim`), takes the view's placement unless the
visible points put it more than 3 cm elsewhere; the aim applies to both columns (with ``view``
the dataset's own views pass through untouched).

    python benchmarks/camera_accuracy.py --critics generalist --data data/full \
        --cams data/full-cams --allow-incomplete --aim auto \
        --out docs/benchmarks/camera_accuracy_auto.json
    python benchmarks/camera_accuracy.py --cams data/full-cams --placement-only \
        --out docs/benchmarks/camera_accuracy_placement.json

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np
from _report import emit  # benchmarks/ is the script's folder, first on sys.path

from critic.views import AIMS

DISTANCE_BINS: tuple[float, ...] = (0.3, 0.45, 0.6, 0.8, 1.05)
FOV_BINS: tuple[float, ...] = (30.0, 45.0, 60.0, 80.0)


def view_cameras(root: str | pathlib.Path, split: str = "test") -> dict[str, np.ndarray]:
    """Distance (m), vertical field of view (degrees) and view-aim error of every view.

    Args:
        root: A dataset folder.
        split: The split packed (`critic.data.pack_scenes`' order: units by id, views in order).

    Returns:
        {"distance": (V,), "fov_deg": (V,), "elevation_deg": (V,), "view_aim_error": (V,)}
        float64; the last is how far (horizontally, metres) the view aim puts the placement
        point from the true one, assuming the dataset camera's aim height.
    """
    from critic.grid import placement_from_view
    from grasp_env.dataset.storage import load_shard, read_manifest
    from grasp_env.dataset.units import split_selection

    root = pathlib.Path(root)
    wanted = split_selection(split)
    manifest = read_manifest(root)
    aim_height = manifest["camera"]["target_height"]
    units = manifest["units"]
    rows: dict[str, list[float]] = {
        k: [] for k in ("distance", "fov_deg", "elevation_deg", "view_aim_error")
    }
    for key in sorted(int(k) for k in units):
        entry = units[str(key)]
        if entry["split"] not in wanted:
            continue
        shard = load_shard(root / entry["file"], images=False)
        views, placement = shard["views"], shard["scenes"]["placement"]
        for view, proj, scene, elevation in zip(
            views["view_matrix"],
            views["projection_matrix"],
            views["scene"],
            views["elevation_deg"],
            strict=True,
        ):
            view = view.astype(np.float64)
            eye = np.linalg.inv(view.reshape(4, 4).T)[:3, 3]
            rows["distance"].append(np.linalg.norm(eye - (placement[scene] + [0.0, 0.0, 0.1])))
            rows["fov_deg"].append(np.degrees(2.0 * np.arctan(1.0 / proj[5])))
            rows["elevation_deg"].append(float(elevation))
            found = np.asarray(placement_from_view(view, aim_height)).ravel()
            rows["view_aim_error"].append(np.linalg.norm(found[:2] - placement[scene][:2]))
    return {k: np.asarray(v, np.float64) for k, v in rows.items()}


def view_aim_errors(cameras: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Per elevation, the median and 90th percentile of `view_cameras`' view-aim error, cm."""
    out = {}
    for elevation in sorted(np.unique(cameras["elevation_deg"])):
        cm = 100.0 * cameras["view_aim_error"][cameras["elevation_deg"] == elevation]
        out[f"{elevation:g}"] = {
            "median_cm": round(float(np.median(cm)), 1),
            "p90_cm": round(float(np.percentile(cm, 90)), 1),
        }
    return out


def novel_units(*roots: str | pathlib.Path) -> dict[str, int]:
    """How many units of the novel objects each folder has finished (105 in a complete full)."""
    from grasp_env.dataset.storage import read_manifest
    from grasp_env.dataset.units import split_selection

    wanted = split_selection("test")
    return {
        str(root): sum(e["split"] in wanted for e in read_manifest(root)["units"].values())
        for root in roots
    }


def summary(scored: dict[str, np.ndarray], rows: np.ndarray) -> dict:
    """Accuracy (%), ROC-AUC and grasp count of the scored rows selected by ``rows``."""
    from critic.evaluate import roc_auc

    correct = (scored["probability"][rows] > 0.5) == (scored["success"][rows] > 0.5)
    return {
        "accuracy": round(100.0 * float(correct.mean()), 2),
        "auc": round(roc_auc(scored["probability"][rows], scored["success"][rows]), 4),
        "n": int(rows.sum()),
    }


def binned(scored: dict, values: np.ndarray, edges: tuple[float, ...]) -> dict[str, dict]:
    """`summary` per bin of a per-view value."""
    per_row = values[scored["view"]]
    out = {}
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        rows = (per_row >= low) & (per_row < high)
        if rows.any():
            out[f"{low:g}-{high:g}"] = summary(scored, rows)
    return out


def evaluate(
    critic_name: str,
    data: str,
    cams: str,
    progress: bool,
    allow_incomplete: bool = False,
    aim: str = "view",
) -> dict:
    """One critic's accuracy at the dataset's camera and at the reshoot's cameras.

    ``aim``: where the views are resampled to (`critic.views.AIMS`); with ``"view"`` the
    dataset's own views pass through untouched.
    """
    import critic
    from critic.data import pack_scenes
    from critic.evaluate import score_scenes

    start = time.perf_counter()
    grader = critic.load(critic_name)
    row: dict = {}
    for label, root in (("dataset_camera", data), ("random_cameras", cams)):
        scenes = pack_scenes(
            root,
            "test",
            progress=progress,
            allow_incomplete=allow_incomplete,
            aim=aim,
        )
        scored = score_scenes(grader, scenes, progress=progress)
        everything = np.ones(len(scored["success"]), bool)
        row[label] = summary(scored, everything)
        row[label]["by_elevation"] = {
            f"{e:g}": summary(scored, np.isclose(scored["elevation"], e))
            for e in sorted(np.unique(scored["elevation"]))
        }
        if label == "random_cameras":
            cameras = view_cameras(root)
            row[label]["by_distance_m"] = binned(scored, cameras["distance"], DISTANCE_BINS)
            row[label]["by_fov_deg"] = binned(scored, cameras["fov_deg"], FOV_BINS)
            row[label]["view_aim_error_by_elevation"] = view_aim_errors(cameras)
    row["cost_points"] = round(
        row["dataset_camera"]["accuracy"] - row["random_cameras"]["accuracy"], 2
    )
    row["wall_s"] = round(time.perf_counter() - start, 1)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--critics", nargs="+", default=["generalist"], help="shipped names or critic files"
    )
    parser.add_argument("--data", default="data/full", help="the dataset (its own camera)")
    parser.add_argument("--cams", default="data/full-cams", help="its reshoot (random cameras)")
    parser.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="the finished units of unfinished folders (the report counts the novel units)",
    )
    parser.add_argument(
        "--aim",
        choices=AIMS,
        default="view",
        help="where the views are resampled to (critic.views.AIMS; default view; the critics "
        "score with auto)",
    )
    parser.add_argument(
        "--placement-only",
        action="store_true",
        help="only where the view aim places the grid on the reshoot's views (no critic)",
    )
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    units = novel_units(args.data, args.cams)
    if args.placement_only:
        errors = view_aim_errors(view_cameras(args.cams))
        report = {
            "command": "python benchmarks/camera_accuracy.py " + " ".join(argv or sys.argv[1:]),
            "cams": args.cams,
            "novel_units": units,
            "view_aim_error_by_elevation": errors,
        }
        emit(report, args.out)
        line = ", ".join(f"{e} deg {r['median_cm']:.1f} cm" for e, r in errors.items())
        print(f"camera_accuracy (view aim's placement error, median): {line}")
        return 0

    import torch

    torch.set_num_threads(1)
    rows = {
        name: evaluate(name, args.data, args.cams, not args.quiet, args.allow_incomplete, args.aim)
        for name in args.critics
    }
    report = {
        "command": "python benchmarks/camera_accuracy.py " + " ".join(argv or sys.argv[1:]),
        "data": args.data,
        "cams": args.cams,
        "novel_units": units,
        "aim": args.aim,
        "critics": rows,
    }
    emit(report, args.out)
    line = ", ".join(
        f"{name} {r['dataset_camera']['accuracy']:.1f} -> {r['random_cameras']['accuracy']:.1f} %"
        for name, r in rows.items()
    )
    print(f"camera_accuracy (novel tableware, dataset camera -> random cameras): {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
