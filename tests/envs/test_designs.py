"""The RL action designs and the compact observation (grasp_env.envs.designs)."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import grasp_env
from grasp_env.camera import CameraConfig, backproject_depth
from grasp_env.envs.designs import (
    CROP_SIZE,
    DEPTH_RANGE_M,
    DESIGN_IDS,
    REACH_MAX,
    REACH_MIN,
    WINDOW_M,
    CompactObservation,
    DesignAction,
    make_design_env,
    visible_object,
    wrap,
)
from grasp_env.envs.vr_grasp_v0 import VRGraspEnv

ALLOWED_WARNINGS = (
    # As in test_vr_grasp_v0: metric float depth and a 0/1 mask are not SB3's uint8 pictures.
    "is an image but its `dtype` is (float32)",
    "is an image but the upper and lower bounds are not in [0, 255]",
    # check_env is given the env as the designs are used: wrapped.
    "is different from the unwrapped version",
)
CORNERS = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4)).reshape(4, -1).T.astype(np.float32)


def _design(env) -> DesignAction:
    while not isinstance(env, DesignAction):
        env = env.env
    return env


def _obs_equal(a, b):
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def top_down():
    env = gym.make("VRGraspTopDown-v0", observation="compact")
    yield env
    env.close()


def test_registered_with_their_spaces(top_down):
    assert set(DESIGN_IDS.values()) <= set(grasp_env.ENV_IDS) and DESIGN_IDS["full"] == "VRGrasp-v0"
    assert all(i in gym.registry for i in grasp_env.ENV_IDS)
    assert top_down.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    space = top_down.observation_space
    assert {k: (s.shape, s.dtype) for k, s in space.spaces.items()} == {
        "depth": ((64, 64, 1), np.float32),
        "mask": ((64, 64, 1), np.uint8),
        "camera": ((6,), np.float32),
        "object": ((7,), np.float32),
    }
    obs, info = top_down.reset(seed=0, options={"object": "bottle_06", "elevation": 30})
    assert space.contains(obs) and info["visible_points"] > 500
    assert top_down.spec.kwargs == {"design": "top-down", "observation": "compact"}
    env = gym.make("VRGraspObjectCentric-v0")
    assert (
        env.action_space.shape == (6,) and env.observation_space == VRGraspEnv().observation_space
    )
    env.close()
    with pytest.raises(ValueError, match="design must be one of"):
        make_design_env("sideways")
    with pytest.raises(ValueError, match="observation must be one of"):
        gym.make("VRGraspTopDown-v0", observation="tiny")


def test_visible_object_is_the_masked_depth_points(top_down):
    base = top_down.unwrapped
    obs, _ = base.reset(seed=3, options={"object": "mug_03", "elevation": 45})
    visible = visible_object(obs)
    points = backproject_depth(
        obs["depth"], obs["view_matrix"], obs["projection_matrix"], obs["mask"]
    )
    np.testing.assert_allclose(visible.centroid, points.mean(axis=0))
    assert visible.count == len(points) == int(obs["mask"].sum())
    frame = visible.frame
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame) == pytest.approx(1.0)
    assert frame[2, 0] == 0.0 and np.allclose(frame[:, 2], [0, 0, 1])  # x on the table, z up
    assert frame[:, 0] @ visible.axis > 0  # x points away from the camera
    local = (points - visible.centroid) @ frame
    np.testing.assert_allclose([local.min(0), local.max(0)], [visible.lower, visible.upper])
    assert visible.top == pytest.approx(points[:, 2].max())
    # A mug 8-10 cm across: half its width plus 1 cm.
    assert 0.05 < visible.reach < 0.07 and REACH_MIN <= visible.reach <= REACH_MAX


def test_top_down_box_maps_within_its_bounds(top_down):
    top_down.reset(seed=1, options={"object": "teapot_00", "elevation": 60})
    design = _design(top_down)
    visible, low, high = design.visible, *design.height_range()
    assert low == pytest.approx(0.025 + 0.003) and high == pytest.approx(visible.top)
    rng = np.random.default_rng(0)
    actions = np.concatenate([CORNERS, rng.uniform(-1, 1, (64, 4)).astype(np.float32)])
    for a in actions:
        position, quaternion = design.pose(a)
        offset = visible.frame.T @ (position - visible.centroid)
        np.testing.assert_allclose(offset[:2], a[:2] * visible.reach, atol=1e-9)
        assert position[2] == pytest.approx(low + (a[2] + 1) / 2 * (high - low))
        axes = Rotation.from_quat(quaternion).as_matrix()
        np.testing.assert_allclose(axes[:, 2], [0, 0, -1], atol=1e-9)  # straight down
        closing = visible.frame.T @ axes[:, 1]
        assert math.atan2(closing[1], closing[0]) == pytest.approx(a[3] * math.pi / 2, abs=1e-6)


def test_object_centric_box_maps_within_its_bounds():
    env = gym.make("VRGraspObjectCentric-v0")
    env.reset(seed=2, options={"object": "plate_00", "elevation": 30})
    design = _design(env)
    visible, (low, high) = design.visible, design.height_range()
    assert (low, high) == pytest.approx((0.01, visible.top + 0.02))
    assert visible.reach > 0.08  # a plate's reach covers its rim
    for a in np.random.default_rng(1).uniform(-1, 1, (64, 6)):
        position, quaternion = design.pose(a)
        offset = visible.frame.T @ (position - visible.centroid)
        np.testing.assert_allclose(offset[:2], a[:2] * visible.reach, atol=1e-9)
        assert low - 1e-9 <= position[2] <= high + 1e-9
        approach = visible.frame.T @ Rotation.from_quat(quaternion).as_matrix()[:, 2]
        polar = (a[4] + 1) * math.pi / 4
        assert approach[2] == pytest.approx(-math.cos(polar))  # never from below the table
        assert math.atan2(approach[1], approach[0]) == pytest.approx(a[3] * math.pi, abs=1e-6)
    # The pose tried is the action's (clipped into the workspace box), reported in info.
    action = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.6], np.float32)
    position, quaternion = design.pose(action)
    _, _, terminated, _, info = env.step(action)
    assert terminated and info["design"] == "object-centric"
    np.testing.assert_allclose(info["position"], position, atol=1e-6)
    same = Rotation.from_quat(info["quaternion"]).inv() * Rotation.from_quat(quaternion)
    assert same.magnitude() < 1e-5 or abs(same.magnitude() - math.pi) < 1e-5  # fingers swapped
    np.testing.assert_array_equal(info["design_action"], action)
    env.close()


def test_a_known_top_down_grasp_holds_a_bottle(top_down):
    # Straight down at the visible centroid, 90 % of the way up, jaws closing along the view.
    for seed in (0, 1):
        top_down.reset(seed=seed, options={"object": "bottle_06", "elevation": 30})
        _, reward, terminated, _, info = top_down.step(np.array([0, 0, 0.8, 0], np.float32))
        assert (reward, terminated, info["outcome"]) == (1.0, True, "success")
        assert info["position"][2] > 0.2  # the neck, near the visible top
        # Too low: the palm hits the bottle's top.
        top_down.reset(seed=seed, options={"object": "bottle_06", "elevation": 30})
        assert top_down.step(np.array([0, 0, -1, 0], np.float32))[4]["outcome"] == "collision"


def test_bad_actions_raise_and_the_episode_goes_on(top_down):
    top_down.reset(seed=0, options={"object": "cup_00"})
    for bad, match in (
        ([0, 0, 0], "shape"),
        ([0, 0, np.nan, 0], "finite"),
        ([2, 0, 0, 0], "lie in"),
    ):
        with pytest.raises(ValueError, match=match):
            top_down.step(np.array(bad, np.float32))
    assert top_down.step(np.zeros(4, np.float32))[2]


def test_compact_crop_is_metric_whatever_the_camera_distance():
    areas = []
    for distance in (0.5, 0.75):
        env = CompactObservation(VRGraspEnv(camera=CameraConfig(distance=distance)))
        raw, _ = env.env.reset(seed=4, options={"object": "bowl_01", "elevation": 45})
        obs = env.observation(raw)
        areas.append((obs["mask"].sum(), raw["mask"].sum()))
        depth = obs["depth"][..., 0]
        assert depth.max() == DEPTH_RANGE_M and depth.min() < -0.02  # front rim before centroid
        on = obs["mask"][..., 0] == 1
        assert np.all(np.abs(depth[on]) < 0.15)  # the object lies within 15 cm of its centroid
        eye_distance = np.linalg.norm(obs["camera"][:3])
        assert eye_distance == pytest.approx(distance, abs=0.08)
        env.close()
    (near, raw_near), (far, raw_far) = areas
    assert raw_near / raw_far > 1.8  # the raw mask shrinks with distance ...
    assert near / far == pytest.approx(1.0, abs=0.1)  # ... the 5 mm-per-pixel crop does not
    assert WINDOW_M / CROP_SIZE == 0.005


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    for env_id, observation in (
        ("VRGraspTopDown-v0", "compact"),
        ("VRGraspObjectCentric-v0", "full"),
    ):
        env = gym.make(env_id, observation=observation)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=True)
        bad = [
            str(w.message) for w in caught if not any(a in str(w.message) for a in ALLOWED_WARNINGS)
        ]
        env.close()
        assert not bad, bad


def test_pickles_and_repeats_with_a_seed():
    env = gym.make("VRGraspTopDown-v0", observation="compact", split="test")
    clone = pickle.loads(pickle.dumps(env))
    other = gym.make("VRGraspTopDown-v0", observation="compact", split="test")
    results = []
    for e in (env, clone, other):
        e.action_space.seed(5)
        rows = []
        for seed in (5, 6):
            obs, info = e.reset(seed=seed)
            obs_step, reward, _, _, step = e.step(e.action_space.sample())
            assert _obs_equal(obs, obs_step)
            rows.append((obs, info["object"], reward, step["outcome"], step["position"].tolist()))
        results.append(rows)
        e.close()
    for rows in results[1:]:
        for (obs_a, *rest_a), (obs_b, *rest_b) in zip(results[0], rows, strict=True):
            assert _obs_equal(obs_a, obs_b) and rest_a == rest_b
    assert results[0][0][1] != results[0][1][1] or results[0][0][4] != results[0][1][4]


def test_wrap_composes_over_any_vrgrasp_env():
    base = gym.make("VRGrasp-v0")
    assert wrap(base) is base
    env = wrap(base, "top-down", "compact")
    assert isinstance(env, CompactObservation) and env.action_space.shape == (4,)
    assert env.spec.id == "VRGrasp-v0"  # the wrappers keep the wrapped env's spec
    no_mask = CompactObservation(base, with_mask=False)
    assert "mask" not in no_mask.observation_space.spaces
    obs, _ = no_mask.reset(seed=0, options={"object": "cup_00"})
    assert no_mask.observation_space.contains(obs)
    with pytest.raises(TypeError, match="Dict observation"):
        CompactObservation(no_mask)
    env.close()
