"""The evaluation's diverse-test section: the critic's accuracy on objects it never trained on.

The diverse-test objects (`grasp_env.objects.list_objects("diverse-test")`: the procedural
families' diverse-test objects and Kuka's random_urdfs whose number ends in 0) are an evaluation
split, so the ``diverse-test`` dataset preset gives each demonstration a balanced evaluation set.
Every grasp is scored from every view of its scene (`critic.evaluate.score_scenes`, which
`critic.evaluate.write_report` calls) and the accuracy (threshold 0.5) is reported overall, per
elevation and per category. A dataset that holds any object of a training split is refused: this
number is only ever measured on never-trained objects.

    vrgrasp dataset generate --preset diverse-test --workers 2 --out data/diverse-test
    vrgrasp critic evaluate --data data/full --diverse-data data/diverse-test --out docs
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Iterable

import numpy as np

from critic.data import ALL_CATEGORIES, SceneSet, category_index, pack_scenes
from grasp_env.dataset.storage import read_manifest
from grasp_env.objects import TRAINING_SPLITS, split_of

__all__ = [
    "DIVERSE_TEST_SPLIT",
    "balanced_accuracy",
    "check_diverse_test_objects",
    "diverse_test_markdown",
    "diverse_test_table",
    "load_diverse_test",
    "scored_objects",
]

DIVERSE_TEST_SPLIT = "diverse-test"


def _split(name: str) -> str | None:
    try:
        return split_of(name)
    except ValueError:  # a registered or custom object: no split
        return None


def check_diverse_test_objects(objects: Iterable[str], source: str = "the data") -> None:
    """Refuse any object that is not a diverse-test one, naming training-split objects apart.

    Args:
        objects: Object names.
        source: What holds them, for the message (a dataset folder, ...).

    Raises:
        ValueError: if an object belongs to a training split (`grasp_env.objects.TRAINING_SPLITS`)
            or to any split other than ``"diverse-test"``, or if there are no objects.
    """
    names = sorted(set(objects))
    if not names:
        raise ValueError(f"{source} holds no objects; expected diverse-test objects")
    splits = {name: _split(name) for name in names}
    trained = [n for n in names if splits[n] in TRAINING_SPLITS]
    if trained:
        shown = ", ".join(trained[:8]) + (", ..." if len(trained) > 8 else "")
        raise ValueError(
            f"{source} holds {len(trained)} object(s) of a training split {TRAINING_SPLITS} "
            f"({shown}); the diverse-test accuracy is only measured on never-trained objects "
            "(generate them with --preset diverse-test)"
        )
    other = [f"{n} ({splits[n] or 'no split'})" for n in names if splits[n] != DIVERSE_TEST_SPLIT]
    if other:
        shown = ", ".join(other[:8]) + (", ..." if len(other) > 8 else "")
        raise ValueError(
            f"{source} must hold only diverse-test objects, got {len(other)} other(s): {shown}"
        )


def load_diverse_test(root: str | os.PathLike, progress: bool = True) -> SceneSet:
    """Check that a dataset holds only diverse-test objects, then pack its scenes.

    Both the objects its preset plans (an empty list plans the 101 tableware objects) and those
    of its generated units are checked before anything is packed.

    Args:
        root: The dataset folder (e.g. ``vrgrasp dataset generate --preset diverse-test``'s).
        progress: Show a progress bar while packing.

    Returns:
        The scenes of every unit, all elevations.

    Raises:
        ValueError: if the dataset plans or holds an object of another split than
            ``"diverse-test"`` (`check_diverse_test_objects`), or is incomplete.
    """
    root = pathlib.Path(root)
    manifest = read_manifest(root)
    planned = list(manifest.get("preset", {}).get("objects") or ())
    if not planned:  # an empty object list generates the 101 tableware objects
        raise ValueError(
            f"the dataset {root} plans the 101 tableware objects (a training split); the "
            "diverse-test accuracy is only measured on never-trained objects"
        )
    held = [e["object"] for e in manifest["units"].values()]
    check_diverse_test_objects([*planned, *held], source=f"the dataset {root}")
    return pack_scenes(root, DIVERSE_TEST_SPLIT, progress=progress)


def _accuracy(correct: np.ndarray, sel: np.ndarray) -> dict:
    return {"accuracy": 100.0 * float(correct[sel].mean()), "n": int(sel.sum())}


def balanced_accuracy(probability: np.ndarray, success: np.ndarray) -> float:
    """Mean (%) of the recalls of the successes and of the failures (of those present)."""
    predicted, label = probability > 0.5, success > 0.5
    recalls = [(predicted == y)[label == y].mean() for y in (True, False) if (label == y).any()]
    return 100.0 * float(np.mean(recalls))


def diverse_test_table(scored: dict[str, np.ndarray], scenes: SceneSet) -> dict:
    """Accuracy (%) overall, balanced, per elevation and per category of scored diverse scenes.

    Args:
        scored: `critic.evaluate.score_scenes`'s rows for `scenes`.
        scenes: The scored scenes (for the objects per category).

    Returns:
        {"accuracy": %, "balanced_accuracy": % (mean of the success and failure recalls),
        "n": (view, grasp) rows, "success_rate": fraction of successful rows,
        "by_elevation": {"15": {"accuracy", "n"}, ...},
        "by_category": {"box": {"accuracy", "n", "objects" (with scored scenes)}, ...,
        "kuka": {...}}}.
    """
    predicted = scored["probability"] > 0.5
    success = scored["success"] > 0.5
    correct = predicted == success
    every = np.ones(len(correct), bool)
    out = {
        **_accuracy(correct, every),
        "balanced_accuracy": balanced_accuracy(scored["probability"], scored["success"]),
        "success_rate": float(success.mean()),
        "by_elevation": {},
        "by_category": {},
    }
    for e in sorted(np.unique(scored["elevation"])):
        out["by_elevation"][f"{e:g}"] = _accuracy(correct, np.isclose(scored["elevation"], e))
    seen = np.unique(scenes.scene_object.numpy()[scored["scene"]])
    object_category = np.array([category_index(scenes.categories[o]) for o in seen])
    for c, name in enumerate(ALL_CATEGORIES):
        sel = scored["category"] == c
        if sel.any():
            row = _accuracy(correct, sel)
            row["objects"] = int(np.count_nonzero(object_category == c))
            out["by_category"][name] = row
    return out


def scored_objects(scenes: SceneSet) -> tuple[list[str], list[str]]:
    """(objects with at least one scene, objects without: no demonstration was found)."""
    has = np.isin(np.arange(len(scenes.objects)), scenes.scene_object.numpy())
    with_scenes = [n for n, h in zip(scenes.objects, has, strict=True) if h]
    return with_scenes, [n for n in scenes.objects if n not in with_scenes]


def diverse_test_markdown(section: dict) -> str:
    """The report's diverse-test section (`write_report`'s ``report["diverse_test"]``)."""
    critics = section["critics"]
    kinds = list(critics)
    first = critics[kinds[0]]
    head = "| category | objects | " + " | ".join(kinds) + " |"
    lines = [
        "## Diverse-test objects (never trained on)",
        "",
        f"{section['objects']} diverse-test objects (the procedural families' test objects "
        "and Kuka's random_urdfs whose number ends in 0; "
        f"{len(section['objects_without_scenes'])} more gave no scene), {section['scenes']} "
        f"scenes, {first['n']} scored (view, grasp) pairs per critic, "
        f"{100.0 * first['success_rate']:.0f} % of them successful; every grasp from every view "
        "of its scene, accuracy at threshold 0.5, in %. Data digest "
        f"`{section['digest'][:12]}`.",
        "",
        head,
        "|---" * (len(kinds) + 2) + "|",
    ]
    for name, row in first["by_category"].items():
        cells = " | ".join(f"{critics[k]['by_category'][name]['accuracy']:.1f}" for k in kinds)
        lines.append(f"| {name} | {row['objects']} | {cells} |")
    cells = " | ".join(f"{critics[k]['accuracy']:.1f}" for k in kinds)
    lines.append(f"| **all** | {section['objects']} | {cells} |")
    cells = " | ".join(f"{critics[k]['balanced_accuracy']:.1f}" for k in kinds)
    lines.append(f"| balanced accuracy | {section['objects']} | {cells} |")
    elevs = list(first["by_elevation"])
    lines += [
        "",
        "| critic | " + " | ".join(f"{e} deg" for e in elevs) + " | all |",
        "|---" * (len(elevs) + 2) + "|",
    ]
    for k in kinds:
        acc = critics[k]["by_elevation"]
        cells = " | ".join(f"{acc[e]['accuracy']:.1f}" for e in elevs)
        lines.append(f"| {k} | {cells} | {critics[k]['accuracy']:.1f} |")
    return "\n".join(lines) + "\n"
