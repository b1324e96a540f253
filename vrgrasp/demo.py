"""`make demo`: CEM with the recommended shipped critic grasps the 21 novel objects.

For each novel object at each of the four camera elevations (84 episodes by default), the
planner sees one RGBD observation, searches 6-DoF grasps with the critic (`agents.CEMPlanner`
over `critic.RECOMMENDED`, the generalist, unless another critic is named), and VRGrasp-v0 runs
the chosen grasp. Prints a success table by category and elevation and a summary line, and
writes:

- ``demo.png``: for four episodes, the observation with the chosen grasp drawn on it, the scene
  after the lift, the critic's predicted shape (its occupancy grid) with the grasp, and the
  CEM search (every pose scored, coloured by round, over the image);
- ``demo.json``: every episode (object, elevation, outcome, the critic's score, planning time)
  and the summary the table and the line are printed from.

Nothing is downloaded: the critic's weights ship with the package.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from critic.shipped import RECOMMENDED  # a name only: no torch

__all__ = ["run_demo"]

FIGURE_OBJECTS = ("mug_13", "teapot_12", "bowl_08", "plate_00")
"""Novel objects whose episodes the figure shows (the first episode of each that ran)."""


def _gripper_lines(pose: np.ndarray, opening: float = 0.085) -> np.ndarray:
    """(3, 2, 3) world segments of an open gripper's sketch: palm bar and two fingers."""
    from scipy.spatial.transform import Rotation

    from grasp_env.gripper import GripperConfig

    g = GripperConfig()
    half = min(opening, g.max_opening) / 2.0
    tip, base = g.finger_length / 2.0, -g.finger_length / 2.0
    local = np.array(
        [
            [[0.0, -half, base], [0.0, half, base]],
            [[0.0, -half, base], [0.0, -half, tip]],
            [[0.0, half, base], [0.0, half, tip]],
        ]
    )
    rotation = Rotation.from_quat(pose[3:])
    return rotation.apply(local.reshape(-1, 3)).reshape(3, 2, 3) + pose[:3]


def _project(points: np.ndarray, obs: dict) -> np.ndarray:
    from grasp_env.camera import project_points

    h, w = obs["rgb"].shape[:2]
    uv, _ = project_points(points, obs["view_matrix"], obs["projection_matrix"], w, h)
    return uv


def _draw_observation(ax, obs: dict, pose: np.ndarray, title: str) -> None:
    ax.imshow(obs["rgb"])
    for segment in _gripper_lines(pose):
        uv = _project(segment, obs)
        ax.plot(uv[:, 0], uv[:, 1], color="#ff2a6d", lw=2.2, solid_capstyle="round")
    ax.set_title(title, fontsize=8)
    ax.axis("off")


def _draw_shape(ax, occupancy: np.ndarray, lower: np.ndarray, pose: np.ndarray) -> None:
    """The predicted occupancy (voxels over 0.5) and the chosen grasp, in 3D, centimetres."""
    from critic.grid import VOXEL_M as VOXEL

    idx = np.argwhere(occupancy > 0.5)
    points = 100.0 * (lower + (idx + 0.5) * VOXEL)
    if len(points) > 2500:
        points = points[np.linspace(0, len(points) - 1, 2500).astype(int)]
    ax.scatter(*points.T, s=2, c=points[:, 2], cmap="viridis", alpha=0.5, depthshade=False)
    for segment in _gripper_lines(pose):
        ax.plot(*(100.0 * segment).T, color="#ff2a6d", lw=2.2)
    centre = 100.0 * (lower + 16 * VOXEL)
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim), centre[:2], strict=True):
        set_lim(c - 12, c + 12)
    ax.set_zlim(100.0 * lower[2], 100.0 * lower[2] + 24)
    ax.set_title("predicted shape (cm) + grasp", fontsize=8)
    ax.tick_params(labelsize=5)


def _draw_search(ax, obs: dict, history) -> None:
    """Every pose the search scored, projected into the image, coloured by round."""
    from matplotlib import colormaps

    ax.imshow(obs["rgb"], alpha=0.45)
    cmap = colormaps["plasma"]
    for k, it in enumerate(history):
        uv = _project(it.samples[:, :3], obs)
        colour = cmap(k / max(1, len(history) - 1))
        label = f"round {k}: best {it.best_score:.2f}"
        ax.scatter(uv[:, 0], uv[:, 1], s=2, color=colour, alpha=0.6, label=label)
    ax.legend(fontsize=5, loc="lower left", markerscale=4, framealpha=0.7)
    h, w = obs["rgb"].shape[:2]
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_title("CEM search: poses scored by round", fontsize=8)
    ax.axis("off")


