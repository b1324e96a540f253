"""CEM with a critic on the 21 novel objects, seen through other cameras than the trained one.

Each camera of the grid changes one thing from the default (0.5 m, fov 45 degrees, 128 x 128):
the distance, the field of view or the resolution (and aspect). Every camera runs the same
seeded episodes (`agents.evaluation.episode_set("test", N, seed=0)`), and each observation is
resampled into the critic's own camera (`critic.views`) with the critic aiming where the
camera's optical axis says (``aim="view"``) or at the object's visible points
(``aim="content"``). Success carries its 95 % Wilson interval; success, unlike plan time, does
not depend on what else runs on the machine (every plan is seeded).

    python benchmarks/camera_grid.py --planner cem-generalist --aims auto --episodes 252 \
        --out docs/benchmarks/camera_grid_generalist_252_auto.json   # the docs' grid, ~30 minutes
    python benchmarks/camera_grid.py --episodes 21 --cameras default fov-60   # a quick look

``--cameras aim-0.05 aim-0.15`` (`AIM_CAMERAS`, not in the default grid) aims the camera 5 or
15 cm above the placement point instead of the trained 9 cm, where the view aim misplaces the
critic's grid and the content aim does not.

With ``aim="content"`` each row also reports how far the content aim's placement point (the
visible points' bounding-box centre) and, for comparison, their centroid lie from the true one.

``--real-frames`` hands the planner each frame as a real camera would: converted to OpenCV
conventions with depth in uint16 millimetres (`grasp_env.to_opencv`) and rebuilt by
`critic.observation_from_rgbd` without its mask (the object segmented above the fitted table
plane), so a row measures the whole real-camera path against the renderer's own frames.

    python benchmarks/camera_grid.py --planner cem-generalist --cameras default --aims auto \
        --real-frames --out docs/benchmarks/camera_grid_real_frames_generalist_auto.json

``--depth-noise default`` (or ``giga``) corrupts every frame's depth with a real sensor's noise
(`grasp_env.depth_noise.DepthNoise()`, RealSense-like, or `DepthNoise.giga()`): VRGrasp-v0's
``depth_noise`` argument, seeded by the episode, so every planner sees the same noisy frames.

``--objects validation`` (or ``diverse-validation``) runs the grid on objects held out of every
critic's training instead of the novel ones, so critics are chosen without the benchmark's set.

Prints the JSON and a one-line summary.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from _report import CEM_HELP, cem_changes, emit  # the script's folder is on sys.path
from _sets import set_objects

from critic.views import AIMS

CAMERAS: dict[str, dict] = {
    "default": {},
    "distance-0.35": {"distance": 0.35},
    "distance-0.7": {"distance": 0.7},
    "distance-0.9": {"distance": 0.9},
    "fov-35": {"fov_deg": 35.0},
    "fov-60": {"fov_deg": 60.0},
    "fov-75": {"fov_deg": 75.0},
    "96x96": {"width": 96, "height": 96},
    "256x256": {"width": 256, "height": 256},
    "640x480": {"width": 640, "height": 480},
}
"""The issue's grid: one change from the default camera each."""
AIM_CAMERAS: dict[str, dict] = {
    "aim-0.05": {"target_height": 0.05},
    "aim-0.15": {"target_height": 0.15},
}
"""Cameras aimed 5 or 15 cm above the placement point instead of the trained 9 cm, where the view
aim misplaces the grid (run by name with ``--cameras``, not in the default grid)."""
ALL_CAMERAS: dict[str, dict] = {**CAMERAS, **AIM_CAMERAS}
GRID_SETS: tuple[str, ...] = ("novel", "validation", "diverse-validation")
"""Object sets a grid runs on (`_sets.set_objects`): the 21 novel tableware objects,
or the 7 tableware and 67 diverse validation objects, held out of every critic's training, to
choose between critics without looking at the novel set."""


class RealFrames:
    """A planner that sees each frame as a RealSense driver hands it over, and no mask.

    Args:
        planner: Any planner with ``plan(observation)`` (and optionally ``reseed``, ``scorer``).
    """

    def __init__(self, planner) -> None:
        self.planner = planner
        self.scorer = getattr(planner, "scorer", None)

    def reseed(self, seed: int) -> None:  # noqa: D102
        if callable(getattr(self.planner, "reseed", None)):
            self.planner.reseed(seed)

    def plan(self, observation) -> np.ndarray:
        """The wrapped planner's pose on the frame rebuilt from OpenCV data without a mask."""
        import grasp_env
        from critic import observation_from_rgbd

        rgb, depth_mm, intrinsic, cam_to_world = grasp_env.to_opencv(observation)
        return self.planner.plan(observation_from_rgbd(rgb, depth_mm, intrinsic, cam_to_world))


def make_env(name: str, noise: str = "none"):
    """VRGrasp-v0 seen through the grid's camera ``name``.

    ``noise``: the depth noise of every frame (a name of `grasp_env.depth_noise.NAMED_MODELS`).
    """
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from grasp_env.camera import CameraConfig
    from grasp_env.depth_noise import named_depth_noise

    return gym.make(
        "VRGrasp-v0", camera=CameraConfig(**ALL_CAMERAS[name]), depth_noise=named_depth_noise(noise)
    )


