"""The critic's evaluation room: the paper's Tables I and II, shape IoU, calibration, figures.

Every grasp of the novel objects' balanced evaluation set is scored from each view of its
scene at each elevation (15 and 45 seen in training, 30 and 60 novel), as the paper does, and
the accuracy (threshold 0.5) is reported per category and overall, next to the paper's
numbers. Also: accuracy on training objects, ROC-AUC, calibration (reliability diagram),
accuracy by perturbation size, and the shape network's IoU against the voxelized true mesh
with the paper's Fig. 4 (input view, predicted and true occupancy). Given the diverse-test
objects' scenes (``--diverse-data``), also the accuracy on those never-trained objects
(`critic.evaluate_diverse`).

    vrgrasp critic evaluate --data data/full --out docs
    vrgrasp critic evaluate --data data/full --diverse-data data/diverse-test --out docs
"""

from __future__ import annotations

import json
import pathlib
import time

import numpy as np
import torch
from tqdm import tqdm

from critic.api import GraspCritic
from critic.batches import scene_views
from critic.data import ALL_CATEGORIES, SceneSet
from critic.evaluate_diverse import (
    check_diverse_test_objects,
    diverse_test_markdown,
    diverse_test_table,
    scored_objects,
)
from critic.inputs import pose_rotations
from critic.voxelize import TRUE_OCCUPIED, voxelize_object
from grasp_env.camera import ELEVATIONS_DEG, NOVEL_ELEVATIONS_DEG, TRAIN_ELEVATIONS_DEG

__all__ = [
    "PAPER",
    "accuracy_table",
    "roc_auc",
    "score_scenes",
    "shape_iou",
    "write_report",
]

PAPER = {
    "seen": {"baseline": 71.4, "geometry-aware": 77.3},
    "novel": {"baseline": 69.5, "geometry-aware": 75.3},
}
"""The paper's overall accuracies (%) on its own data, seen and novel elevations (DGGN)."""
ELEVATION_GROUPS = {"seen": TRAIN_ELEVATIONS_DEG, "novel": NOVEL_ELEVATIONS_DEG}


def score_scenes(
    critic: GraspCritic,
    scenes: SceneSet,
    elevations: tuple[float, ...] | None = None,
    scene_ids: np.ndarray | None = None,
    views_per_batch: int = 16,
    progress: bool = True,
) -> dict[str, np.ndarray]:
    """Score every grasp of the scenes from every view of the scenes at the elevations.

    Args:
        critic: The critic.
        scenes: Packed scenes (`critic.data.pack_scenes`).
        elevations: Views to use (degrees); None: all.
        scene_ids: Scenes to use; None: all.
        views_per_batch: Views encoded per network call.
        progress: Show a progress bar.

    Returns:
        Flat arrays, one row per (view, grasp): "probability", "success", "elevation",
        "category" (index into `critic.data.ALL_CATEGORIES`), "scene", "view", "grasp",
        "perturb_m", "perturb_deg".
    """
    ids = np.arange(scenes.n_scenes) if scene_ids is None else np.asarray(scene_ids)
    views = np.concatenate([scenes.views_of(int(s), elevations) for s in ids])
    category = scenes.scene_category()
    rows: dict[str, list] = {k: [] for k in ("probability", "view", "grasp")}
    model, device = critic.model, critic.device
    bar = tqdm(total=len(views), desc=f"scoring {critic.kind}", disable=not progress, unit="view")
    with torch.inference_mode():
        for start in range(0, len(views), views_per_batch):
            chunk = views[start : start + views_per_batch]
            batch = scene_views(scenes, chunk)
            encoded = model.encode({k: v.to(device) for k, v in batch.items()})
            for b, v in enumerate(chunk):
                grasps = scenes.grasps_of(int(scenes.view_scene[v]))
                pose = scenes.grasp_pose[torch.from_numpy(grasps)]
                rotation = torch.from_numpy(pose_rotations(pose[:, 3:].numpy()))
                one = {k: t[b : b + 1] for k, t in encoded.items()}
                logits = model.score(one, pose[None, :, :3].to(device), rotation[None].to(device))
                rows["probability"].append(torch.sigmoid(logits[0].double()).cpu().numpy())
                rows["view"].append(np.full(len(grasps), v))
                rows["grasp"].append(grasps)
            bar.update(len(chunk))
    bar.close()
    view = np.concatenate(rows["view"])
    grasp = np.concatenate(rows["grasp"])
    scene = scenes.view_scene.numpy()[view]
    return {
        "probability": np.concatenate(rows["probability"]),
        "success": scenes.grasp_success.numpy()[grasp],
        "elevation": scenes.view_elevation.numpy()[view],
        "category": category[scene],
        "scene": scene,
        "view": view,
        "grasp": grasp,
        "perturb_m": scenes.grasp_perturb_m.numpy()[grasp],
        "perturb_deg": scenes.grasp_perturb_deg.numpy()[grasp],
    }


