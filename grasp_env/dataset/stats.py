"""Look at a dataset: success rates, outcome reasons, perturbation statistics, and a PNG.

Reads shards through `grasp_env.dataset.storage` (numpy + h5py) and draws with matplotlib's Agg
backend; no simulator, no torch.
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

from grasp_env.camera import projection_matrix_4x4, view_matrix_4x4
from grasp_env.dataset.storage import (
    DEMO_SCALE,
    SEARCH_SCALE,
    load_shard,
    read_manifest,
    shard_file,
)
from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES
from grasp_env.outcomes import OUTCOMES

__all__ = ["dataset_stats", "format_table", "project_points"]

# The open gripper drawn as line segments, gripper frame (metres): fingers, palm bar, stem.
_HALF = 0.045
_SEGMENTS = np.array(
    [
        [[0, -_HALF, -0.02], [0, -_HALF, 0.02]],
        [[0, _HALF, -0.02], [0, _HALF, 0.02]],
        [[0, -_HALF, -0.02], [0, _HALF, -0.02]],
        [[0, 0, -0.02], [0, 0, -0.07]],
    ]
)


def project_points(
    points: np.ndarray,
    view_matrix: np.ndarray,
    projection_matrix: np.ndarray,
    width: int,
    height: int,
) -> np.ndarray:
    """Pixel coordinates of world points.

    Args:
        points: (N, 3) world, metres.
        view_matrix: (16,) pybullet/OpenGL, column-major.
        projection_matrix: (16,) pybullet/OpenGL, column-major.
        width: Image width, pixels.
        height: Image height, pixels.

    Returns:
        (N, 2) continuous (u, v): u right, v down, pixel (i, j) centred at (j + .5, i + .5).
    """
    homog = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    clip = (projection_matrix_4x4(projection_matrix) @ view_matrix_4x4(view_matrix) @ homog.T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height], axis=1)


def _rates(success: np.ndarray, key: np.ndarray, values) -> dict:
    return {
        str(v): {
            "n": int(np.sum(key == v)),
            "success_rate": float(success[key == v].mean()) if np.any(key == v) else None,
        }
        for v in values
    }


def dataset_stats(
    root: str | os.PathLike, png: str | os.PathLike | None = None, seed: int = 0, montage: int = 16
) -> dict:
    """Compute a dataset's statistics and write the PNG.

    Args:
        root: The dataset folder.
        png: Where to write the figure (default ``root/stats.png``).
        seed: Which sample views the montage shows.
        montage: Number of sample views.

    Returns:
        ``per_category`` (n, success_rate, outcomes), ``per_split``, ``outcomes`` (counts by
        reason), ``per_kind`` (n, success_rate, outcomes of the demonstrations, their
        perturbations and, in a clutter dataset, the demonstrator's stored tries), ``per_scale``
        (n, success_rate, mean position_m / angle_deg per perturbation scale), ``demos`` (count,
        mean candidate tries), and ``png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = pathlib.Path(root)
    manifest = read_manifest(root)
    scales = [tuple(s) for s in manifest["preset"]["perturbation_scales"]]
    clutter = manifest["preset"].get("clutter") is not None
    outcomes = CLUTTER_OUTCOMES if clutter else OUTCOMES  # a clutter grasp may be "multiple"
    cols: dict[str, list] = {
        k: [] for k in ("success", "outcome", "scale", "pos", "ang", "cat", "split", "tries")
    }
    entries = [manifest["units"][k] for k in sorted(manifest["units"], key=int)]
    for entry in entries:
        shard = load_shard(root / shard_file(entry), images=False)
        g = shard["grasps"]
        cols["success"].append(g["success"])
        cols["outcome"].append(g["outcome"])
        cols["scale"].append(g["perturb_scale"])
        cols["pos"].append(g["perturb_position_m"])
        cols["ang"].append(g["perturb_angle_deg"])
        cols["cat"].append(np.full(len(g["success"]), entry["category"], dtype=object))
        cols["split"].append(np.full(len(g["success"]), entry["split"], dtype=object))
        scenes = shard["scenes"]  # a clutter shard counts tries per object of its scenes
        cols["tries"].append(scenes["obj_demo_tries" if clutter else "demo_tries"])
    c = {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}
    cats = sorted(set(c["cat"].tolist()))
    per_category = _rates(c["success"], c["cat"], cats)
    for cat in cats:
        sel = c["cat"] == cat
        per_category[cat]["outcomes"] = {
            o: int(np.sum(c["outcome"][sel] == i)) for i, o in enumerate(outcomes)
        }
    perturbed = c["scale"] < len(scales)  # not a demonstration or a try
    kinds = {
        "demonstration": c["scale"] == DEMO_SCALE,
        "perturbed": perturbed,
        "searched": c["scale"] == SEARCH_SCALE,
    }
    per_kind = {}
    for kind, sel in kinds.items():
        per_kind[kind] = {
            "n": int(sel.sum()),
            "success_rate": float(c["success"][sel].mean()) if sel.any() else None,
            "outcomes": {o: int(np.sum(c["outcome"][sel] == i)) for i, o in enumerate(outcomes)},
        }
    per_scale = {}
    for k, (pos, ang) in enumerate(scales):
        sel = perturbed & (c["scale"] == k)
        per_scale[f"{pos * 1000:g}mm/{ang:g}deg"] = {
            "n": int(sel.sum()),
            "success_rate": float(c["success"][sel].mean()) if sel.any() else None,
            "mean_position_m": float(c["pos"][sel].mean()) if sel.any() else None,
            "mean_angle_deg": float(c["ang"][sel].mean()) if sel.any() else None,
        }
    stats = {
        "grasps": int(len(c["success"])),
        "success_rate": float(c["success"].mean()) if len(c["success"]) else None,
        "per_category": per_category,
        "per_split": _rates(c["success"], c["split"], sorted(set(c["split"].tolist()))),
        "outcomes": {o: int(np.sum(c["outcome"] == i)) for i, o in enumerate(outcomes)},
        "per_kind": per_kind,
        "per_scale": per_scale,
        "demos": {
            "n": int(len(c["tries"])),
            "mean_tries": float(c["tries"].mean()) if len(c["tries"]) else None,
        },
    }
    png = pathlib.Path(png) if png else root / "stats.png"
    fig = plt.figure(figsize=(16, 9))
    _plots(fig, stats, c)
    _montage(fig, root, entries, np.random.default_rng(seed), montage)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=80)
    plt.close(fig)
    stats["png"] = str(png)
    return stats


