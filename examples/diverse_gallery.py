"""Render the diverse objects as the env's camera sees them (elevation 30), one tile each.

Run: `python examples/diverse_gallery.py [--out docs/images/diverse_objects.png]`: the first
ten objects of each procedural family (three graspable, one large, one flat, twice), twelve of
Kuka's random_urdfs and the three evaluation-only objects; bold titles: diverse-test / eval-only.
"""

import argparse

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import grasp_env
from grasp_env.camera import CameraConfig
from grasp_env.objects import split_of

COLS = 10


def rows():
    for family in grasp_env.DIVERSE_FAMILIES:
        yield family, grasp_env.list_objects(category=family)[:COLS]
    kuka = grasp_env.list_objects(category="kuka")
    yield "kuka", kuka[1:8] + ["kuka_010", "kuka_020"] + ["kuka_011"]
    yield "eval-only", list(grasp_env.EVAL_ONLY_OBJECTS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images/diverse_objects.png")
    args = parser.parse_args()
    env = gym.make("VRGrasp-v0", camera=CameraConfig(width=96, height=96))
    table = list(rows())
    fig, axes = plt.subplots(len(table), COLS, figsize=(COLS * 0.9, len(table) * 1.0))
    for ax in axes.flat:
        ax.axis("off")
    for row, (label, names) in enumerate(table):
        axes[row, 0].text(
            -0.15, 0.5, label, transform=axes[row, 0].transAxes, ha="right", va="center", fontsize=6
        )
        for col, name in enumerate(names):
            obs, info = env.reset(seed=0, options={"object": name, "elevation": 30, "azimuth": 200})
            axes[row, col].imshow(obs["rgb"])
            bold = split_of(name) in ("diverse-test", "eval-only")
            axes[row, col].set_title(name, fontsize=5, fontweight="bold" if bold else "normal")
    fig.suptitle(
        "Diverse objects: 11 procedural families (per row: graspable x3, large, flat, twice), "
        "Kuka's random_urdfs, eval-only (bold: diverse-test / eval-only)",
        fontsize=7,
    )
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    env.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