def roc_auc(probability: np.ndarray, label: np.ndarray) -> float:
    """Area under the ROC curve (rank statistic, ties averaged); nan with one class only."""
    from scipy.stats import rankdata

    pos = label > 0.5
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(probability)
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def accuracy_table(scored: dict[str, np.ndarray]) -> dict:
    """Accuracy (%) per elevation and category, overall, ROC-AUC, and the two groups.

    Returns:
        {"by_elevation": {e: {"all": acc, "auc": auc, "n": rows, category: acc, ...}},
        "by_group": {"seen"|"novel": {"all": acc, category: acc, ...}}}.
    """
    correct = (scored["probability"] > 0.5) == (scored["success"] > 0.5)
    out: dict = {"by_elevation": {}, "by_group": {}}

    def summary(sel: np.ndarray) -> dict:
        row = {"all": 100.0 * float(correct[sel].mean()), "n": int(sel.sum())}
        row["auc"] = roc_auc(scored["probability"][sel], scored["success"][sel])
        for c, name in enumerate(ALL_CATEGORIES):
            cat = sel & (scored["category"] == c)
            if cat.any():
                row[name] = 100.0 * float(correct[cat].mean())
        return row

    for e in sorted(np.unique(scored["elevation"])):
        out["by_elevation"][f"{e:g}"] = summary(np.isclose(scored["elevation"], e))
    for group, elevs in ELEVATION_GROUPS.items():
        sel = np.isclose(scored["elevation"][:, None], np.asarray(elevs)[None]).any(1)
        if sel.any():
            out["by_group"][group] = summary(sel)
    return out


def calibration(scored: dict[str, np.ndarray], bins: int = 10) -> dict:
    """Reliability diagram data: per probability bin the mean prediction and success rate."""
    p, y = scored["probability"], scored["success"]
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
    rows = []
    for b in range(bins):
        sel = which == b
        if sel.any():
            rows.append(
                {
                    "bin": b,
                    "mean_p": float(p[sel].mean()),
                    "rate": float(y[sel].mean()),
                    "n": int(sel.sum()),
                }
            )
    ece = sum(r["n"] * abs(r["mean_p"] - r["rate"]) for r in rows) / max(len(p), 1)
    return {"bins": rows, "ece": float(ece)}


def by_perturbation(scored: dict[str, np.ndarray]) -> list[dict]:
    """Accuracy (%) by the position perturbation from the demonstration (mm bins)."""
    edges_mm = [0.0, 1e-6, 4.0, 8.0, 12.0, 16.0, 25.0]
    mm = 1000.0 * scored["perturb_m"]
    correct = (scored["probability"] > 0.5) == (scored["success"] > 0.5)
    rows = []
    for lo, hi in zip(edges_mm[:-1], edges_mm[1:], strict=True):
        sel = (mm >= lo) & (mm < hi)
        if sel.any():
            rows.append(
                {
                    "mm": [lo, hi],
                    "accuracy": 100.0 * float(correct[sel].mean()),
                    "success_rate": float(scored["success"][sel].mean()),
                    "n": int(sel.sum()),
                }
            )
    return rows


