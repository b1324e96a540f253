"""VRGrasp-v0's depth_noise argument and reset option: seeded, and off by default bit for bit."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from grasp_env.depth_noise import DepthNoise, noisy_observation
from grasp_env.observation import observation_key

# The default env's observation for seed 0, mug_03 at 30 degrees, as recorded before camera
# ranges and depth noise existed (tests/envs/test_camera_ranges.py records the same digest).
RECORDED_DIGEST = "0dc7f1588eb7a6fa5cd18be0848cfabc"
OPTIONS = {"object": "mug_03", "elevation": 30}
FAR = 2.5 * (1 - 1e-4)


@pytest.fixture(scope="module")
def clean():
    env = gym.make("VRGrasp-v0")
    obs, info = env.reset(seed=0, options=OPTIONS)
    state = env.unwrapped.np_random.bit_generator.state
    env.close()
    return obs, info, state


def test_default_env_is_bit_identical_without_noise(clean):
    obs, _, _ = clean
    assert observation_key(obs).hex() == RECORDED_DIGEST
    env = gym.make("VRGrasp-v0", depth_noise=None)
    again, _ = env.reset(seed=0, options={**OPTIONS, "depth_noise": None})
    assert observation_key(again).hex() == RECORDED_DIGEST
    assert env.unwrapped.depth_noise is None
    env.close()


def test_noise_is_the_last_draw_of_the_episode(clean):
    obs, info, state = clean
    env = gym.make("VRGrasp-v0", depth_noise=DepthNoise())
    noisy, noisy_info = env.reset(seed=0, options=OPTIONS)
    # The same scene and camera: only the depth differs, by sensor noise and holes.
    for key in ("rgb", "mask", "view_matrix", "projection_matrix"):
        assert np.array_equal(noisy[key], obs[key])
    assert noisy_info.keys() == info.keys() and noisy_info["yaw_deg"] == info["yaw_deg"]
    seen = (obs["depth"] < FAR) & (noisy["depth"] < FAR)
    error = (noisy["depth"] - obs["depth"])[seen]
    assert 0.0008 < error.std() < 0.003  # 1 mm at 0.5 m, 2 mm at 0.7 m (the far table)
    assert 0.005 < ((noisy["depth"] >= FAR) & (obs["depth"] < FAR)).mean() < 0.05
    # Exactly noisy_observation with the generator as the clean episode left it.
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = state
    assert np.array_equal(noisy["depth"], noisy_observation(obs, DepthNoise(), rng)["depth"])
    assert noisy["depth"].dtype == np.float32 and env.observation_space.contains(noisy)
    # step returns the same (noisy) observation
    step_obs, *_ = env.step(env.action_space.sample())
    assert np.array_equal(step_obs["depth"], noisy["depth"])
    env.close()


def test_same_seed_same_noise_and_the_option_overrides():
    a, b = gym.make("VRGrasp-v0", depth_noise=DepthNoise()), gym.make("VRGrasp-v0")
    first, _ = a.reset(seed=4, options=OPTIONS)
    again, _ = a.reset(seed=4, options=OPTIONS)
    other, _ = a.reset(seed=5, options=OPTIONS)
    assert np.array_equal(first["depth"], again["depth"])
    assert not np.array_equal(first["depth"], other["depth"])
    by_option, _ = b.reset(seed=4, options={**OPTIONS, "depth_noise": DepthNoise()})
    assert observation_key(by_option) == observation_key(first)
    off, _ = a.reset(seed=4, options={**OPTIONS, "depth_noise": None})
    clean, _ = b.reset(seed=4, options=OPTIONS)
    assert observation_key(off) == observation_key(clean)
    with pytest.raises(ValueError, match="option 'depth_noise' must be a DepthNoise"):
        b.reset(seed=4, options={**OPTIONS, "depth_noise": 0.001})
    with pytest.raises(TypeError, match="depth_noise must be a DepthNoise"):
        gym.make("VRGrasp-v0", depth_noise={"axial_sigma": 0.001})
    a.close()
    b.close()


def test_pickle_keeps_the_noise():
    env = gym.make("VRGrasp-v0", depth_noise=DepthNoise(speck_probability=0.001))
    copy = pickle.loads(pickle.dumps(env.unwrapped))
    assert copy.depth_noise == DepthNoise(speck_probability=0.001)
    first, _ = env.reset(seed=2, options=OPTIONS)
    second, _ = copy.reset(seed=2, options=OPTIONS)
    assert observation_key(first) == observation_key(second)
    env.close()
    copy.close()
