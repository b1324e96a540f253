"""VRGraspClutter-v0: the clutter-removal round's rules, observations, determinism and errors."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import psutil
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.spatial.transform import Rotation

import grasp_env
from grasp_env.camera import CameraRanges
from grasp_env.envs import clutter_v0
from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES, RoundTally, clutter_pool

KUKA = "kuka-test"  # Kuka's test objects: few convex hulls each, so scenes settle fast


def _make(**kwargs):
    kwargs.setdefault("split", KUKA)
    kwargs.setdefault("num_objects", 3)
    return gym.make("VRGraspClutter-v0", **kwargs)


def _neck_grasp(env, sid):
    """A side grasp 3 cm below the top of an upright bottle_06 (held in this scene)."""
    position, _ = env.unwrapped.object_poses()[sid]
    height = grasp_env.get_object("bottle_06").height
    side = Rotation.from_euler("yz", [90, 0], degrees=True).as_quat()
    return np.array([position[0], position[1], height - 0.03]), side


def _air_action(env):
    """An action in the air over the workspace's corner: the fingers close on nothing."""
    return env.unwrapped.pose_to_action(
        np.array([0.16, 0.16, 0.3]), Rotation.from_euler("x", 180, degrees=True).as_quat()
    )


def test_registered_with_both_checkers_silent():
    assert "VRGraspClutter-v0" in grasp_env.ENV_IDS
    env = _make(num_objects=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        env.reset(seed=0)  # the passive checker of gym.make checks the first reset and step
        env.step(env.action_space.sample())
    env.close()


@pytest.mark.parametrize("scene", ["packed", "pile"])
def test_observation_keys_and_segmentation(scene):
    env = _make(scene=scene, num_objects=4)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    seg = obs["segmentation"]
    assert seg.shape == (128, 128, 1) and seg.dtype == np.int32
    assert np.array_equal(obs["mask"][..., 0], (seg[..., 0] > 0).astype(np.uint8))
    visible = set(np.unique(seg)) - {0}
    assert visible and visible <= set(info["objects"])
    assert info["placed"] == info["remaining"] == len(env.unwrapped.objects)
    assert info["attempts"] == 0 and info["gsr"] == 0.0 and info["dr"] == 0.0
    assert info["scene"] == scene
    assert info["settled"] or scene == "pile"  # a pile may still creep when its time is up
    env.close()


def test_same_seed_same_round_bit_for_bit():
    def rollout():
        env = _make(scene="pile", num_objects=4)
        env.action_space.seed(7)
        obs, info = env.reset(seed=11)
        frames = [obs]
        outcomes = []
        for _ in range(3):
            obs, reward, terminated, truncated, step_info = env.step(env.action_space.sample())
            frames.append(obs)
            outcomes.append((step_info["outcome"], step_info["lift"], step_info["remaining"]))
            if terminated or truncated:
                break
        poses = env.unwrapped.object_poses()
        env.close()
        return frames, outcomes, info["objects"], poses

    a, b = rollout(), rollout()
    for frame_a, frame_b in zip(a[0], b[0], strict=True):
        assert all(frame_a[k].tobytes() == frame_b[k].tobytes() for k in frame_a)
    assert a[1] == b[1] and a[2] == b[2]
    assert a[3].keys() == b[3].keys()
    for sid in a[3]:
        assert a[3][sid][0].tobytes() == b[3][sid][0].tobytes()


def test_scene_seed_fixes_the_scene_whatever_the_seed():
    env = _make(num_objects=4)
    _, first = env.reset(seed=1, options={"scene_seed": 42})
    poses_first = env.unwrapped.object_poses()
    _, second = env.reset(seed=2, options={"scene_seed": 42})
    poses_second = env.unwrapped.object_poses()
    assert first["objects"] == second["objects"]
    assert first["azimuth_deg"] != second["azimuth_deg"]  # the camera still follows the seed
    for sid in poses_first:
        np.testing.assert_array_equal(poses_first[sid][0], poses_second[sid][0])
    env.close()


def test_a_held_object_leaves_and_a_clear_table_terminates():
    env = _make(num_objects=1)
    obs, info = env.reset(seed=0, options={"objects": ["bottle_06"], "scene": "packed"})
    assert info["objects"] == {1: "bottle_06"}
    position, quaternion = _neck_grasp(env, 1)
    tried = env.unwrapped.grasp(position, quaternion)  # a try that does not end the step
    assert tried["outcome"] == "success" and tried["lifted"] == [1]
    assert env.unwrapped.objects == {1: "bottle_06"}  # grasp() changed nothing
    obs, reward, terminated, truncated, info = env.step(
        env.unwrapped.pose_to_action(position, quaternion)
    )
    assert info["outcome"] == "success" and info["lifted"] == [1] and reward == 1.0
    assert terminated and not truncated
    assert not obs["segmentation"].any() and not obs["mask"].any()  # the cleared table
    assert info["remaining"] == 0 and info["cleared"] == 1 and info["placed"] == 1
    assert info["gsr"] == 1.0 and info["dr"] == 1.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.action_space.sample())
    env.close()