def shape_iou(
    critic: GraspCritic,
    scenes: SceneSet,
    scene_ids: np.ndarray,
    elevations: tuple[float, ...] = ELEVATIONS_DEG,
    progress: bool = True,
) -> dict:
    """IoU of the predicted occupancy (> 0.5) against the voxelized true mesh.

    One view per scene and elevation; the truth is `voxelize_object` at or above
    `TRUE_OCCUPIED`.

    Returns:
        {"by_elevation": {e: mean IoU}, "by_category": {c: mean IoU}, "mean": IoU,
        "examples": [(scene, view, predicted (32,32,32), true (32,32,32))] for the figure}.
    """
    category = scenes.scene_category()
    ious: dict[str, list] = {}
    cats: dict[str, list] = {}
    examples = []
    for s in tqdm(scene_ids, desc="shape IoU", disable=not progress, unit="scene"):
        s = int(s)
        truth = None
        for e in elevations:
            views = scenes.views_of(s, (e,))
            if not len(views):
                continue
            v = int(views[0])
            batch = scene_views(scenes, np.array([v]))
            if truth is None:
                name = scenes.objects[int(scenes.scene_object[s])]
                placement = batch["placement"][0].double().numpy()
                truth = voxelize_object(name, scenes.scene_pose[s].numpy(), placement)
            with torch.inference_mode():
                encoded = critic.model.encode({k: t.to(critic.device) for k, t in batch.items()})
                occupancy = critic.model.occupancy(encoded)
            pred = occupancy[0].cpu().numpy() > 0.5
            true = truth >= TRUE_OCCUPIED
            iou = float((pred & true).sum() / max((pred | true).sum(), 1))
            ious.setdefault(f"{e:g}", []).append(iou)
            cats.setdefault(ALL_CATEGORIES[category[s]], []).append(iou)
            if e == 30.0:  # one novel-elevation view per scene for the figure
                examples.append((s, v, pred, true))
    every = [x for v in ious.values() for x in v]
    return {
        "by_elevation": {k: float(np.mean(v)) for k, v in ious.items()},
        "by_category": {k: float(np.mean(v)) for k, v in cats.items()},
        "mean": float(np.mean(every)) if every else float("nan"),
        "n": len(every),
        "examples": examples,
    }


# -- the report ------------------------------------------------------------------------------


def _table_md(results: dict, group: str, title: str) -> str:
    from grasp_env import CATEGORIES

    kinds = [k for k in ("baseline", "geometry-aware") if k in results]
    lines = [
        f"**{title}**",
        "",
        "| category | " + " | ".join(kinds) + " |",
        "|---" * (len(kinds) + 1) + "|",
    ]
    for name in (*CATEGORIES, "all"):
        cells = []
        for k in kinds:
            row = results[k]["accuracy"]["by_group"].get(group, {})
            cells.append(f"{row[name]:.1f}" if name in row else "-")
        label = "**all**" if name == "all" else name
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    paper = " | ".join(f"{PAPER[group][k]:.1f}" for k in kinds)
    lines.append(f"| paper (its data), all | {paper} |")
    return "\n".join(lines)


def _elevation_md(results: dict) -> str:
    kinds = [k for k in ("baseline", "geometry-aware") if k in results]
    elevs = sorted(results[kinds[0]]["accuracy"]["by_elevation"], key=float)
    head = "| critic | " + " | ".join(f"{e} deg" for e in elevs) + " | AUC (all) | train objects |"
    lines = [head, "|---" * (len(elevs) + 3) + "|"]
    for k in kinds:
        acc = results[k]["accuracy"]["by_elevation"]
        auc = np.nanmean([acc[e]["auc"] for e in elevs])
        train = results[k].get("train_accuracy")
        train_s = f"{train:.1f}" if train is not None else "-"
        lines.append(
            f"| {k} | "
            + " | ".join(f"{acc[e]['all']:.1f}" for e in elevs)
            + f" | {auc:.3f} | {train_s} |"
        )
    return "\n".join(lines)


