"""The batched critic reward: equal to VRGraspCritic-v0's, seeded, monitored, in both vec envs."""

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from agents.rl import RLConfig, make_env, make_vec_env  # noqa: E402
from agents.rl.vec_envs import BatchedCriticReward, EnvMonitors  # noqa: E402
from agents.scoring import score_poses  # noqa: E402
from agents.wrappers import DeferredCriticReward  # noqa: E402

STEPS = 3


def _config(**fields):
    base = {"reward": "critic", "vec": "dummy", "n_envs": 3, "seed": 7}
    return RLConfig(**{**base, **fields})


def _actions(config, seed=0):
    size = 4 if config.design == "top-down" else 6
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (STEPS, config.n_envs, size)).astype(np.float32)


def _vec_rewards(venv, actions):
    """(steps, n_envs) rewards and the last step's infos of random-action steps."""
    venv.reset()
    rewards, infos = [], []
    for step_actions in actions:
        _, reward, dones, infos = venv.step(step_actions)
        assert dones.all()  # one-step episodes
        rewards.append(reward)
    return np.array(rewards), infos


def _reference_rewards(config, actions):
    """Each env on its own, as VRGraspCritic-v0 (no vector env): SB3's seeding and resets."""
    out = np.empty(actions.shape[:2])
    for k in range(config.n_envs):
        env = make_env(config)
        try:
            env.reset(seed=config.seed + k)
            for t, step_actions in enumerate(actions):
                out[t, k] = env.step(step_actions[k])[1]
                env.reset()
        finally:
            env.close()
    return out


@pytest.fixture(scope="module")
def top_down():
    """A batched run's rewards, infos and monitor folder on the top-down height-map design."""
    config = _config(design="top-down", observation="heightmap")
    return config, _actions(config)


def test_batched_rewards_equal_the_per_env_critic_and_are_logged(top_down, tmp_path):
    config, actions = top_down
    venv = make_vec_env(config, monitor_dir=tmp_path)
    try:
        assert isinstance(venv.venv, BatchedCriticReward)
        rewards, infos = _vec_rewards(venv, actions)
    finally:
        venv.close()
    reference = _reference_rewards(config, actions)
    np.testing.assert_allclose(rewards, reference, rtol=0, atol=1e-5)
    assert rewards.max() > 0.05  # not all ~0: the comparison has teeth
    # float32 in DummyVecEnv's reward buffer, as without batching
    assert [info["critic_probability"] for info in infos] == pytest.approx(rewards[-1], rel=1e-6)
    assert all(info["episode"]["l"] == 1 for info in infos)
    assert [info["episode"]["r"] for info in infos] == pytest.approx(rewards[-1], abs=1e-6)
    assert all(info["design"] == "top-down" and info["position"].shape == (3,) for info in infos)
    assert all("critic_pose" not in info for info in infos)  # consumed
    for k in range(config.n_envs):  # each env's Monitor CSV, as SB3's Monitor writes it
        with (tmp_path / f"{k}.monitor.csv").open() as handle:
            header = json.loads(handle.readline()[1:])
            logged = [float(row["r"]) for row in csv.DictReader(handle)]
        assert header["env_id"] == "VRGraspCritic-v0"
        assert logged == pytest.approx(rewards[:, k], abs=1e-6)


def test_same_config_same_rewards_other_seed_other_rewards(top_down):
    config, actions = top_down
    runs = []
    for seed in (config.seed, config.seed, config.seed + 1):
        venv = make_vec_env(RLConfig.from_dict({**config.to_dict(), "seed": seed}))
        try:
            runs.append(_vec_rewards(venv, actions)[0])
        finally:
            venv.close()
    first, again, other = runs
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)


def test_subprocess_envs_give_the_per_env_critics_rewards():
    config = _config(vec="subproc", n_envs=2, seed=3)
    actions = _actions(config, seed=1)
    rewards = {}
    for batched in (True, False):
        venv = make_vec_env(config, batch_critic=batched)
        try:
            assert isinstance(getattr(venv, "venv", None), BatchedCriticReward) is batched
            rewards[batched], infos = _vec_rewards(venv, actions)
        finally:
            venv.close()
        assert [i["critic_probability"] for i in infos] == pytest.approx(rewards[batched][-1])
    np.testing.assert_allclose(rewards[True], rewards[False], rtol=0, atol=1e-5)
    assert rewards[True].max() > 0.01


def _deferred_venv(n=2):
    return DummyVecEnv([lambda: DeferredCriticReward(gym.make("VRGrasp-v0"))] * n)


def _pose(info):
    return np.concatenate([info["position"], info["quaternion"]])[None]


class _ScoreOnly:
    """A scorer with no batched calls: asked env by env."""

    def __init__(self, critic):
        self.critic = critic

    def score(self, observation, poses):
        return self.critic.score(observation, poses)


def test_a_plain_scorer_is_asked_env_by_env(fresh_critic):
    actions = np.random.default_rng(2).uniform(-1, 1, (2, 6)).astype(np.float32)
    rewards = []
    for scorer in (fresh_critic, _ScoreOnly(fresh_critic)):
        venv = BatchedCriticReward(_deferred_venv(), scorer)
        assert venv.batched is (scorer is fresh_critic)
        venv.seed(0)
        venv.reset()
        observations = list(venv._observations)
        _, reward, _, infos = venv.step(actions)
        expected = [
            score_poses(fresh_critic, o, _pose(i))[0]
            for o, i in zip(observations, infos, strict=True)
        ]
        np.testing.assert_allclose(reward, expected, rtol=0, atol=1e-5)
        rewards.append(reward)
        venv.close()
    np.testing.assert_allclose(rewards[0], rewards[1], rtol=0, atol=1e-5)


def test_refusals_name_what_is_wrong(fresh_critic, monkeypatch):
    with pytest.raises(TypeError, match="score"):
        BatchedCriticReward(_deferred_venv(1), object())
    plain = BatchedCriticReward(DummyVecEnv([lambda: gym.make("VRGrasp-v0")]), fresh_critic)
    with pytest.raises(TypeError, match="DeferredCriticReward"):
        plain.reset()
    plain.close()
    venv = BatchedCriticReward(_deferred_venv(1), fresh_critic)
    venv.reset()

    def no_object(observations):
        raise ValueError("observation 0: the observation shows no object")

    monkeypatch.setattr(fresh_critic, "encode_many", no_object)
    venv.step_async(np.zeros((1, 6), dtype=np.float32))  # the envs get their actions first
    with pytest.raises(ValueError, match="vector env: observation 0: .*no object"):
        venv.step_wait()
    venv.close()


def test_env_monitors_of_a_resumed_run_log_to_the_segment_s_files(tmp_path):
    venv = EnvMonitors(DummyVecEnv([lambda: gym.make("CartPole-v1")] * 2), tmp_path, "X", 640)
    try:
        assert sorted(p.name for p in tmp_path.iterdir()) == [
            "0.from640.monitor.csv",
            "1.from640.monitor.csv",
        ]
    finally:
        venv.close()
