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


def _pick_grasp(env, rng: np.random.Generator, max_checks: int = 2000):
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


def _tile(obs: dict, view: np.ndarray, far: float) -> np.ndarray:
    """One object's strip: RGB | depth (colour-mapped) | mask | viewer image, 128 px high."""
    from matplotlib import colormaps
    from PIL import Image

    depth = obs["depth"][..., 0]
    near = float(depth.min())
    scaled = np.clip((depth - near) / max(min(far, near + 0.6) - near, 1e-6), 0.0, 1.0)
    depth_rgb = (colormaps["viridis"](scaled)[..., :3] * 255).astype(np.uint8)
    mask = np.repeat(obs["mask"] * 255, 3, axis=2).astype(np.uint8)
    h = obs["rgb"].shape[0]
    w = int(round(view.shape[1] * h / view.shape[0]))
    viewer = np.asarray(Image.fromarray(view).resize((w, h), Image.BILINEAR))
    gap = np.full((h, 2, 3), 255, dtype=np.uint8)
    return np.concatenate([obs["rgb"], gap, depth_rgb, gap, mask, gap, viewer], axis=1)


def _save_figure(panels: list, path: Path, plt) -> None:
    """A grid of strips, three objects a row: what the camera saw and how the grasp ended."""
    cols = 3
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 1.45 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (name, tile, outcome) in zip(axes.flat, panels, strict=False):
        ax.imshow(tile)
        ax.set_title(f"{name}: {outcome}", fontsize=8)
    fig.suptitle(
        "VRGrasp-v0 novel objects: rgb | depth | mask | the mesh-computed grasp after the lift",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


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
        panels.append((name, _tile(obs, view, env.unwrapped.camera.far), outcome))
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

    _save_figure(panels, out / "demo.png", plt)
    print(
        f"{int(successes)}/{len(rows)} novel objects grasped with mesh-computed grasps "
        f"in {elapsed:.1f} s; figure: {out / 'demo.png'}"
    )
    return rows
