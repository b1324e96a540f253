import multiprocessing as mp
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import grasp_env
from grasp_env.envs import VRGraspEnv

# Warnings we accept from check_env, each with the reason.
ALLOWED_WARNINGS = (
    # stable-baselines3 expects every image-shaped key to be a uint8 picture in [0, 255] for its
    # CNN policy. Our depth is metric float32 and our mask is 0/1 on purpose (the env's
    # docstring); the RL baselines wrap the observation for SB3 instead.
    "observation depth is an image but its `dtype` is (float32)",
    "observation space depth is an image but the upper and lower bounds are not in [0, 255]",
    "observation space mask is an image but the upper and lower bounds are not in [0, 255]",
)


def _obs_equal(a, b):
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _rollout(seed, n=3, objects=("mug_00", "bowl_01", "bottle_02")):
    """Reset + one random action per episode; returns observations and infos."""
    env = gym.make("VRGrasp-v0")
    env.action_space.seed(seed)
    out = []
    for k, name in enumerate(objects[:n]):
        obs, info = env.reset(seed=seed + k, options={"object": name})
        _, reward, terminated, truncated, step_info = env.step(env.action_space.sample())
        out.append((obs, info["azimuth_deg"], reward, step_info["outcome"], step_info["lift"]))
    env.close()
    return out


def _rollout_in_child(seed, queue):
    queue.put(pickle.dumps(_rollout(seed)))


def test_registered_and_spaces():
    assert "VRGrasp-v0" in gym.registry
    assert grasp_env.ENV_IDS == (
        "VRGrasp-v0",
        "VRGraspObjectCentric-v0",
        "VRGraspTopDown-v0",
        "VRGraspClutter-v0",
        "VRGraspClutterObjectCentric-v0",
    )
    assert all(env_id in gym.registry for env_id in grasp_env.ENV_IDS)
    env = gym.make("VRGrasp-v0")
    assert env.action_space.shape == (6,)
    obs, info = env.reset(seed=0, options={"object": "mug_03", "elevation": 30})
    assert obs["rgb"].shape == (128, 128, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (128, 128, 1) and obs["depth"].dtype == np.float32
    assert obs["mask"].shape == (128, 128, 1) and obs["mask"].dtype == np.uint8
    assert obs["view_matrix"].shape == (16,) and obs["view_matrix"].dtype == np.float32
    assert obs["projection_matrix"].shape == (16,)
    assert env.observation_space.contains(obs)
    assert 50 < obs["mask"].sum() < 128 * 128 / 2  # the object is in view, not filling it
    assert info["object"] == "mug_03" and info["elevation_deg"] == 30
    assert env.unwrapped.metadata["renderer"] == "tiny"
    assert type(env.unwrapped).metadata.get("renderer") is None  # class metadata untouched
    env.close()


def _assert_no_unexpected_warnings(check) -> None:
    """Run a checker on a fresh env; fail on any warning outside ALLOWED_WARNINGS."""
    env = VRGraspEnv()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check(env)
    bad = [w for w in caught if not any(a in str(w.message) for a in ALLOWED_WARNINGS)]
    env.close()
    assert not bad, [str(w.message) for w in bad]


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    _assert_no_unexpected_warnings(lambda env: check_env(env, skip_render_check=True))


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    _assert_no_unexpected_warnings(lambda env: check_env(env, warn=True))


def test_same_seed_same_everything_in_one_process():
    """Two live envs, stepped in turn, give bit-identical observations and trial results."""
    envs = [gym.make("VRGrasp-v0"), gym.make("VRGrasp-v0")]
    for env in envs:
        env.action_space.seed(7)
    for k, name in enumerate(("mug_00", "bowl_01", "bottle_02", None)):
        options = {"object": name} if name else None
        (obs_a, info_a), (obs_b, info_b) = (e.reset(seed=7 + k, options=options) for e in envs)
        assert _obs_equal(obs_a, obs_b) and info_a["object"] == info_b["object"]
        step_a, step_b = (e.step(e.action_space.sample()) for e in envs)
        assert step_a[1:4] == step_b[1:4]
        assert {k: step_a[4][k] for k in ("outcome", "lift", "steps", "object_position")} == {
            k: step_b[4][k] for k in ("outcome", "lift", "steps", "object_position")
        }
    for env in envs:
        env.close()


def test_same_seed_same_everything_in_spawned_processes():
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_rollout_in_child, args=(11, queue)) for _ in range(2)]
    for p in procs:
        p.start()
    results = [pickle.loads(queue.get(timeout=300)) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    here = _rollout(11)
    for run in results:
        for (obs_a, *rest_a), (obs_b, *rest_b) in zip(run, here, strict=False):
            assert _obs_equal(obs_a, obs_b)
            assert rest_a == rest_b


def test_history_independence_through_the_env():
    env = gym.make("VRGrasp-v0")
    env.reset(seed=3, options={"object": "cup_04"})
    u = env.unwrapped
    position, _ = u.object_pose()
    pose = (position + [0.0, 0.0, 0.06], np.array([1.0, 0.0, 0.0, 0.0]))
    first = u.grasp(*pose)
    rng = np.random.default_rng(0)
    for _ in range(200):  # hundreds of unrelated trials, many of them moving the cup
        u.grasp(position + rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.05], rng.normal(size=4))
    assert u.grasp(*pose) == first
    env.close()


