"""CriticReward: the reward is the critic's probability, no physics in "critic" mode, gym.make."""

import gymnasium as gym
import numpy as np
import pytest

from agents import CriticReward


def _pose(env, action):
    position, quaternion = env.unwrapped.action_to_pose(action)
    return np.concatenate([position, quaternion])[None]


def test_critic_reward_equals_critic_score_and_runs_no_physics(fresh_critic, monkeypatch):
    env = CriticReward(gym.make("VRGrasp-v0"), fresh_critic)
    base = env.unwrapped

    def no_trial(*args, **kwargs):
        raise AssertionError("mode='critic' must not run the grasp trial")

    monkeypatch.setattr(base.world, "run_trial", no_trial)
    for seed in range(2):
        obs, _ = env.reset(seed=seed, options={"object": "bottle_00"})
        action = np.random.default_rng(seed).uniform(-1, 1, 6).astype(np.float32)
        out, reward, terminated, truncated, info = env.step(action)
        expected = fresh_critic.score(obs, _pose(env, action))[0]
        assert reward == pytest.approx(expected, abs=1e-12)
        assert info["critic_probability"] == reward and 0.0 <= reward <= 1.0
        assert terminated and not truncated
        np.testing.assert_array_equal(out["depth"], obs["depth"])
        with pytest.raises(RuntimeError, match="reset"):
            env.step(action)  # the episode is over
    env.close()


def test_a_rejected_action_leaves_the_episode_running(fresh_critic):
    env = CriticReward(gym.make("VRGrasp-v0"), fresh_critic)
    env.reset(seed=0, options={"object": "bottle_00"})
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(6, np.nan, dtype=np.float32))
    _, reward, terminated, *_ = env.step(np.zeros(6, dtype=np.float32))
    assert terminated and 0.0 <= reward <= 1.0
    env.close()


def test_mode_both_reports_the_sim_label(fresh_critic, env):
    from agents import AntipodalPlanner

    wrapped = CriticReward(env, fresh_critic, mode="both")
    obs, _ = wrapped.reset(seed=0, options={"object": "bottle_00"})
    pose = AntipodalPlanner(seed=0).plan(obs)  # a grasp that succeeds (test_heuristics)
    action = env.unwrapped.pose_to_action(pose[:3], pose[3:])
    _, reward, terminated, _, info = wrapped.step(action)
    assert info["sim_success"] is True and info["outcome"] == "success"
    assert (
        reward
        == info["critic_probability"]
        == pytest.approx(fresh_critic.score(obs, _pose(env, action))[0], abs=1e-12)
    )
    obs, _ = wrapped.reset(seed=0, options={"object": "bottle_00"})
    high = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], dtype=np.float32)  # 34 cm up: empty air
    _, _, _, _, info = wrapped.step(high)
    assert info["sim_success"] is False and info["outcome"] == "empty"


def test_registered_id_builds_with_a_critic_object(fresh_critic):
    env = gym.make("VRGraspCritic-v0", critic=fresh_critic)
    obs, _ = env.reset(seed=1, options={"object": "cup_00"})
    action = np.zeros(6, dtype=np.float32)
    _, reward, terminated, _, info = env.step(action)
    assert reward == pytest.approx(fresh_critic.score(obs, _pose(env, action))[0], abs=1e-12)
    assert terminated and "sim_success" not in info
    env.close()


def test_bad_arguments_are_refused(fresh_critic, env):
    with pytest.raises(ValueError, match="mode"):
        CriticReward(env, fresh_critic, mode="sim")
    with pytest.raises(TypeError, match="score"):
        CriticReward(env, object())
    wrapped = CriticReward(gym.make("VRGrasp-v0"), fresh_critic)
    with pytest.raises(RuntimeError, match="reset"):
        wrapped.step(np.zeros(6, dtype=np.float32))
    wrapped.close()


def test_deferred_critic_reward_hands_out_the_observation_and_pose_and_runs_no_physics(
    fresh_critic, monkeypatch
):
    from agents.wrappers import DEFERRED_OBSERVATION, DEFERRED_POSE, DeferredCriticReward

    deferred = DeferredCriticReward(gym.make("VRGrasp-v0"))
    scored = CriticReward(gym.make("VRGrasp-v0"), fresh_critic)

    def no_trial(*args, **kwargs):
        raise AssertionError("a deferred critic reward must not run the grasp trial")

    monkeypatch.setattr(deferred.unwrapped.world, "run_trial", no_trial)
    obs, info = deferred.reset(seed=4, options={"object": "mug_00"})
    handed = info[DEFERRED_OBSERVATION]
    assert set(handed) == set(obs) and handed["rgb"] is not obs["rgb"]  # a copy
    for key, value in obs.items():
        np.testing.assert_array_equal(handed[key], value)
    scored.reset(seed=4, options={"object": "mug_00"})
    with pytest.raises(ValueError, match="finite"):
        deferred.step(np.full(6, np.nan, dtype=np.float32))  # refused: the episode goes on
    action = np.random.default_rng(0).uniform(-1, 1, 6).astype(np.float32)
    _, reward, terminated, truncated, info = deferred.step(action)
    assert np.isnan(reward) and terminated and not truncated
    pose = info[DEFERRED_POSE]
    assert pose.shape == (7,) and np.array_equal(pose, _pose(deferred, action)[0])
    np.testing.assert_array_equal(pose[:3], info["position"])
    # The probability of that pose on that observation is what VRGraspCritic-v0 rewards.
    _, expected, *_ = scored.step(action)
    assert fresh_critic.score(handed, pose[None])[0] == pytest.approx(expected, abs=1e-12)
    with pytest.raises(RuntimeError, match="reset"):
        deferred.step(action)
    with pytest.raises(TypeError, match="VRGrasp-v0"):
        DeferredCriticReward(gym.make("CartPole-v1"))
    deferred.close()
    scored.close()


def test_the_registered_id_rewards_with_reward_critic_when_none_is_named(fresh_critic, monkeypatch):
    import critic
    from agents.wrappers import REWARD_CRITIC

    loaded = []

    def fake_load(name, device="cpu"):
        loaded.append(name)
        return fresh_critic

    monkeypatch.setattr(critic, "load", fake_load)
    env = gym.make("VRGraspCritic-v0")
    # The recorded critic-reward figures used the paper's critic, not critic.RECOMMENDED.
    assert loaded == [REWARD_CRITIC] == ["geometry-aware"] != [critic.RECOMMENDED]
    assert env.get_wrapper_attr("critic") is fresh_critic
    env.close()
    gym.make("VRGraspCritic-v0", critic="generalist").close()
    assert loaded[-1] == "generalist"
