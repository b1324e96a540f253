"""How far the view aim's and the content aim's placement points lie apart at a camera.

The critic's ``aim="auto"`` (`critic.views`) keeps the view's placement point (where the
optical axis meets the trained aim height) unless the content's (the centre of the object's
visible points) lies more than `critic.views.AUTO_TOLERANCE_M` from it. At a camera aimed like
the trained one the view's point is exact, so their distance there is the content estimate's
own error, and the episodes where it exceeds the tolerance are the ones where ``"auto"`` would
differ from ``"view"``. This resets every episode of the grasp-success benchmark's sets (the
same seeded episodes, `agents.evaluation.episode_set`) and measures that distance, split along
and across the camera's horizontal viewing direction (the hidden far side of an object pulls
the content's point towards the camera, along it), and lists the episodes beyond the
tolerance; no planning, no trial (about a minute on one core).

    python experiments/aim_agreement.py --out experiments/records/aim_agreement.json
    python experiments/aim_agreement.py --camera aim-0.05   # a camera aimed 5 cm up instead of 9

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

# benchmarks/ holds the helpers these studies share with the standing benchmarks.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from _report import emit  # noqa: E402
from camera_grid import ALL_CAMERAS, make_env  # noqa: E402

SETS: dict[str, int] = {"novel": 252, "train": 200, "kuka-test": 400, "extra": 24}
"""The grasp-success benchmark's sets and their episode counts."""


def offsets(set_name: str, episodes: int, camera: str) -> dict[str, np.ndarray]:
    """Per episode, where the content aim's placement point lies from the view aim's.

    Returns:
        {"gap_m": (N,) the length of `critic.views.aim_offset` (= `aim_gap`), "along_m": (N,) its
        component along the camera's horizontal viewing direction (negative: the content's
        point lies nearer the camera, as the object's hidden far side pulls it), "object":
        (N,) names, "elevation_deg": (N,)}.
    """
    from agents.evaluation import episode_set, evaluation_objects
    from critic.views import aim_offset
    from grasp_env.camera import CameraConfig, cam2world_gl

    trained = CameraConfig()  # the shipped critics' camera
    env = make_env(camera, "none")
    rows: dict[str, list] = {"gap_m": [], "along_m": [], "object": [], "elevation_deg": []}
    try:
        for ep in episode_set(evaluation_objects(set_name), episodes, seed=0):
            obs, _ = env.reset(
                seed=ep.seed, options={"object": ep.object, "elevation": ep.elevation_deg}
            )
            offset = aim_offset(obs, trained)
            forward = -cam2world_gl(obs["view_matrix"])[:2, 2]  # the camera looks down -z
            rows["gap_m"].append(float(np.linalg.norm(offset)))  # = critic.views.aim_gap
            rows["along_m"].append(float(offset @ forward / np.linalg.norm(forward)))
            rows["object"].append(ep.object)
            rows["elevation_deg"].append(ep.elevation_deg)
    finally:
        env.close()
    return {k: np.asarray(v) for k, v in rows.items()}


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    from critic.views import AUTO_TOLERANCE_M

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camera", default="default", choices=list(ALL_CAMERAS))
    parser.add_argument("--out", default=None, help="JSON path")
    args = parser.parse_args(argv)
    rows = {}
    for name, episodes in SETS.items():
        found = offsets(name, episodes, args.camera)
        mm, along = 1000.0 * found["gap_m"], 1000.0 * found["along_m"]
        beyond = mm > 1000.0 * AUTO_TOLERANCE_M
        rows[name] = {
            "episodes": len(mm),
            "median_mm": round(float(np.median(mm)), 1),
            "p99_mm": round(float(np.percentile(mm, 99)), 1),
            "max_mm": round(float(mm.max()), 1),
            "median_abs_along_mm": round(float(np.median(np.abs(along))), 1),
            "median_abs_across_mm": round(
                float(np.median(np.sqrt(np.maximum(mm**2 - along**2, 0.0)))), 1
            ),
            "beyond_tolerance": int(beyond.sum()),
            "beyond_tolerance_episodes": [
                {
                    "object": str(found["object"][i]),
                    "elevation_deg": float(found["elevation_deg"][i]),
                    "gap_mm": round(float(mm[i]), 1),
                    "along_mm": round(float(along[i]), 1),
                }
                for i in np.flatnonzero(beyond)
            ],
        }
    report = {
        "command": "python experiments/aim_agreement.py " + " ".join(argv or sys.argv[1:]),
        "camera": args.camera,
        "auto_tolerance_mm": 1000.0 * AUTO_TOLERANCE_M,
        "sets": rows,
    }
    emit(report, args.out)
    beyond = sum(r["beyond_tolerance"] for r in rows.values())
    episodes = sum(r["episodes"] for r in rows.values())
    worst = max(r["max_mm"] for r in rows.values())
    print(
        f"aim_agreement ({args.camera}): {beyond} of {episodes} episodes beyond the auto aim's "
        f"{1000 * AUTO_TOLERANCE_M:.0f} mm; at most {worst:.1f} mm apart"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
