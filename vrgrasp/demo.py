"""`make demo` until the planner lands: mesh-computed grasps on the novel objects, in VRGrasp-v0.

For every one of the 21 novel (test-split) objects: reset the environment with it, propose
antipodal grasps from its mesh, drop those whose open gripper would intersect the scene (a
geometric check), send the best remaining one as the episode's action, and report the outcome.
Writes a PNG with each object's RGB, depth and mask observation and a viewer image of the grasp.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

__all__ = ["run_demo"]


def _pick_grasp(env, rng: np.random.Generator, max_checks: int = 60):
    """The best-ranked mesh grasp whose pre-grasp pose is collision-free (world frame)."""
    from grasp_env.planning import mesh_grasp_candidates

    unwrapped = env.unwrapped
    position, quaternion = unwrapped.object_pose()
    candidates = mesh_grasp_candidates(unwrapped.asset.name, position, quaternion, rng)
    low, high = unwrapped.workspace.bounds(unwrapped.placement_point)
    for k in range(min(len(candidates), max_checks)):
        pos, quat = candidates.positions[k], candidates.quaternions[k]
        if np.any(pos < low) or np.any(pos > high):
            continue
        if not unwrapped.world.pregrasp_collides(pos, quat):
            return pos, quat
    return None


def run_demo(out_dir: str | Path = "out/demo", seed: int = 0, objects: list[str] | None = None):
    """Run the demo and write its figure and JSON summary.

    Args:
        out_dir: Where `demo.png` and `demo.json` go.
        seed: Master seed for placements, views and grasp sampling.
        objects: Object names; defaults to the 21 novel objects.

    Returns:
        The list of per-object result dicts.
    """
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import grasp_env
    from grasp_env.objects import build_all

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = objects or grasp_env.list_objects(split="test")
    print(f"building {len(names)} objects (cached after the first run) ...")
    build_all(names, progress=True)
    env = gym.make("VRGrasp-v0", render_mode="rgb_array")
    rng = np.random.default_rng(seed)
    rows, panels = [], []
    start = time.perf_counter()
    for k, name in enumerate(names):
        obs, info = env.reset(seed=seed + k, options={"object": name})
        choice = _pick_grasp(env, rng)
        if choice is None:
            outcome, reward = "no collision-free candidate", 0.0
        else:
            action = env.unwrapped.pose_to_action(*choice)
            _, reward, _, _, step_info = env.step(action)
            outcome = step_info["outcome"]
        view = env.render()
        rows.append(
            {
                "object": name,
                "elevation_deg": round(info["elevation_deg"], 1),
                "outcome": outcome,
                "reward": reward,
            }
        )
        panels.append((name, obs, view, outcome))
        print(f"  {name:14s} elevation {info['elevation_deg']:4.0f} deg  ->  {outcome}")
    elapsed = time.perf_counter() - start
    env.close()
    successes = sum(r["reward"] for r in rows)
    summary = {
        "objects": len(rows),
        "successes": int(successes),
        "success_rate": successes / max(1, len(rows)),
        "seconds": round(elapsed, 2),
        "results": rows,
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=2))

    fig, axes = plt.subplots(len(panels), 4, figsize=(8, 2.1 * len(panels)))
    axes = np.atleast_2d(axes)
    for row, (name, obs, view, outcome) in zip(axes, panels, strict=False):
        depth = obs["depth"][..., 0]
        row[0].imshow(obs["rgb"])
        row[1].imshow(depth, cmap="viridis", vmin=depth.min(), vmax=min(depth.max(), 1.5))
        row[2].imshow(obs["mask"][..., 0], cmap="gray")
        row[3].imshow(view)
        row[0].set_ylabel(name, fontsize=8)
        row[3].set_title(outcome, fontsize=8)
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    for ax, title in zip(axes[0], ("rgb", "depth (m)", "mask", "grasp"), strict=False):
        ax.set_title(title if ax is not axes[0][3] else f"grasp: {panels[0][3]}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "demo.png", dpi=80)
    plt.close(fig)
    print(
        f"{int(successes)}/{len(rows)} novel objects grasped with mesh-computed grasps "
        f"in {elapsed:.1f} s; figure: {out / 'demo.png'}"
    )
    return rows