def _plots(fig, stats: dict, c: dict) -> None:
    ax = fig.add_subplot(2, 4, 1)
    cats = list(stats["per_category"])
    ax.bar(cats, [stats["per_category"][k]["success_rate"] or 0 for k in cats], color="tab:green")
    ax.set_title("success rate per category")
    ax.tick_params(axis="x", rotation=45)
    ax = fig.add_subplot(2, 4, 2)
    bottom = np.zeros(len(cats))
    for o in stats["outcomes"]:
        counts = np.array([stats["per_category"][k]["outcomes"][o] for k in cats], dtype=float)
        ax.bar(cats, counts, bottom=bottom, label=o)
        bottom += counts
    ax.set_title("outcome reasons")
    ax.legend(fontsize=7)
    ax.tick_params(axis="x", rotation=45)
    ax = fig.add_subplot(2, 4, 3)
    labels = list(stats["per_scale"])
    ax.bar(labels, [stats["per_scale"][k]["success_rate"] or 0 for k in labels])
    ax.set_title("success rate per perturbation scale")
    ax.tick_params(axis="x", rotation=30)
    ax = fig.add_subplot(2, 4, 4)
    perturbed = c["scale"] < len(stats["per_scale"])  # not a demonstration or a try
    for ok, colour in ((True, "tab:green"), (False, "tab:red")):
        sel = perturbed & (c["success"] == ok)
        ax.scatter(
            c["pos"][sel] * 1000,
            c["ang"][sel],
            s=2,
            c=colour,
            alpha=0.3,
            label="success" if ok else "failure",
        )
    ax.set_xlabel("position perturbation (mm)")
    ax.set_ylabel("angle perturbation (deg)")
    ax.legend(fontsize=7)


def _montage(fig, root: pathlib.Path, entries: list, rng, n: int) -> None:
    from scipy.spatial.transform import Rotation

    with_views = [e for e in entries if e["n_views"] > 0]
    for k in range(min(n, 4 * len(with_views))):
        entry = with_views[int(rng.integers(len(with_views)))]
        shard = load_shard(root / shard_file(entry))
        v, g = shard["views"], shard["grasps"]
        j = int(rng.integers(len(v["scene"])))
        h, w = v["rgb"].shape[1:3]
        ax = fig.add_subplot(4, 8, 17 + k)
        ax.imshow(v["rgb"][j])
        rows = np.flatnonzero(g["scene"] == v["scene"][j])
        for r in rng.choice(rows, size=min(6, len(rows)), replace=False):
            pose = g["pose"][r]
            seg = Rotation.from_quat(pose[3:]).apply(_SEGMENTS.reshape(-1, 3)) + pose[:3]
            uv = project_points(seg, v["view_matrix"][j], v["projection_matrix"][j], w, h)
            colour = "lime" if g["success"][r] else "red"
            for a in range(0, len(uv), 2):
                ax.plot(uv[a : a + 2, 0] - 0.5, uv[a : a + 2, 1] - 0.5, color=colour, lw=0.8)
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_title(f"{entry['object']} {v['elevation_deg'][j]:g}deg", fontsize=7)
        ax.axis("off")


def format_table(stats: dict) -> str:
    """The per-category table, outcome reasons, the rows by kind and by perturbation as text."""
    names = list(stats["outcomes"])  # OUTCOMES, and "multiple" for a clutter dataset
    lines = [
        f"{'category':<10} {'grasps':>7} {'success':>8}  " + " ".join(f"{o:>9}" for o in names)
    ]
    for cat, row in stats["per_category"].items():
        lines.append(
            f"{cat:<10} {row['n']:>7} {row['success_rate'] or 0:>8.3f}  "
            + " ".join(f"{row['outcomes'][o]:>9}" for o in names)
        )
    lines.append(
        f"{'all':<10} {stats['grasps']:>7} {stats['success_rate'] or 0:>8.3f}  "
        + " ".join(f"{stats['outcomes'][o]:>9}" for o in names)
    )
    lines.append(
        f"{'kind':<14} {'grasps':>7} {'success':>8}  " + " ".join(f"{o:>9}" for o in names)
    )
    for kind, row in stats["per_kind"].items():
        if row["n"]:
            lines.append(
                f"{kind:<14} {row['n']:>7} {row['success_rate']:>8.3f}  "
                + " ".join(f"{row['outcomes'][o]:>9}" for o in names)
            )
    lines.append("perturbation scale      n  success  mean mm  mean deg")
    for label, row in stats["per_scale"].items():
        if row["n"]:
            lines.append(
                f"{label:<16} {row['n']:>7} {row['success_rate']:>8.3f} "
                f"{row['mean_position_m'] * 1000:>8.2f} {row['mean_angle_deg']:>9.2f}"
            )
    return "\n".join(lines)
