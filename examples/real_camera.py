"""Plan a grasp from a frame as a real RGBD camera hands it over (OpenCV conventions, no mask).

Run: `python examples/real_camera.py [--objects mug_01 bowl_08] [--fov 55 --distance 0.6]`

VRGrasp-v0 renders the scene at a camera of its own (here 55 degrees of field of view at 0.6 m,
not the 45 degrees at 0.5 m the critic was trained with; 128 x 128). `grasp_env.to_opencv`
turns the observation into what a RealSense driver gives: RGB, uint16 millimetre depth with 0
where nothing was seen, a 3x3 `K` and a 4x4 OpenCV camera-to-world transform. The mask is
dropped: `critic.observation_from_rgbd` segments the object as what stands above the table
plane it fits in the depth, and builds the observation the planner reads. The env then tries
the planned grasp. With a real camera, replace the render by the driver's frame and the
calibrated camera pose (and try the grasp on the robot).
"""

import argparse

import gymnasium as gym
import numpy as np

import agents
import critic
import grasp_env
from grasp_env.camera import CameraConfig


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["mug_01", "bowl_08"])
    parser.add_argument(
        "--planner",
        default=f"cem-{critic.RECOMMENDED}",
        help=f"a planner name, agents.planners (default: cem-{critic.RECOMMENDED})",
    )
    parser.add_argument("--fov", type=float, default=55.0, help="vertical field of view, deg")
    parser.add_argument("--distance", type=float, default=0.6, help="eye to aim point, metres")
    parser.add_argument("--elevation", type=float, default=40.0, help="degrees")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    camera = CameraConfig(fov_deg=args.fov, distance=args.distance)  # 128 x 128
    env = gym.make("VRGrasp-v0", camera=camera)
    planner = agents.planners.build(args.planner, seed=args.seed)
    rows = []
    for k, name in enumerate(args.objects):
        options = {"object": name, "elevation": args.elevation}
        obs, _ = env.reset(seed=args.seed + k, options=options)
        # What the driver hands over: rgb (H, W, 3) uint8, depth (H, W) uint16 mm (0: none),
        # K (3, 3) with integer pixel centres, cam_to_world (4, 4) OpenCV (x right, y down).
        rgb, depth_mm, K, cam_to_world = grasp_env.to_opencv(obs)
        frame = critic.observation_from_rgbd(rgb, depth_mm, K, cam_to_world, depth_scale=0.001)
        truth, found = obs["mask"][..., 0] > 0, frame["mask"][..., 0] > 0
        iou = float((truth & found).sum() / (truth | found).sum())
        pose = planner.plan(frame)  # (7,) world xyz + quaternion xyzw
        _, _, _, _, step = env.step(env.unwrapped.pose_to_action(pose[:3], pose[3:]))
        rows.append({"object": name, "mask_iou": iou, "success": bool(step["success"])})
        print(
            f"{name:10s} fx {K[0, 0]:.1f} px, {int((depth_mm > 0).sum())} depth readings, "
            f"mask IoU {iou:.3f} against the renderer's -> success {step['success']} "
            f"({step['outcome']})"
        )
    env.close()
    held = sum(r["success"] for r in rows)
    print(f"{held}/{len(rows)} grasps held, planned from frames without a mask")
    print(f"mean mask IoU {np.mean([r['mask_iou'] for r in rows]):.3f}")
    return rows


if __name__ == "__main__":
    main()