def run_camera(
    name: str,
    planner_name: str,
    aim: str,
    episodes: int,
    progress: bool,
    real: bool = False,
    noise: str = "none",
    objects: str = "novel",
    cem: dict | None = None,
) -> dict:
    """Success of one planner through one camera of the grid.

    ``real``: through `RealFrames`; ``noise``: the depth noise every frame carries (a name of
    `grasp_env.depth_noise.NAMED_MODELS`); ``objects``: the episodes' object set (a name of
    `GRID_SETS`); ``cem``: CEM knobs changed (`agents.planners.build`).
    """
    from agents import planners
    from agents.evaluation import episode_record, episode_set, run_episodes, summarize
    from critic.views import content_placement
    from grasp_env.camera import backproject_depth

    planner = planners.build(planner_name, seed=0, cem=cem)
    planner.scorer.aim = aim
    if real:
        planner = RealFrames(planner)
    env = make_env(name, noise)
    errors: dict[str, list[float]] = {"box_centre": [], "centroid": []}

    def placement_errors(_, obs) -> None:  # how far the content aim's estimates are off
        truth = np.asarray(env.unwrapped.placement_point)[:2]
        points = backproject_depth(
            obs["depth"], obs["view_matrix"], obs["projection_matrix"], obs["mask"]
        )
        errors["box_centre"].append(np.linalg.norm(content_placement(obs)[:2] - truth))
        errors["centroid"].append(np.linalg.norm(points[:, :2].mean(axis=0) - truth))

    start = time.perf_counter()
    try:
        results = run_episodes(
            env,
            planner,
            episode_set(set_objects(objects), episodes, seed=0),
            progress,
            desc=f"{name} {aim}",
            after_step=placement_errors if aim == "content" else None,
        )
    finally:
        env.close()
    summary = summarize(results)
    row = {
        "camera": ALL_CAMERAS[name],
        "aim": aim,
        "real_frames": real,
        "depth_noise": noise,
        "objects": objects,
        "episodes": summary["episodes"],
        "success": summary["success"],
        "ci95": summary["ci95"],
        "outcomes": summary["outcomes"],
        "by_category": {k: v["success"] for k, v in summary["by_category"].items()},
        "record": episode_record(results),
        "wall_s": round(time.perf_counter() - start, 1),
    }
    if aim == "content":
        row["placement_error_mm"] = {
            k: {"median": 1000 * float(np.median(v)), "p90": 1000 * float(np.percentile(v, 90))}
            for k, v in errors.items()
        }
    return row


def main(argv: list[str] | None = None) -> int:
    from grasp_env.depth_noise import NAMED_MODELS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planner", default="cem-geometry-aware-refined")
    parser.add_argument("--episodes", type=int, default=84, help="per camera (default 84)")
    parser.add_argument(
        "--cameras",
        nargs="+",
        default=list(CAMERAS),
        choices=list(ALL_CAMERAS),
        help="default: the issue's grid; also aim-0.05, aim-0.15 (aimed off the trained height)",
    )
    parser.add_argument(
        "--aims",
        nargs="+",
        choices=AIMS,
        default=["auto", "view", "content"],
        help="the critic aims to compare (default: all three; auto is the critic's default)",
    )
    parser.add_argument("--out", default=None, help="JSON path")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--real-frames",
        action="store_true",
        help="each camera twice: its frames as they are and as a real camera's (OpenCV, "
        "uint16 mm, no mask, via critic.observation_from_rgbd)",
    )
    parser.add_argument(
        "--depth-noise",
        choices=NAMED_MODELS,
        default="none",
        help="corrupt every frame's depth with a sensor model (grasp_env.depth_noise): default "
        "(RealSense-like) or giga; default: none",
    )
    parser.add_argument(
        "--objects",
        choices=GRID_SETS,
        default="novel",
        help="the episodes' objects: the 21 novel ones (default) or a validation set, to "
        "choose between critics without the novel set",
    )
    parser.add_argument("--cem", default=None, help=CEM_HELP)
    args = parser.parse_args(argv)
    cem = cem_changes(args.cem)

    import torch

    torch.set_num_threads(1)
    rows = {}
    for aim in args.aims:
        for name in args.cameras:
            for real in (False, True) if args.real_frames else (False,):
                row = run_camera(
                    name,
                    args.planner,
                    aim,
                    args.episodes,
                    not args.quiet,
                    real,
                    args.depth_noise,
                    args.objects,
                    cem,
                )
                key = f"{name}/{aim}" + ("/real-frames" if real else "")
                key += "" if args.depth_noise == "none" else f"/noise-{args.depth_noise}"
                rows[key] = row
                low, high = row["ci95"]
                print(
                    f"  {key:30s} {row['success']:6.1%} [{low:.1%}, {high:.1%}]",
                    file=sys.stderr,
                )
    report = {
        "command": "python benchmarks/camera_grid.py " + " ".join(argv or sys.argv[1:]),
        "planner": args.planner,
        "cem": cem,
        "episodes_per_camera": args.episodes,
        "depth_noise": args.depth_noise,
        "objects": args.objects,
        "cameras": rows,
    }
    emit(report, args.out)
    line = ", ".join(f"{k} {v['success']:.1%}" for k, v in rows.items())
    print(f"camera_grid ({args.planner}, {args.episodes} {args.objects} episodes each): {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
