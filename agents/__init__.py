"""Agents that use the critic: the CEM grasp planner, heuristic baselines, the critic as a reward.

    import agents, critic
    planner = agents.planners.build("cem-generalist", seed=0)   # by name
    planner = agents.CEMPlanner(critic.load(), seed=0)          # over any scorer
    pose = planner.plan(obs)                                    # (7,) world pose
    env = gym.make("VRGraspCritic-v0")                          # reward = critic probability

Where no critic is named (``critic.load()``, the demo, the examples, the command line), the
critic is `critic.RECOMMENDED`. The two defaults whose recorded figures were made with the
paper's ``"geometry-aware"`` critic name it instead, and say why: the critic reward
(`agents.wrappers.REWARD_CRITIC`) and mining (`agents.mining.MINING_CRITIC`).

The modules: `scoring` (the `Scorer` and `Planner` protocols), `planners` (every planner by
name: ``agents.planners.build("cem-antipodal")``), `cem` (the planner), `prior` and `sampling`
(where its proposals come from), `heuristics` (random and antipodal), `wrappers` (the critic
as a reward), `evaluation` (the benchmark's episode set, loop and summary), `mining` (label
the poses CEM picks, to refine a critic), `rl` (stable-baselines3 baselines; imports torch and
SB3, so import it yourself).

Importing the package registers ``VRGraspCritic-v0`` (`agents.wrappers`, which registers it).
Dependencies point one way: `agents` imports `critic` and `grasp_env`, never the reverse; torch
is imported only when a critic is loaded by name or path.
"""

from agents import planners
from agents.cem import CEMConfig, CEMIteration, CEMPlanner, CEMResult
from agents.heuristics import AntipodalPlanner, AntipodalScorer, RandomPlanner
from agents.prior import GraspPrior, load_prior
from agents.sampling import ProposalConfig
from agents.scoring import Planner, PoseBumpScorer, Scorer, check_scores, score_poses
from agents.wrappers import ENV_IDS, CriticReward, make_critic_env

__all__ = [
    "ENV_IDS",
    "AntipodalPlanner",
    "AntipodalScorer",
    "CEMConfig",
    "CEMIteration",
    "CEMPlanner",
    "CEMResult",
    "CriticReward",
    "GraspPrior",
    "Planner",
    "PoseBumpScorer",
    "ProposalConfig",
    "RandomPlanner",
    "Scorer",
    "check_scores",
    "load_prior",
    "make_critic_env",
    "planners",
    "score_poses",
]
