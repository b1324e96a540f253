"""The projection layer against pybullet: silhouette IoU and depth error of projected true meshes.

One object per category, every elevation; each mesh voxelized at 64^3 (5 mm, the layer's own
geometry) and at the critic's 32^3 (1 cm, where thin walls quantize). Prints JSON, then one
line per resolution::

    python benchmarks/projection_accuracy.py --out docs/benchmarks/projection_accuracy.json
"""

from __future__ import annotations

import argparse
import json
import pathlib

import gymnasium as gym
import numpy as np

import grasp_env  # noqa: F401 - registers VRGrasp-v0
from critic.projection import render_agreement
from critic.voxelize import voxelize_object

OBJECTS = ("mug_03", "plate_02", "bowl_00", "cup_04", "bottle_05", "teapot_04", "sugarbowl_02")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="write the JSON here too")
    args = parser.parse_args()
    env = gym.make("VRGrasp-v0")
    rows = []
    for name in OBJECTS:
        grids: dict[int, np.ndarray] = {}
        for elevation in (15, 30, 45, 60):
            obs, info = env.reset(seed=1, options={"object": name, "elevation": elevation})
            position, quaternion = env.unwrapped.object_pose()
            placement = info["placement_point"]
            for res in (64, 32):
                if res not in grids:  # the same seed places the object alike at every elevation
                    pose = np.concatenate([position, quaternion])
                    grids[res] = voxelize_object(name, pose, placement, resolution=res)
                iou, err = render_agreement(grids[res], obs, placement)
                rows.append(
                    {
                        "object": name,
                        "elevation_deg": elevation,
                        "resolution": res,
                        "iou": iou,
                        "depth_error_mm": 1000 * err,
                    }
                )
    env.close()
    result = {"command": "python benchmarks/projection_accuracy.py", "rows": rows}
    for res in (64, 32):
        sel = [r for r in rows if r["resolution"] == res]
        result[f"summary_{res}"] = {
            "iou_min": min(r["iou"] for r in sel),
            "iou_max": max(r["iou"] for r in sel),
            "depth_error_mm_min": min(r["depth_error_mm"] for r in sel),
            "depth_error_mm_max": max(r["depth_error_mm"] for r in sel),
        }
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        pathlib.Path(args.out).write_text(text + "\n")
    for res in (64, 32):
        s = result[f"summary_{res}"]
        print(
            f"{res}^3 voxels, {len(OBJECTS)} objects x 4 elevations: silhouette IoU "
            f"{s['iou_min']:.3f}-{s['iou_max']:.3f}, median depth error "
            f"{s['depth_error_mm_min']:.1f}-{s['depth_error_mm_max']:.1f} mm"
        )


if __name__ == "__main__":
    main()
