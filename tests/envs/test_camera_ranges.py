"""VRGrasp-v0's randomized camera (camera_ranges, the camera reset option) and its default."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from grasp_env.camera import (
    CameraConfig,
    CameraRanges,
    cam2world_cv,
    intrinsic_cv,
    perspective_projection_matrix,
)
from grasp_env.envs import VRGraspEnv
from grasp_env.observation import observation_key

# Recorded from the code before camera ranges existed (commit e875f14), seed 0, mug_03 at 30
# degrees: the default env must give exactly these. The digest covers the rendered images
# too, so it changes if the mug's recipe or the renderer changes; the matrix and the draws do
# not depend on either.
RECORDED = {
    "digest": "0dc7f1588eb7a6fa5cd18be0848cfabc",
    "azimuth_deg": 292.77728611209807,
    "yaw_deg": 229.30620743572354,
    "view_matrix": [
        0.9220166802406311,
        -0.19357505440711975,
        0.3352818191051483,
        0.0,
        0.3871501088142395,
        0.46100834012031555,
        -0.7984898686408997,
        0.0,
        -0.0,
        0.8660253882408142,
        0.5,
        0.0,
        0.02339835837483406,
        -0.06791919469833374,
        -0.5623605251312256,
        1.0,
    ],
}
RECORDED_SEED_11 = {"object": "bottle_13", "azimuth_deg": 53.25339044788414, "elevation": 15.0}

ALLOWED_WARNINGS = (  # as tests/envs/test_vr_grasp_v0.py, with the same reasons
    "observation depth is an image but its `dtype` is (float32)",
    "observation space depth is an image but the upper and lower bounds are not in [0, 255]",
    "observation space mask is an image but the upper and lower bounds are not in [0, 255]",
)


def _eye_distance_and_fov(obs, info):
    pose = cam2world_cv(obs["view_matrix"])
    distance = np.linalg.norm(pose[:3, 3] - info["aim_point"])
    fy = intrinsic_cv(obs["projection_matrix"], 128, 128)[1, 1]
    return distance, np.degrees(2 * np.arctan(64 / fy)), pose


def test_default_env_is_exactly_as_before():
    env = gym.make("VRGrasp-v0")
    obs, info = env.reset(seed=0, options={"object": "mug_03", "elevation": 30})
    assert obs["view_matrix"].tolist() == RECORDED["view_matrix"]
    assert info["azimuth_deg"] == RECORDED["azimuth_deg"]
    assert info["yaw_deg"] == RECORDED["yaw_deg"]
    assert observation_key(obs).hex() == RECORDED["digest"]
    assert info["camera"] == CameraConfig() == env.unwrapped.episode_camera
    np.testing.assert_array_equal(info["aim_point"], info["placement_point"] + [0, 0, 0.09])
    _, info = env.reset(seed=11)
    assert (info["object"], info["azimuth_deg"], info["elevation_deg"]) == tuple(
        RECORDED_SEED_11.values()
    )
    assert env.unwrapped.camera_ranges is None
    env.close()


def test_ranges_draw_after_the_existing_draws():
    """The object, its yaw and placement for a seed are the same with and without ranges."""
    plain, ranged = gym.make("VRGrasp-v0"), gym.make("VRGrasp-v0", camera_ranges=CameraRanges())
    for seed in range(3):
        (_, a), (_, b) = plain.reset(seed=seed), ranged.reset(seed=seed)
        assert (a["object"], a["yaw_deg"]) == (b["object"], b["yaw_deg"])
        np.testing.assert_array_equal(a["placement_point"], b["placement_point"])
        assert a["camera"] != b["camera"]
    plain.close()
    ranged.close()


def test_same_seed_same_camera():
    ranges = CameraRanges(aim_offset=0.03)
    envs = [gym.make("VRGrasp-v0", camera_ranges=ranges) for _ in range(2)]
    for seed in (0, 5):
        (obs_a, info_a), (obs_b, info_b) = (e.reset(seed=seed) for e in envs)
        assert info_a["camera"] == info_b["camera"]
        assert (info_a["elevation_deg"], info_a["azimuth_deg"]) == (
            info_b["elevation_deg"],
            info_b["azimuth_deg"],
        )
        assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    _, again = envs[0].reset(seed=0)
    _, other = envs[0].reset(seed=1)
    assert again["camera"] == envs[1].reset(seed=0)[1]["camera"] != other["camera"]
    for e in envs:
        e.close()


def test_ranges_are_respected_and_the_matrices_describe_the_camera():
    ranges = CameraRanges(aim_offset=0.04)
    env = gym.make("VRGrasp-v0", camera_ranges=ranges)
    space = env.observation_space
    drawn = []
    for seed in range(20):
        obs, info = env.reset(seed=100 + seed)
        cam = info["camera"]
        assert space.contains(obs)
        assert ranges.distance[0] <= cam.distance <= ranges.distance[1]
        assert ranges.fov_deg[0] <= cam.fov_deg <= ranges.fov_deg[1]
        assert ranges.elevation_deg[0] <= info["elevation_deg"] <= ranges.elevation_deg[1]
        assert ranges.target_height[0] <= cam.target_height <= ranges.target_height[1]
        offset = info["aim_point"][:2] - info["placement_point"][:2]
        assert np.abs(offset).max() <= 0.04 and info["aim_point"][2] == cam.target_height
        assert (cam.width, cam.height, cam.near, cam.far) == (128, 128, 0.1, 2.5)
        distance, fov, pose = _eye_distance_and_fov(obs, info)
        assert distance == pytest.approx(cam.distance, abs=1e-5)
        assert fov == pytest.approx(cam.fov_deg, abs=1e-3)
        elevation = np.degrees(np.arcsin((pose[2, 3] - info["aim_point"][2]) / distance))
        assert elevation == pytest.approx(info["elevation_deg"], abs=1e-3)
        drawn.append((cam.distance, cam.fov_deg, info["elevation_deg"]))
    env.close()
    drawn = np.array(drawn)
    assert np.all(drawn.max(0) - drawn.min(0) > [0.3, 25.0, 30.0])  # spread over the ranges


def test_camera_option_sets_one_camera():
    env = gym.make("VRGrasp-v0", camera_ranges=CameraRanges())
    chosen = CameraConfig(fov_deg=60.0, distance=0.7, target_height=0.1)
    obs, info = env.reset(seed=0, options={"camera": chosen, "elevation": 40, "azimuth": 10})
    assert info["camera"] == chosen and env.unwrapped.episode_camera == chosen
    distance, fov, _ = _eye_distance_and_fov(obs, info)
    assert distance == pytest.approx(0.7, abs=1e-5) and fov == pytest.approx(60.0, abs=1e-3)
    assert (info["elevation_deg"], info["azimuth_deg"]) == (40, 10)
    with pytest.raises(ValueError, match="fov_deg 85.0 is outside"):
        env.reset(options={"camera": CameraConfig(fov_deg=85.0)})
    with pytest.raises(ValueError, match="keep the env's width"):
        env.reset(options={"camera": CameraConfig(width=64)})
    with pytest.raises(ValueError, match="must be a CameraConfig"):
        env.reset(options={"camera": {"fov_deg": 60}})
    env.close()
    plain = gym.make("VRGrasp-v0")
    obs, info = plain.reset(seed=0, options={"camera": CameraConfig()})
    assert plain.observation_space.contains(obs)
    with pytest.raises(ValueError, match="without camera_ranges"):
        plain.reset(options={"camera": CameraConfig(fov_deg=60.0)})
    plain.close()


def test_observation_space_covers_the_ranges():
    ranges = CameraRanges(fov_deg=(30.0, 80.0))
    env = VRGraspEnv(camera_ranges=ranges)
    box = env.observation_space["projection_matrix"]
    for fov in (30.0, 55.0, 80.0):
        assert box.contains(perspective_projection_matrix(fov, 1.0, 0.1, 2.5))
    assert not box.contains(perspective_projection_matrix(25.0, 1.0, 0.1, 2.5))
    assert env.observation_space["rgb"].shape == (128, 128, 3)
    assert (
        VRGraspEnv().observation_space["projection_matrix"]
        == gym.make("VRGrasp-v0").observation_space["projection_matrix"]
    )
    env.close()


def test_check_env_passes_with_ranges():
    from gymnasium.utils.env_checker import check_env

    env = VRGraspEnv(camera_ranges=CameraRanges(aim_offset=0.05))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    env.close()
    bad = [str(w.message) for w in caught if not any(a in str(w.message) for a in ALLOWED_WARNINGS)]
    assert not bad, bad


def test_pickle_round_trip_keeps_the_ranges():
    env = VRGraspEnv(camera_ranges=CameraRanges(distance=(0.4, 0.6)))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.camera_ranges == env.camera_ranges
    (_, a), (_, b) = env.reset(seed=3), clone.reset(seed=3)
    assert a["camera"] == b["camera"]
    env.close()
    clone.close()


def test_camera_ranges_validate_and_round_trip():
    ranges = CameraRanges(distance=[0.4, 0.8], aim_offset=0.02)
    assert ranges.distance == (0.4, 0.8)
    assert CameraRanges.from_dict(ranges.to_dict()) == ranges
    for bad, message in [
        ({"distance": (0.8, 0.4)}, "low <= high"),
        ({"fov_deg": (0.0, 60.0)}, "fov_deg must lie in"),
        ({"elevation_deg": (10.0, 90.0)}, "elevation_deg must lie in"),
        ({"target_height": (np.nan, 0.1)}, "finite"),
        ({"distance": 0.5}, "pair"),
        ({"aim_offset": -0.01}, "aim_offset"),
    ]:
        with pytest.raises(ValueError, match=message):
            CameraRanges(**bad)
    with pytest.raises(ValueError, match="unknown CameraRanges key"):
        CameraRanges.from_dict({"roll_deg": (0, 1)})
    with pytest.raises(ValueError, match="within the camera's"):
        VRGraspEnv(camera_ranges=CameraRanges(distance=(0.05, 0.5)))
    with pytest.raises(TypeError, match="CameraRanges"):
        VRGraspEnv(camera_ranges={"distance": (0.3, 1.0)})


def test_draw_order_is_documented():
    """CameraRanges.draw takes seven uniforms in order; a fixed range still takes its draw."""
    base = CameraConfig()
    rng, ref = np.random.default_rng(4), np.random.default_rng(4)
    camera, elevation, azimuth, offset = CameraRanges(fov_deg=(50.0, 50.0)).draw(rng, base)
    expected = [ref.uniform(0.3, 1.0), ref.uniform(50.0, 50.0), ref.uniform(10.0, 80.0)]
    expected += [ref.uniform(0.0, 360.0), ref.uniform(0.05, 0.15)]
    assert [camera.distance, camera.fov_deg, elevation, azimuth, camera.target_height] == expected
    np.testing.assert_array_equal(offset, ref.uniform(-0.0, 0.0, size=2))
    assert rng.random() == ref.random()
