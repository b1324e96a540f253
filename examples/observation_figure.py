"""Draw what VRGrasp-v0 observes: RGB, depth and mask of one object from the four elevations.

Run: `python examples/observation_figure.py [--object mug_03] [--out docs/images/observation.png]`
"""

import argparse

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import grasp_env  # noqa: F401  (registers VRGrasp-v0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="mug_03")
    parser.add_argument("--out", default="docs/images/observation.png")
    args = parser.parse_args()

    env = gym.make("VRGrasp-v0", render_mode="rgb_array")
    elevations = (15, 30, 45, 60)
    fig, axes = plt.subplots(3, 4, figsize=(9, 7))
    for col, elevation in enumerate(elevations):
        obs, info = env.reset(seed=col, options={"object": args.object, "elevation": elevation})
        depth = obs["depth"][..., 0]
        axes[0, col].imshow(obs["rgb"])
        axes[0, col].set_title(f"elevation {elevation} deg", fontsize=9)
        image = axes[1, col].imshow(depth, cmap="viridis", vmin=depth.min(), vmax=depth.min() + 0.6)
        axes[2, col].imshow(obs["mask"][..., 0], cmap="gray")
    fig.colorbar(image, ax=axes[1, :].tolist(), shrink=0.8, label="depth (m)")
    for ax, label in zip(axes[:, 0], ("rgb", "depth", "mask"), strict=True):
        ax.set_ylabel(label)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"VRGrasp-v0 observations of {args.object} (128 x 128, TinyRenderer)")
    fig.savefig(args.out, dpi=100, bbox_inches="tight")
    env.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
