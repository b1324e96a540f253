"""Grasp novel objects with CEM over a shipped critic (`critic.RECOMMENDED` by default).

Run: `python examples/cem_with_critic.py [--objects mug_01 teapot_12] [--critic baseline]`

The planner sees only the observation (one RGBD image and the camera matrices), searches 6-DoF
poses ranked by the critic (each line prints how many), and the environment tries the best one.
"""

import argparse

import gymnasium as gym

import agents
import critic
import grasp_env  # noqa: F401  (registers VRGrasp-v0)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["mug_01", "bowl_08", "teapot_12"])
    parser.add_argument(
        "--critic",
        default=critic.RECOMMENDED,
        help=f"a shipped name or a path (default: {critic.RECOMMENDED})",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    planner = agents.CEMPlanner(critic.load(args.critic), seed=args.seed)
    env = gym.make("VRGrasp-v0")
    rows = []
    for k, name in enumerate(args.objects):
        obs, info = env.reset(seed=args.seed + k, options={"object": name})
        result = planner.search(obs)  # .pose (7,) world xyz + quaternion xyzw, .history
        pose = result.pose
        _, reward, _, _, step = env.step(env.unwrapped.pose_to_action(pose[:3], pose[3:]))
        rows.append(
            {
                "object": name,
                "critic": args.critic,
                "score": result.score,
                "outcome": step["outcome"],
            }
        )
        print(
            f"{name:12s} critic {result.score:.2f} after {result.scored} poses in "
            f"{1000 * result.elapsed_s:.0f} ms -> {step['outcome']}"
        )
    env.close()
    return rows


if __name__ == "__main__":
    main()