def _plots(results: dict, out: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for kind, res in results.items():
        bins = res["calibration"]["bins"]
        axes[0].plot([b["mean_p"] for b in bins], [b["rate"] for b in bins], "o-", label=kind)
        pert = res["perturbation"]
        axes[1].plot(
            [np.mean(r["mm"]) for r in pert], [r["accuracy"] for r in pert], "o-", label=kind
        )
        acc = res["accuracy"]["by_elevation"]
        elevs = sorted(acc, key=float)
        axes[2].plot([float(e) for e in elevs], [acc[e]["all"] for e in elevs], "o-", label=kind)
    axes[0].plot([0, 1], [0, 1], "k:", lw=1)
    axes[0].set(
        xlabel="predicted probability", ylabel="success rate", title="calibration (novel objects)"
    )
    axes[1].set(
        xlabel="position perturbation (mm)", ylabel="accuracy (%)", title="accuracy by perturbation"
    )
    axes[2].set(
        xlabel="camera elevation (deg)",
        ylabel="accuracy (%)",
        title="accuracy by elevation (15, 45 seen)",
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "images" / "critic_eval.png", dpi=110)
    plt.close(fig)


FIGURE_CATEGORIES = ("mug", "teapot", "cup", "plate", "bowl", "sugarbowl", "bottle")


def _shape_figure(examples: list, scenes: SceneSet, out: pathlib.Path, n: int = 4) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    categories = scenes.scene_category()
    chosen = []
    for wanted in FIGURE_CATEGORIES[:n]:  # one novel object of each, the shapes that differ
        for ex in examples:
            if ALL_CATEGORIES[categories[ex[0]]] == wanted:
                chosen.append(ex)
                break
    fig = plt.figure(figsize=(9, 2.6 * len(chosen)))
    for row, (s, v, pred, true) in enumerate(chosen):
        ax = fig.add_subplot(len(chosen), 3, 3 * row + 1)
        ax.imshow(scenes.rgb[v].permute(1, 2, 0).numpy())
        ax.set_title(
            f"{scenes.objects[int(scenes.scene_object[s])]}, {scenes.view_elevation[v]:.0f} deg",
            fontsize=9,
        )
        ax.axis("off")
        for col, (grid, title) in enumerate(((pred, "predicted"), (true, "true")), start=2):
            ax3 = fig.add_subplot(len(chosen), 3, 3 * row + col, projection="3d")
            occupied = np.argwhere(grid)
            ax3.scatter(
                occupied[:, 0],
                occupied[:, 1],
                occupied[:, 2],
                s=2,
                c=occupied[:, 2],
                cmap="viridis",
            )
            ax3.set(xlim=(0, 32), ylim=(0, 32), zlim=(0, 32), title=f"{title} occupancy")
            ax3.set_axis_off()
    fig.tight_layout()
    fig.savefig(out / "images" / "critic_shapes.png", dpi=100)
    plt.close(fig)


def write_report(
    critics: dict[str, GraspCritic],
    test: SceneSet,
    train: SceneSet | None,
    out: str | pathlib.Path = "docs",
    shape_scenes: int = 84,
    train_scenes: int = 300,
    seed: int = 0,
    progress: bool = True,
    command: str = "vrgrasp critic evaluate",
    diverse: SceneSet | None = None,
) -> dict:
    """Evaluate critics and write ``critic_results.md``, plots and JSON under `out`.

    Args:
        critics: {"baseline": ..., "geometry-aware": ...} (either may be missing).
        test: The novel objects' packed scenes (all elevations).
        train: Training scenes for the training-object accuracy, or None.
        out: The docs folder (``images/`` and ``benchmarks/`` beneath it).
        shape_scenes: Novel scenes used for the shape IoU.
        train_scenes: Training scenes scored for the training-object accuracy.
        seed: Seed of the scene subsets.
        progress: Show progress bars.
        command: The command line recorded in the report.
        diverse: The diverse-test objects' scenes (`critic.evaluate_diverse.load_diverse_test`),
            or None (the default: the report is what it was without them). Given, each critic
            scores every one of them and the report gains a ``"diverse_test"`` section
            (`critic.evaluate_diverse.diverse_test_table` per critic) and its markdown.

    Returns:
        The results (also written as ``benchmarks/critic_eval.json``).

    Raises:
        ValueError: if `diverse` holds an object of another split than ``"diverse-test"``, or
            no scene.
    """
    if diverse is not None:  # refused before anything is scored or written
        check_diverse_test_objects(diverse.objects, source="the diverse-test scenes")
        if diverse.n_scenes == 0:
            raise ValueError("the diverse-test scenes are empty: no demonstration was found")
    out = pathlib.Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "benchmarks").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    results: dict = {}
    for kind, critic in critics.items():
        t0 = time.perf_counter()
        scored = score_scenes(critic, test, progress=progress)
        res = {
            "accuracy": accuracy_table(scored),
            "calibration": calibration(scored),
            "perturbation": by_perturbation(scored),
            "rows": int(len(scored["probability"])),
        }
        if train is not None:
            ids = rng.choice(train.n_scenes, size=min(train_scenes, train.n_scenes), replace=False)
            tr = score_scenes(critic, train, scene_ids=np.sort(ids), progress=progress)
            res["train_accuracy"] = 100.0 * float(
                ((tr["probability"] > 0.5) == (tr["success"] > 0.5)).mean()
            )
        res["eval_seconds"] = round(time.perf_counter() - t0, 1)
        results[kind] = res
    shape = None
    if "geometry-aware" in critics:
        ids = _per_object_scenes(test, shape_scenes, rng)
        shape = shape_iou(critics["geometry-aware"], test, ids, progress=progress)
        _shape_figure(shape["examples"], test, out)
    _plots(results, out)
    report = {
        "command": command,
        "critics": results,
        "shape_iou": None if shape is None else {k: v for k, v in shape.items() if k != "examples"},
        "paper": PAPER,
        "test_digest": test.digest,
    }
    markdown = _markdown(report, results)
    if diverse is not None:
        report["diverse_test"] = _diverse_section(critics, diverse, progress)
        markdown += "\n" + diverse_test_markdown(report["diverse_test"])
    (out / "benchmarks" / "critic_eval.json").write_text(json.dumps(report, indent=1) + "\n")
    (out / "critic_results.md").write_text(markdown)
    return report