def test_the_others_stay_and_keep_their_ids():
    env = _make()
    _, info = env.reset(seed=0, options={"objects": ["bottle_06", "kuka_000", "kuka_010"]})
    ids_before = dict(info["objects"])
    position, quaternion = _neck_grasp(env, 1)
    obs, _, terminated, truncated, info = env.step(
        env.unwrapped.pose_to_action(position, quaternion)
    )
    assert info["outcome"] == "success" and info["lifted"] == [1]
    assert not terminated and not truncated and info["remaining"] == 2
    assert env.unwrapped.objects == {k: v for k, v in ids_before.items() if k != 1}
    assert 1 not in np.unique(obs["segmentation"])
    assert info["objects"] == ids_before  # the round's roster keeps every id it gave
    env.close()


def test_two_failures_in_a_row_truncate():
    env = _make()
    env.reset(seed=4)
    _, reward, terminated, truncated, info = env.step(_air_action(env))
    assert info["outcome"] == "empty" and reward == 0.0 and not (terminated or truncated)
    _, _, terminated, truncated, info = env.step(_air_action(env))
    assert truncated and not terminated
    assert info["attempts"] == 2 and info["successes"] == 0 and info["failures_in_a_row"] == 2
    assert info["remaining"] == info["placed"] and info["dr"] == 0.0
    env.close()


def test_step_cap_and_failure_rule_are_settable():
    env = _make(max_consecutive_failures=5, max_attempts=3)
    env.reset(seed=4)
    ends = [env.step(_air_action(env))[3] for _ in range(3)]
    assert ends == [False, False, True]
    env.close()


def test_a_pose_in_the_table_collides_and_moves_nothing():
    env = _make()
    env.reset(seed=2)
    before = env.unwrapped.object_poses()
    down = Rotation.from_euler("x", 180, degrees=True).as_quat()
    result = env.unwrapped.grasp(np.array([0.0, 0.0, -0.01]), down)
    assert result["outcome"] == "collision" and result["lifted"] == []
    _, _, _, _, info = env.step(env.unwrapped.pose_to_action(np.array([0.0, 0.0, 0.0]), down))
    assert info["outcome"] == "collision" and info["lost"] == []
    after = env.unwrapped.object_poses()
    for sid in before:
        np.testing.assert_allclose(after[sid][0], before[sid][0], atol=2e-3)
    env.close()


def test_objects_outside_the_workspace_are_removed_and_not_cleared():
    env = _make()
    env.reset(seed=0, options={"objects": ["kuka_000", "kuka_010", "kuka_020"]})
    world = env.unwrapped.world
    body = world.objects[0]
    world.client.resetBasePositionAndOrientation(body, [0.3, 0.0, 0.05], [0, 0, 0, 1])
    world.settle()
    lost = env.unwrapped._remove_strays()
    assert lost == [1] and 1 not in env.unwrapped.objects
    env.close()


def test_round_tally_counts_and_rates():
    tally = RoundTally(placed=4)
    tally = tally.after("empty", 0).after("success", 1).after("multiple", 2)
    assert (tally.attempts, tally.successes, tally.cleared, tally.failures_in_a_row) == (3, 1, 3, 1)
    assert tally.gsr == pytest.approx(1 / 3) and tally.dr == pytest.approx(3 / 4)
    assert RoundTally(placed=0).gsr == 0.0 and RoundTally(placed=0).dr == 0.0
    assert "multiple" in CLUTTER_OUTCOMES
    with pytest.raises(ValueError, match="outcome"):
        tally.after("won", 1)