def test_different_seeds_differ():
    env = gym.make("VRGrasp-v0")
    a, info_a = env.reset(seed=1)
    b, info_b = env.reset(seed=2)
    assert (info_a["object"], info_a["azimuth_deg"]) != (info_b["object"], info_b["azimuth_deg"])
    env.close()


def test_split_option_picks_from_the_split():
    env = gym.make("VRGrasp-v0")
    test_objects = set(grasp_env.list_objects(split="test"))
    for seed in range(5):
        _, info = env.reset(seed=seed, options={"split": "test"})
        assert info["object"] in test_objects and info["split"] == "test"
    env.close()


@pytest.mark.parametrize(
    "action, message",
    [
        (np.full(6, np.nan, dtype=np.float32), "finite"),
        (np.array([0, 0, 0, np.inf, 0, 0], dtype=np.float32), "finite"),
        (np.zeros(7, dtype=np.float32), "shape"),
        (np.full(6, 2.0, dtype=np.float32), r"\[-1, 1\]"),
    ],
)
def test_bad_actions_raise_value_error(action, message):
    env = gym.make("VRGrasp-v0")
    env.reset(seed=0, options={"object": "plate_00"})
    with pytest.raises(ValueError, match=message):
        env.step(action)
    env.close()


def test_bad_reset_options_raise():
    env = gym.make("VRGrasp-v0")
    with pytest.raises((ValueError, KeyError), match="did you mean mug_09"):
        env.reset(options={"object": "mug_99"})  # the message suggests close names
    with pytest.raises(ValueError, match="split"):
        env.reset(options={"split": "validation"})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"colour": "red"})
    with pytest.raises(ValueError, match="elevation"):
        env.reset(options={"elevation": 95})
    env.close()


def test_step_before_reset_and_after_end():
    env = VRGraspEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6, dtype=np.float32))
    env.reset(seed=0, options={"object": "mug_00"})
    env.step(np.zeros(6, dtype=np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6, dtype=np.float32))
    env.close()


def test_close_twice_and_pickle_round_trip():
    env = VRGraspEnv(split="test")
    clone = pickle.loads(pickle.dumps(env))
    assert clone.split == "test"
    a, _ = env.reset(seed=5)
    b, _ = clone.reset(seed=5)
    assert _obs_equal(a, b)
    for e in (env, clone):
        e.close()
        e.close()


def test_rgb_array_render_shows_the_scene():
    env = gym.make("VRGrasp-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"object": "teapot_00"})
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    env.close()


def _make_env():
    return gym.make("VRGrasp-v0")


def test_async_vector_env_with_spawned_workers():
    envs = gym.vector.AsyncVectorEnv([_make_env, _make_env], context="spawn")
    obs, infos = envs.reset(seed=[0, 1])
    assert obs["rgb"].shape == (2, 128, 128, 3)
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert terminated.all() and rewards.shape == (2,)
    envs.close()