def _diverse_section(critics: dict[str, GraspCritic], scenes: SceneSet, progress: bool) -> dict:
    """Every critic on every diverse-test scene: the report's ``"diverse_test"`` section."""
    with_scenes, without = scored_objects(scenes)
    section: dict = {
        "digest": scenes.digest,
        "objects": len(with_scenes),
        "objects_without_scenes": without,
        "scenes": scenes.n_scenes,
        "critics": {},
    }
    for kind, critic in critics.items():
        t0 = time.perf_counter()
        table = diverse_test_table(score_scenes(critic, scenes, progress=progress), scenes)
        table["eval_seconds"] = round(time.perf_counter() - t0, 1)
        section["critics"][kind] = table
    return section


def _per_object_scenes(scenes: SceneSet, total: int, rng: np.random.Generator) -> np.ndarray:
    objects = scenes.scene_object.numpy()
    per = max(1, total // max(len(scenes.objects), 1))
    ids = []
    for o in range(len(scenes.objects)):
        own = np.flatnonzero(objects == o)
        ids.extend(rng.choice(own, size=min(per, len(own)), replace=False).tolist())
    return np.sort(np.asarray(ids, np.int64))


def _markdown(report: dict, results: dict) -> str:
    parts = [
        "# The grasp critic on novel objects",
        "",
        f"Written by `{report['command']}`. Each grasp of the 21 novel objects' balanced "
        "evaluation set (50 % successful per demonstration) is scored from every view of its "
        "scene at the elevation; accuracy at threshold 0.5, in %. The paper's numbers are on "
        "its own (unpublished) data and are given for scale, not as a like-for-like "
        "comparison.",
        "",
        _table_md(results, "seen", "Table I: seen elevations (15, 45 degrees)"),
        "",
        _table_md(results, "novel", "Table II: novel elevations (30, 60 degrees)"),
        "",
        "**Per elevation**",
        "",
        _elevation_md(results),
        "",
    ]
    shape = report.get("shape_iou")
    if shape:
        by_e = ", ".join(
            f"{e} deg {v:.3f}"
            for e, v in sorted(shape["by_elevation"].items(), key=lambda kv: float(kv[0]))
        )
        by_c = ", ".join(f"{c} {v:.3f}" for c, v in shape["by_category"].items())
        parts += [
            f"**Shape IoU** (predicted > 0.5 vs the voxelized true mesh, >= {TRUE_OCCUPIED} "
            f"occupied, {shape['n']} views of novel objects): mean {shape['mean']:.3f}; "
            f"{by_e}; {by_c}.",
            "",
            "![Predicted vs true occupancy](images/critic_shapes.png)",
            "",
        ]
    parts += ["![Calibration, perturbation, elevation](images/critic_eval.png)", ""]
    for kind, res in results.items():
        parts.append(
            f"- {kind}: expected calibration error {res['calibration']['ece']:.3f}; "
            f"{res['rows']} scored (view, grasp) pairs; evaluation took {res['eval_seconds']} s."
        )
    return "\n".join(parts) + "\n"


CHECK_PRESET = pathlib.Path(__file__).resolve().parent / "weights" / "check_preset.json"
"""A small novel-object evaluation set (7 objects, one per category, 560 balanced grasps) that
`check_accuracy` generates deterministically; the shipped weights record their accuracy on it."""


def make_check_set(root: str | pathlib.Path, workers: int = 1, progress: bool = False) -> str:
    """Generate (or resume) the check set into `root`; returns its dataset digest."""
    from grasp_env.dataset.runner import generate_dataset

    result = generate_dataset(CHECK_PRESET, root, workers=workers, progress=progress)
    if not result["complete"]:
        raise RuntimeError(f"the check set in {root} did not complete")
    return result["digest"]


def check_accuracy(critic: GraspCritic, root: str | pathlib.Path) -> float:
    """Accuracy (%) of a critic on the check set in `root`, every view at every elevation."""
    from critic.data import pack_scenes

    scenes = pack_scenes(root, "test", cache=False, progress=False)
    scored = score_scenes(critic, scenes, progress=False)
    return 100.0 * float(((scored["probability"] > 0.5) == (scored["success"] > 0.5)).mean())
