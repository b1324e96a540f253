"""Render all 101 objects as the env's camera sees them (elevation 30), one tile each.

Run: `python examples/object_gallery.py [--out docs/images/objects.png]` (about 10 s once the
objects are built; the first run builds them, about 15 s).
"""

import argparse

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import grasp_env
from grasp_env.camera import CameraConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images/objects.png")
    args = parser.parse_args()

    env = gym.make("VRGrasp-v0", camera=CameraConfig(width=96, height=96))
    cols = max(grasp_env.OBJECT_COUNTS.values())
    fig, axes = plt.subplots(len(grasp_env.CATEGORIES), cols, figsize=(cols * 0.9, 7 * 1.0))
    for ax in axes.flat:
        ax.axis("off")
    for row, category in enumerate(grasp_env.CATEGORIES):
        for col, name in enumerate(grasp_env.list_objects(category=category)):
            obs, info = env.reset(seed=0, options={"object": name, "elevation": 30, "azimuth": 200})
            axes[row, col].imshow(obs["rgb"])
            style = "bold" if info["split"] == "test" else "normal"
            axes[row, col].set_title(name, fontsize=5, fontweight=style)
    fig.suptitle("The 101 VRGrasp objects (bold: the 21 novel test objects)", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    env.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