def _save_figure(shown: list[dict], path: Path, critic: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 2.75 * len(shown)))
    for row, item in enumerate(shown):
        base = 4 * row
        title = (
            f"{item['object']}, {item['elevation_deg']:.0f} deg: critic "
            f"{item['score']:.2f} -> {item['outcome']}"
        )
        _draw_observation(
            fig.add_subplot(len(shown), 4, base + 1), item["obs"], item["pose"], title
        )
        ax = fig.add_subplot(len(shown), 4, base + 2)
        ax.imshow(item["after"])
        ax.set_title("after the lift", fontsize=8)
        ax.axis("off")
        _draw_shape(
            fig.add_subplot(len(shown), 4, base + 3, projection="3d"),
            item["occupancy"],
            item["lower"],
            item["pose"],
        )
        _draw_search(fig.add_subplot(len(shown), 4, base + 4), item["obs"], item["history"])
    fig.suptitle(f"VRGrasp: CEM with the {critic} critic on novel objects", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _table(results) -> str:
    from agents.evaluation import summarize

    summary = summarize(results)
    elevations = list(summary["by_elevation"])
    lines = [f"{'category':10s} " + " ".join(f"{e + ' deg':>8s}" for e in elevations) + "   all"]
    groups: dict[str, list] = {}
    for r in results:
        groups.setdefault(r.category, []).append(r)
    for category, rows in sorted(groups.items()):
        cells = []
        for e in elevations:
            sub = [r for r in rows if f"{r.episode.elevation_deg:g}" == e]
            cells.append(f"{sum(r.success for r in sub)}/{len(sub)}".rjust(8) if sub else " " * 8)
        lines.append(
            f"{category:10s} " + " ".join(cells) + f"  {np.mean([r.success for r in rows]):4.0%}"
        )
    return "\n".join(lines)


def run_demo(
    out_dir: str | Path = "out/demo",
    seed: int = 0,
    objects: list[str] | None = None,
    critic_name: str = RECOMMENDED,
    progress: bool = True,
) -> dict:
    """Run the demo and write its figure and JSON summary.

    Args:
        out_dir: Where ``demo.png`` and ``demo.json`` go.
        seed: Which episode set (`agents.evaluation.episode_set`).
        objects: Object names; defaults to the 21 novel objects (one episode per elevation).
        critic_name: The critic CEM ranks with (a shipped name or a path). Defaults to
            `critic.RECOMMENDED`.
        progress: Show a progress bar.

    Returns:
        The summary written to ``demo.json``.
    """
    import gymnasium as gym
    import torch

    import agents
    import grasp_env
    from agents.evaluation import episode_set, run_episodes, summarize
    from grasp_env.objects import build_all

    torch.set_num_threads(1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = objects or grasp_env.list_objects(split="test")
    build_all(names, progress=progress)
    named = critic_name in agents.planners.scorer_names()
    planner = agents.planners.build(f"cem-{critic_name}" if named else f"cem:{critic_name}", seed)
    scorer = planner.scorer
    env = gym.make("VRGrasp-v0", render_mode="rgb_array")
    episodes = episode_set(names, 4 * len(names), seed=seed)
    wanted = [n for n in FIGURE_OBJECTS if n in names] or list(names[:4])
    shown: list[dict] = []

    def keep_for_figure(result, obs) -> None:
        if result.episode.object not in wanted or any(
            s["object"] == result.episode.object for s in shown
        ):
            return
        try:
            occupancy, lower = scorer.predict_shape(obs)
        except ValueError:  # a critic without a shape network (the baseline)
            occupancy, lower = None, None
        shown.append(
            {
                "object": result.episode.object,
                "elevation_deg": result.episode.elevation_deg,
                "obs": obs,
                "pose": result.pose,
                "score": result.score,
                "outcome": result.outcome,
                "after": env.render(),
                "occupancy": occupancy,
                "lower": lower,
                "history": planner.last_history,
            }
        )

    start = time.perf_counter()
    results = run_episodes(
        env,
        planner,
        episodes,
        progress=progress,
        desc=f"CEM + {critic_name}",
        after_step=keep_for_figure,
    )
    elapsed = time.perf_counter() - start
    env.close()
    summary = summarize(results)
    summary.update(
        critic=critic_name,
        seconds=round(elapsed, 1),
        results=[r.to_dict() for r in results],
    )
    (out / "demo.json").write_text(json.dumps(summary, indent=1))
    if shown and shown[0]["occupancy"] is not None:
        shown.sort(key=lambda s: wanted.index(s["object"]) if s["object"] in wanted else 99)
        _save_figure(shown, out / "demo.png", critic_name)
    print(_table(results))
    low, high = summary["ci95"]
    print(
        f"{summary['success']:.1%} of {len(results)} grasps on {len(names)} objects held "
        f"(95 % CI {low:.1%}-{high:.1%}), planning {summary['plan_ms']['median']:.0f} ms per "
        f"grasp (median), {elapsed:.0f} s in all; figure: {out / 'demo.png'}"
    )
    return summary
