"""The smallest VRGrasp-v0 loop: `gym.make`, reset, one random grasp per episode, the outcome.

Run: `python examples/random_agent.py [--episodes 20] [--seed 0]`

A random pose in the workspace almost never holds the object (the benchmark measures 0 %),
which is why the grasp planners in `agents` exist; the loop is the same for any agent.
"""

import argparse
from collections import Counter

import gymnasium as gym

import grasp_env  # noqa: F401  (registers VRGrasp-v0)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    env = gym.make("VRGrasp-v0", split="test")  # the 21 novel objects
    env.action_space.seed(args.seed)
    outcomes: Counter = Counter()
    for episode in range(args.episodes):
        obs, info = env.reset(seed=args.seed + episode)
        action = env.action_space.sample()  # position + approach direction + roll, in [-1, 1]
        obs, reward, terminated, truncated, info = env.step(action)
        assert terminated  # one grasp per episode
        outcomes[info["outcome"]] += 1
        print(f"{info['object']:13s} elevation {info['elevation_deg']:4.0f}: {info['outcome']}")
    env.close()
    print(f"{outcomes['success']}/{args.episodes} random grasps held: {dict(outcomes)}")
    return dict(outcomes)


if __name__ == "__main__":
    main()
