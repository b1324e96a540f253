"""The measurements behind the planner's design choices (`agents/sampling.py`, `agents/prior.py`).

- ``approach``: how steeply the training dataset's grasps approach (``ProposalConfig.max_polar``).
- ``table_box``: how many successful training grasps a box check of the open gripper against
  the table would reject, per category (why planners do not use one).
- ``plates``: on plate scenes, the geometry-aware critic's score of mesh-computed grasps that
  hold and that fail in simulation, against the best score plain CEM (no prior) finds: is the
  critic wrong about plates, or does the search not find their grasps?

    python experiments/planner_diagnostics.py --out experiments/records/planner_diagnostics.json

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


def training_grasps(data: str):
    """(poses (G, 7), success (G,) bool, category (G,)) of the dataset's training grasps."""
    from critic.data import pack_scenes

    scenes = pack_scenes(data, "train", progress=False)
    poses = scenes.grasp_pose.double().numpy()
    objects = scenes.scene_object.numpy()[scenes.grasp_scene.numpy()]
    return poses, scenes.grasp_success.numpy() > 0.5, np.array(scenes.categories)[objects]


def approach(poses: np.ndarray) -> dict:
    """Approach polar angles (degrees) of ``poses`` (N, 7): median, 99th percentile, maximum."""
    from agents.sampling import approach_polar

    polar = np.degrees(approach_polar(poses[:, 3:]))
    return {
        "polar_deg_p50": float(np.percentile(polar, 50)),
        "polar_deg_p99": float(np.percentile(polar, 99)),
        "polar_deg_max": float(polar.max()),
        "share_below_horizontal": float((polar > 90.0).mean()),
    }


def table_box(poses: np.ndarray, success: np.ndarray, category: np.ndarray) -> dict:
    """Share of successful ``poses`` (N, 7) the table check rejects, by category."""
    from agents.geometry import clears_table
    from grasp_env.gripper import GripperConfig
    from grasp_env.planning import gripper_corners

    ok = clears_table(poses, gripper_corners(GripperConfig()))
    rejected = {
        c: float((~ok[success & (category == c)]).mean()) for c in sorted(set(category.tolist()))
    }
    return {"successes_rejected": float((~ok[success]).mean()), "by_category": rejected}


def plates(episodes: int, candidates: int) -> dict:
    """On three plates: the critic's mean score on held and failed mesh grasps, plain CEM's best."""
    import gymnasium as gym

    import critic
    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents.cem import CEMConfig, CEMPlanner
    from agents.evaluation import episode_set
    from grasp_env.planning import mesh_grasp_candidates

    env = gym.make("VRGrasp-v0")
    scorer = critic.load("geometry-aware")
    planner = CEMPlanner(scorer, CEMConfig(prior_fraction=0.0, robust_candidates=0))
    held, failed, cem_best = [], [], []
    for episode in episode_set(["plate_01", "plate_03", "plate_05"], episodes, seed=0):
        obs, _ = env.reset(
            seed=episode.seed,
            options={"object": episode.object, "elevation": episode.elevation_deg},
        )
        u = env.unwrapped
        position, quaternion = u.object_pose()
        grasps = mesh_grasp_candidates(u.asset.name, position, quaternion, np.random.default_rng(0))
        poses = np.concatenate([grasps.positions, grasps.quaternions], axis=1)[:candidates]
        scores = scorer.score(obs, poses)
        ok = np.array([u.grasp(p[:3], p[3:])["success"] for p in poses])
        held += scores[ok].tolist()
        failed += scores[~ok].tolist()
        planner.reseed(episode.seed)
        cem_best.append(planner.search(obs).score)
    env.close()
    return {
        "episodes": episodes,
        "mesh_grasps": len(held) + len(failed),
        "mesh_grasps_held": len(held),
        "critic_on_held_mean": float(np.mean(held)) if held else None,
        "critic_on_failed_mean": float(np.mean(failed)),
        "plain_cem_best_score_median": float(np.median(cem_best)),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the study with ``argv`` (default: the command line); returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/full", help="a generated dataset")
    parser.add_argument("--plate-episodes", type=int, default=12)
    parser.add_argument("--candidates", type=int, default=60, help="mesh grasps per scene")
    parser.add_argument("--out", default=None, help="JSON path")
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    poses, success, category = training_grasps(args.data)
    report = {
        "benchmark": "planner_diagnostics",
        "command": "python experiments/planner_diagnostics.py " + " ".join(argv or sys.argv[1:]),
        "training_grasps": int(len(poses)),
        "approach": approach(poses),
        "table_box": table_box(poses, success, category),
        "plates": plates(args.plate_episodes, args.candidates),
    }
    emit(report, args.out)
    a, t, p = report["approach"], report["table_box"], report["plates"]
    print(
        f"planner_diagnostics: 99 % of training grasps approach within {a['polar_deg_p99']:.1f} "
        f"deg of straight down (max {a['polar_deg_max']:.0f}); a table box check rejects "
        f"{t['by_category']['plate']:.0%} of successful plate grasps; on plates the critic "
        f"rates held mesh grasps {p['critic_on_held_mean']:.2f} and failed ones "
        f"{p['critic_on_failed_mean']:.2f}, plain CEM's best {p['plain_cem_best_score_median']:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
