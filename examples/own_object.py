"""Grasp your own object: any mesh or URDF file goes straight into `reset(options=...)`.

Run: `python examples/own_object.py [--mesh path/to/object.obj]`

Without `--mesh` this writes a tin (a 6 cm cylinder with a lid rim, made with trimesh) to a
temporary folder. Meshes are in metres with +z up; VRGrasp builds the collision hulls the
first time and caches them. CEM with the recommended shipped critic (`critic.load()`,
`critic.RECOMMENDED`) then plans on what the camera sees, as it would for the built-in objects.

How well the critic transfers depends on how close your object is to what it was trained on;
`benchmarks/grasp_success.py` measures it on objects nobody here made (pybullet_data's) the
same way, and `docs/own_objects.md` says what to check when a mesh's grasps keep colliding.
"""

import argparse
import pathlib
import tempfile

import gymnasium as gym
import trimesh

import agents
import critic
import grasp_env  # noqa: F401  (registers VRGrasp-v0)


def tin(folder: pathlib.Path) -> pathlib.Path:
    """A 6 cm wide, 12 cm tall tin with a 6.6 cm lid, as an OBJ file (metres, +z up)."""
    body = trimesh.creation.cylinder(radius=0.03, height=0.11, sections=48)
    body.apply_translation([0.0, 0.0, 0.055])
    lid = trimesh.creation.cylinder(radius=0.033, height=0.01, sections=48)
    lid.apply_translation([0.0, 0.0, 0.115])
    path = folder / "tin.obj"
    trimesh.util.concatenate([body, lid]).export(path)
    return path


def main(argv: list[str] | None = None) -> list[str]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh", default=None, help="a mesh (.obj, .stl, ...) or .urdf file")
    parser.add_argument("--episodes", type=int, default=4)
    args = parser.parse_args(argv)

    path = pathlib.Path(args.mesh) if args.mesh else tin(pathlib.Path(tempfile.mkdtemp()))
    planner = agents.CEMPlanner(critic.load())  # critic.RECOMMENDED
    env = gym.make("VRGrasp-v0")
    outcomes = []
    for episode in range(args.episodes):
        obs, info = env.reset(seed=episode, options={"object": str(path)})
        pose = planner.plan(obs)
        _, reward, _, _, step = env.step(env.unwrapped.pose_to_action(pose[:3], pose[3:]))
        outcomes.append(step["outcome"])
        print(
            f"{path.name} ({info['category']}) at {info['elevation_deg']:.0f} deg: critic "
            f"{planner.last_score:.2f} -> {step['outcome']}"
        )
    env.close()
    print(f"{outcomes.count('success')}/{len(outcomes)} grasps of {path.name} held")
    return outcomes


if __name__ == "__main__":
    main()