def test_pools():
    kuka = clutter_pool("kuka-test")
    assert len(kuka) == 100 and all(name.endswith("0") for name in kuka)
    assert clutter_pool("test") == grasp_env.list_objects("test")
    assert clutter_pool(["mug_00"]) == ["mug_00"]
    training = clutter_pool("training")
    assert training == grasp_env.list_objects("train") + grasp_env.list_objects("diverse-train")
    assert not set(training) & set(clutter_pool("test") + clutter_pool("diverse-test"))


@pytest.mark.parametrize(
    ("kwargs", "options", "match"),
    [
        ({"num_objects": 0}, None, "num_objects"),
        ({"num_objects": 11}, None, "num_objects"),
        ({"split": "nonsense"}, None, "split"),
        ({"scene": "heap"}, None, "scene"),
        ({"camera_ranges": CameraRanges(distance=(0.3, 3.0))}, None, "camera_ranges.distance"),
        ({}, {"num_objects": 12}, "num_objects"),
        ({}, {"split": "tableware"}, "split"),
        ({}, {"objects": "mug_00"}, "list of object names"),
        ({}, {"scene_seed": -1}, "scene_seed"),
        ({}, {"wobble": 1}, "unknown reset option"),
        ({}, {"objects": ["plate_00"] * 3, "scene": "packed"}, "do not fit"),
    ],
)
def test_bad_options_are_refused_clearly(kwargs, options, match):
    with pytest.raises(ValueError, match=match):
        env = _make(**kwargs)
        env.reset(seed=0, options=options)


def test_settling_is_bounded(monkeypatch):
    env = _make(scene="pile", num_objects=5)
    world = env.unwrapped.world
    steps = []
    step = world._step
    monkeypatch.setattr(world, "_step", lambda: (steps.append(1), step()))
    env.reset(seed=5)
    dt = env.unwrapped.protocol.time_step
    bound = (clutter_v0.PILE_DROP_TIME + 2 * clutter_v0.SETTLE_TIME) / dt + 1
    assert 0 < len(steps) <= bound
    env.close()


def test_pickles_and_rebuilds_give_the_same_round():
    env = _make(num_objects=3)
    clone = pickle.loads(pickle.dumps(env))
    clone.unwrapped.world.rebuild_budget_bytes = 0  # rebuild the scene at every reset
    for seed in (0, 1):
        obs_a, info_a = env.reset(seed=seed)
        obs_b, info_b = clone.reset(seed=seed)
        assert info_a["objects"] == info_b["objects"]
        assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    assert clone.unwrapped.world.rebuilds >= 1
    env.close()
    clone.close()


def _memory_growth(rounds: int, warmup: int) -> float:
    # A fixed pool of six, so that every object's meshes and footprint are cached in warm-up.
    pool = ["kuka_000", "kuka_010", "kuka_020", "kuka_110", "kuka_230", "kuka_360"]
    env = _make(num_objects=3, split=pool)
    env.action_space.seed(0)
    world = env.unwrapped.world
    world.rebuild_budget_bytes = 2**18  # rebuild every few dozen rounds, so the test sees it
    process = psutil.Process()

    def cycle(start, n):
        for k in range(start, start + n):
            env.reset(seed=k, options={"scene": ("packed", "pile")[k % 2]})
            env.step(env.action_space.sample())

    cycle(0, warmup)
    before, rebuilds = process.memory_info().rss, world.rebuilds
    cycle(warmup, rounds)
    growth = process.memory_info().rss - before
    assert world.rebuilds - rebuilds >= 2  # what pybullet keeps of removed bodies is freed
    env.close()
    return growth / rounds


def test_memory_per_round_is_flat():
    per_round = _memory_growth(rounds=150, warmup=100)
    assert per_round < 4096, f"resident memory grew {per_round / 1024:.1f} kB per round"


@pytest.mark.slow
def test_memory_flat_over_1000_rounds():
    per_round = _memory_growth(rounds=1000, warmup=150)
    assert per_round < 4096, f"resident memory grew {per_round / 1024:.1f} kB per round"
