"""RL on VRGrasp-v0: stable-baselines3 PPO, SAC and QT-Opt (or any registered algorithm).

Imports torch and SB3; no pybullet of its own (the envs it trains on use it). A policy maps one
observation to one grasp action (``Box(-1, 1, (6,))`` in the full design; an episode is one
grasp), trained on the simulated 0/1 reward (``reward="sim"``, ``VRGrasp-v0``) or on a critic's
success probability (``reward="critic"``, ``VRGraspCritic-v0`` in ``mode="critic"``: no
physics)::

    from agents.rl import RLConfig, load_policy, train
    config = RLConfig(algo="ppo", reward="critic", steps=50_000, algo_kwargs={"n_steps": 128})
    path = train(config, "runs/rl/ppo-critic")
    policy = load_policy("runs/rl/ppo-critic")
    action = policy.act(obs)                                   # obs straight from env.reset()
    position, quaternion = env.unwrapped.action_to_pose(action)

Action designs and observations (`grasp_env.envs.designs`): ``RLConfig(design="object-centric",
observation="heightmap")`` trains on ``VRGraspObjectCentric-v0`` with the 64 x 64 height map
(`make_env` builds a config's env, on either reward; ``docs/rl.md`` says what each learns);
the policy's actions are that design's, so it is evaluated by stepping its own env
(``policy.make_env()``, `agents.evaluation.run_episodes`)::

    config = RLConfig(design="object-centric", observation="heightmap", steps=100_000)
    policy = load_policy(train(config, "runs/rl/ppo-object-centric"))   # 94 % of novel grasps
    env = policy.make_env()
    results = run_episodes(env, policy, episode_set("test", 84))   # agents.evaluation

`agents/__init__` does not import this package (``import agents`` stays free of torch and
SB3): import it as ``agents.rl``. The modules: `algorithms` (the registry: each algorithm's
SB3 class and settings; `register_algorithm` adds one), `config` (`RLConfig`), `features`
(`GraspFeatures`, for any observation; `CriticEncoderFeatures`, the critic's pretrained image
encoder, frozen, for the full one), `qtopt` (`QTOpt`: a grasp Q-function over the height
map, acted on by CEM), `shipped` (`SHIPPED`, `ship`: the policies that come with the
package), `buffers` (`OneStepReplayBuffer`), `models`
(building a model, reading a zip's weights), `records` (``config.json``), `training` (envs,
vec envs, `train`, resuming), `vec_envs` (`BatchedCriticReward`: the critic reward scored in
one batched call per step for all envs; `EnvMonitors`), `policy` (`RLPolicy`, `load_policy`),
`episodes` (`RandomPolicy`).

Algorithms and settings: `RLConfig` holds the run (algorithm, reward, budget, seed, ...); the
algorithm's settings are SB3 keyword arguments kept per algorithm in `agents.rl.algorithms`
and overridden by ``RLConfig.algo_kwargs``. A run's ``config.json`` records the algorithm's
name and its full effective settings.

Observations inside SB3: the env's ``rgb`` is a uint8 Box in [0, 255], which SB3 counts as an
image and wraps in `VecTransposeImage` (channel-first, (3, H, W)); ``mask`` (a uint8 Box in
[0, 1]) and ``depth`` (float32) are not images to SB3 and stay channel-last. `GraspFeatures`
reads each key's layout from the space it is given, so it works on both. With a Dict space
SB3's ``preprocess_obs`` only casts every Box to float and, when ``normalize_images`` is true,
divides the image keys (``rgb`` here) by 255; the policies are built with
``normalize_images=False`` and `GraspFeatures` does all scaling itself, so training and
``predict`` on a raw observation see the same numbers.

Loading runs no code: an SB3 model zip holds ``data`` (JSON in which everything that is not
plain JSON, the observation space, the learning-rate schedule, ..., is cloudpickled and
base64-encoded), ``policy.pth`` and the optimizers' ``*.pth``. SB3's ``BaseAlgorithm.load``
decodes ``data`` with ``cloudpickle.loads`` (``stable_baselines3.common.save_util.json_to_data``),
so a crafted zip runs whatever it likes. Nothing here calls it: `load_policy` and resuming in
`train` rebuild the model from the run's ``config.json`` (algorithm, settings and the recorded
spaces; for a bare zip the spaces of a VRGrasp-v0 env and the algorithm the caller names), read
every ``*.pth`` with ``torch.load(weights_only=True)`` and take only the step counters from
``data``, parsed as plain JSON. Saving still writes SB3's usual zip.

Budget and seeds: every run states its `RLConfig` and its settings (logged to TensorBoard as a
table and saved in ``config.json``). One seed sets Python's, NumPy's and torch's generators
(SB3's ``set_random_seed``), env ``k`` resets first with ``seed + k`` and torch runs on
``torch_threads`` threads (1 by default), so a run with the same config repeats exactly on the
same machine with `DummyVecEnv`; with `SubprocVecEnv` too, since every env keeps its own
generator.
"""

from agents.rl.algorithms import (
    COMMON_KWARGS,
    Algorithm,
    algorithm_names,
    get_algorithm,
    register_algorithm,
)
from agents.rl.buffers import OneStepReplayBuffer
from agents.rl.config import (
    DESIGNS,
    FEATURES,
    MAX_N_ENVS,
    MAX_STEPS,
    OBSERVATIONS,
    REWARD_CRITIC,
    REWARDS,
    SPLITS,
    VECS,
    RLConfig,
)
from agents.rl.episodes import RandomPolicy
from agents.rl.features import (
    DEPTH_CENTER_M,
    DEPTH_SCALE_M,
    CriticEncoderFeatures,
    GraspFeatures,
)
from agents.rl.policy import RLPolicy, load_policy
from agents.rl.records import FORMAT
from agents.rl.shipped import SHIPPED, ship, shipped_card
from agents.rl.training import START_METHOD, make_env, make_vec_env, train
from agents.rl.vec_envs import BatchedCriticReward, EnvMonitors

__all__ = [
    "COMMON_KWARGS",
    "DEPTH_CENTER_M",
    "DEPTH_SCALE_M",
    "DESIGNS",
    "FEATURES",
    "FORMAT",
    "MAX_N_ENVS",
    "MAX_STEPS",
    "OBSERVATIONS",
    "REWARD_CRITIC",
    "REWARDS",
    "SPLITS",
    "START_METHOD",
    "VECS",
    "Algorithm",
    "BatchedCriticReward",
    "CriticEncoderFeatures",
    "EnvMonitors",
    "GraspFeatures",
    "OneStepReplayBuffer",
    "RLConfig",
    "SHIPPED",
    "RandomPolicy",
    "RLPolicy",
    "algorithm_names",
    "get_algorithm",
    "load_policy",
    "make_env",
    "make_vec_env",
    "register_algorithm",
    "ship",
    "shipped_card",
    "train",
]
