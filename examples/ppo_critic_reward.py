"""Train PPO against the learned critic (no physics in the loop), then test it in simulation.

Run: `python examples/ppo_critic_reward.py [--steps 2048] [--episodes 21]`

`VRGraspCritic-v0` rewards a grasp with the critic's success probability instead of running
the trial, so an episode costs a render and one critic call. The trained policy is then
evaluated where it counts: real VRGrasp-v0 trials. For the budgets behind the benchmark table
use `vrgrasp rl train --algo ppo --reward critic --steps 30000`.

The reward's critic is named: `agents.wrappers.REWARD_CRITIC`, the paper's geometry-aware
critic, not `critic.RECOMMENDED`, because the recorded RL figures were trained against it.
Pass ``--critic generalist`` to reward with another.
"""

import argparse
import tempfile

import gymnasium as gym

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from agents.evaluation import episode_set, run_episodes, summarize
from agents.rl import RLConfig, load_policy, train
from agents.wrappers import REWARD_CRITIC


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2048, help="training episodes")
    parser.add_argument("--episodes", type=int, default=21, help="evaluation episodes")
    parser.add_argument("--out", default=None, help="run folder (default: a temporary one)")
    parser.add_argument("--critic", default=REWARD_CRITIC, help="the reward's critic")
    args = parser.parse_args(argv)

    out = args.out or tempfile.mkdtemp(prefix="vrgrasp-ppo-")
    config = RLConfig(
        algo="ppo", reward="critic", critic=args.critic, steps=args.steps, n_envs=1, vec="dummy"
    )
    train(config, out, progress=False)
    policy = load_policy(out)  # policy.act(obs) -> (6,) action
    env = gym.make("VRGrasp-v0")
    results = run_episodes(env, policy, episode_set("test", args.episodes), progress=False)
    env.close()
    summary = summarize(results)
    print(
        f"PPO after {args.steps} critic-rewarded episodes: {summary['success']:.0%} of "
        f"{args.episodes} simulated grasps on novel objects held; outcomes {summary['outcomes']}"
    )
    return summary


if __name__ == "__main__":
    main()
