"""grasp_env.rgbd: frames in OpenCV conventions to and from VRGrasp-v0 observations.

The env's own frames check the conventions and the mask-free segmentation against ground truth;
a ray-cast synthetic scene (a table, discs standing on it) checks the failure cases and a table
that is not the world's z = 0.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import grasp_env
from grasp_env.camera import (
    CameraConfig,
    backproject_depth,
    cam2world_cv,
    look_at_view_matrix,
    perspective_projection_matrix,
    project_points,
)
from grasp_env.observation import check_observation
from grasp_env.rgbd import (
    TableSegmentation,
    fit_table_plane,
    observation_from_rgbd,
    segment_above_table,
    to_opencv,
)


@pytest.fixture(scope="module")
def env():
    env = gym.make("VRGrasp-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def frame(env):
    obs, _ = env.reset(seed=3, options={"object": "mug_01", "elevation": 30})
    return obs


def _iou(a, b):
    a, b = np.asarray(a).squeeze() > 0, np.asarray(b).squeeze() > 0
    return (a & b).sum() / (a | b).sum()


# ---------------------------------------------------------------------------------------------
# Conventions and round trips


@pytest.mark.parametrize(
    "camera, elevation",
    [
        (CameraConfig(), 15),
        (CameraConfig(), 60),
        (CameraConfig(width=160, height=120, fov_deg=60.0, distance=0.7), 45),
        (CameraConfig(width=96, height=96, fov_deg=35.0, distance=0.9), 30),
    ],
)
def test_round_trip_gives_back_the_env_observation(camera, elevation):
    env = gym.make("VRGrasp-v0", camera=camera)
    obs, _ = env.reset(seed=1, options={"object": "teapot_12", "elevation": elevation})
    env.close()
    rgb, depth_mm, K, cam_to_world = to_opencv(obs)
    assert depth_mm.dtype == np.uint16 and depth_mm.shape == (camera.height, camera.width)
    background = obs["depth"][..., 0] >= camera.far * (1 - 1e-4)
    assert np.all(depth_mm[background] == 0) and np.all(depth_mm[~background] > 0)  # 0: none
    rebuilt = observation_from_rgbd(rgb, depth_mm, K, cam_to_world, mask=obs["mask"])
    check_observation(rebuilt)
    assert {k: (v.shape, v.dtype) for k, v in rebuilt.items()} == {
        k: (v.shape, v.dtype) for k, v in obs.items()
    }
    for key in ("view_matrix", "projection_matrix"):
        np.testing.assert_allclose(rebuilt[key], obs[key], atol=1e-5, rtol=0)
    np.testing.assert_array_equal(rebuilt["rgb"], obs["rgb"])
    np.testing.assert_array_equal(rebuilt["mask"], obs["mask"])
    # No reading reads `far`, as the env's background does.
    np.testing.assert_array_equal(rebuilt["depth"][background], camera.far)
    mine = backproject_depth(rebuilt["depth"], rebuilt["view_matrix"], rebuilt["projection_matrix"])
    theirs = backproject_depth(obs["depth"], obs["view_matrix"], obs["projection_matrix"])
    assert mine.shape == theirs.shape
    assert np.abs(mine - theirs).max() < 1e-3  # millimetre rounding of the depth


def test_opencv_pixel_centres_are_integers(frame):
    """K from to_opencv follows OpenCV: pixel (i, j) is centred at (u, v) = (j, i)."""
    rgb, depth_mm, K, cam_to_world = to_opencv(frame)
    assert K[0, 2] == pytest.approx(63.5) and K[1, 2] == pytest.approx(63.5)  # (W - 1) / 2
    # OpenCV's pinhole formulas, written out, agree with the env's own back-projection.
    i, j = np.nonzero(frame["mask"][..., 0])
    z = frame["depth"][i, j, 0].astype(np.float64)
    cam = np.stack([(j - K[0, 2]) * z / K[0, 0], (i - K[1, 2]) * z / K[1, 1], z], axis=1)
    world = cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]
    expected = backproject_depth(
        frame["depth"], frame["view_matrix"], frame["projection_matrix"], frame["mask"]
    )
    assert np.abs(world - expected).max() < 1e-5
    # And the env's projection lands half a pixel further than OpenCV's, on both axes.
    uv_env, _ = project_points(world, frame["view_matrix"], frame["projection_matrix"], 128, 128)
    uvw = (world - cam_to_world[:3, 3]) @ cam_to_world[:3, :3] @ K.T
    np.testing.assert_allclose(uvw[:, :2] / uvw[:, 2:] + 0.5, uv_env, atol=1e-3)


def test_centred_opencv_intrinsics_give_the_symmetric_frustum():
    width, height, fov = 160, 120, 50.0
    f = height / (2 * np.tan(np.deg2rad(fov) / 2))
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
    view = look_at_view_matrix([0.4, 0.0, 0.4], [0.0, 0.0, 0.05])
    pose = cam2world_cv(view)
    depth = np.full((height, width), 0.6, dtype=np.float32)
    inner = np.pad(np.ones((height - 2, width - 2), np.uint8), 1)  # off the borders
    obs = observation_from_rgbd(np.zeros((height, width, 3), np.uint8), depth, K, pose, mask=inner)
    expected = perspective_projection_matrix(fov, width / height, 0.1, 2.5)
    np.testing.assert_allclose(obs["projection_matrix"], expected, atol=1e-6, rtol=0)
    np.testing.assert_allclose(obs["view_matrix"], view, atol=1e-6, rtol=0)
    # Shifting cx by one OpenCV pixel shifts the frustum by 2 / W in NDC.
    K[0, 2] += 1.0
    shifted = observation_from_rgbd(
        np.zeros((height, width, 3), np.uint8), depth, K, pose, mask=obs["mask"]
    )
    assert shifted["projection_matrix"][8] == pytest.approx(expected[8] - 2.0 / width, abs=1e-6)


def test_uint16_and_float_depth_agree(frame):
    rgb, depth_mm, K, cam_to_world = to_opencv(frame)
    as_uint16 = observation_from_rgbd(rgb, depth_mm, K, cam_to_world, mask=frame["mask"])
    metres = np.where(depth_mm == 0, np.nan, depth_mm * 0.001).astype(np.float32)
    as_float = observation_from_rgbd(rgb, metres, K, cam_to_world, mask=frame["mask"])
    # depth_scale is not applied to float depth: metres already.
    ignored = observation_from_rgbd(rgb, metres, K, cam_to_world, 0.5, mask=frame["mask"])
    for other in (as_float, ignored):
        for key in as_uint16:
            np.testing.assert_allclose(other[key], as_uint16[key], atol=1e-6, rtol=0)
    tenths = np.round(frame["depth"][..., 0] * 1e4).astype(np.uint16)  # 0.1 mm units
    tenths[depth_mm == 0] = 0
    fine = observation_from_rgbd(rgb, tenths, K, cam_to_world, depth_scale=1e-4)
    valid = depth_mm > 0
    assert np.abs(fine["depth"][valid, 0] - frame["depth"][valid, 0]).max() < 6e-5
    with pytest.raises(ValueError, match="float depth must be metres"):
        observation_from_rgbd(rgb, depth_mm.astype(np.float32), K, cam_to_world)


def test_readings_outside_near_far_are_no_reading(frame):
    rgb, depth_mm, K, cam_to_world = to_opencv(frame)
    depth = depth_mm.copy()
    depth[:5] = 60000  # 60 m: beyond far
    depth[-5:] = 50  # 5 cm: nearer than near
    obs = observation_from_rgbd(rgb, depth, K, cam_to_world, mask=frame["mask"])
    assert np.all(obs["depth"][:5] == 2.5) and np.all(obs["depth"][-5:] == 2.5)
    near_far = observation_from_rgbd(rgb, depth_mm, K, cam_to_world, near=0.2, far=1.5)
    assert near_far["depth"].max() == pytest.approx(1.5)


def test_critic_exports_the_same_function():
    import critic

    assert critic.observation_from_rgbd is observation_from_rgbd
    assert grasp_env.observation_from_rgbd is observation_from_rgbd
    assert "observation_from_rgbd" in critic.__all__


# ---------------------------------------------------------------------------------------------
# Mask-free segmentation on the env's frames


def test_segmentation_matches_the_true_mask_on_novel_objects(env):
    """21 novel objects x 4 elevations: measured IoU min 0.980, mean 0.998; plane within um."""
    ious, offsets, tilts = [], [], []
    for name in grasp_env.list_objects(split="test"):
        for elevation in (15, 30, 45, 60):
            obs, _ = env.reset(seed=0, options={"object": name, "elevation": elevation})
            rgb, depth_mm, K, cam_to_world = to_opencv(obs)
            rebuilt = observation_from_rgbd(rgb, depth_mm, K, cam_to_world)
            ious.append(_iou(rebuilt["mask"], obs["mask"]))
            points = backproject_depth(obs["depth"], obs["view_matrix"], obs["projection_matrix"])
            plane = fit_table_plane(points, cam_to_world[:3, 3])
            offsets.append(plane.offset)
            tilts.append(np.degrees(np.arccos(plane.normal[2])))
    assert len(ious) == 84
    assert min(ious) > 0.95 and np.mean(ious) > 0.99
    assert np.abs(offsets).max() < 1e-3 and max(tilts) < 0.1  # the table is z = 0


def test_segmentation_under_random_cameras():
    env = gym.make("VRGrasp-v0", camera_ranges=grasp_env.camera.CameraRanges())
    ious = []
    for seed in range(12):
        obs, _ = env.reset(seed=seed, options={"split": "test"})
        ious.append(_iou(observation_from_rgbd(*to_opencv(obs))["mask"], obs["mask"]))
    env.close()
    assert min(ious) > 0.9 and np.mean(ious) > 0.98


def test_planners_work_on_a_rebuilt_frame(env):
    import agents

    obs, _ = env.reset(seed=2, options={"object": "bowl_08", "elevation": 45})
    rebuilt = observation_from_rgbd(*to_opencv(obs))
    position, _ = env.unwrapped.object_pose()
    for planner in (agents.AntipodalPlanner(seed=0), agents.RandomPlanner(seed=0)):
        pose = planner.plan(rebuilt)
        assert pose.shape == (7,) and np.isclose(np.linalg.norm(pose[3:]), 1.0)
        assert np.linalg.norm(pose[:2] - position[:2]) < 0.12  # at the bowl (radius ~9 cm)
    a = agents.AntipodalScorer().score(obs, pose[None])
    b = agents.AntipodalScorer().score(rebuilt, pose[None])
    assert np.abs(a - b).max() < 0.1


# ---------------------------------------------------------------------------------------------
# A synthetic scene: a table with discs standing on it, in a table frame moved anywhere


def _scene(discs, size=(96, 128), table_pose=None, elevation=50.0):
    """Ray-cast a table (z = 0 of the table frame, 1 m square) and disc tops (cx, cy, r, h).

    Returns depth (H, W) float32 metres (NaN where nothing), K, cam_to_world (in the world
    where the table frame sits at `table_pose`), and the true mask.
    """
    height, width = size
    f = 0.9 * height
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
    eye_dir = np.array([np.cos(np.radians(elevation)), 0.0, np.sin(np.radians(elevation))])
    pose_table = cam2world_cv(look_at_view_matrix(0.6 * eye_dir + [0, 0, 0.05], [0, 0, 0.05]))
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / f, (v - K[1, 2]) / f, np.ones_like(u)], -1)
    dirs = rays @ pose_table[:3, :3].T  # world direction per unit of depth
    eye = pose_table[:3, 3]
    depth = np.full(u.shape, np.nan)
    mask = np.zeros(u.shape, bool)
    for k, (cx, cy, r, h) in enumerate([(0.0, 0.0, 0.5, 0.0), *discs]):
        z = (h - eye[2]) / dirs[..., 2]
        hit = eye + z[..., None] * dirs
        inside = (
            np.hypot(hit[..., 0] - cx, hit[..., 1] - cy) <= r
            if k
            else (np.abs(hit[..., :2]).max(-1) <= r)
        )
        nearer = inside & (z > 0) & ~(depth <= z)
        depth[nearer] = z[nearer]
        mask[nearer] = k > 0
    table_pose = np.eye(4) if table_pose is None else table_pose
    return depth.astype(np.float32), K, table_pose @ pose_table, mask


def _rgb(depth):
    return np.zeros((*depth.shape, 3), np.uint8)


def test_tilted_table_anywhere_in_the_world():
    tilt = np.eye(4)
    tilt[:3, :3] = Rotation.from_euler("xyz", [25.0, -40.0, 70.0], degrees=True).as_matrix()
    tilt[:3, 3] = [0.3, -1.2, 0.8]
    depth, K, pose, truth = _scene([(0.02, 0.01, 0.05, 0.08)], table_pose=tilt)
    obs = observation_from_rgbd(_rgb(depth), depth, K, pose)
    assert _iou(obs["mask"], truth) == 1.0
    i, j = np.nonzero(np.isfinite(depth))
    cam = np.stack([(j - K[0, 2]) / K[0, 0], (i - K[1, 2]) / K[1, 1], np.ones(len(i))], 1)
    points = (cam * depth[i, j, None]) @ pose[:3, :3].T + pose[:3, 3]
    plane = fit_table_plane(points, pose[:3, 3])
    np.testing.assert_allclose(plane.normal, tilt[:3, 2], atol=1e-6)  # the table frame's +z
    assert plane.offset == pytest.approx(-tilt[:3, 2] @ tilt[:3, 3], abs=1e-6)
    assert plane.rms < 1e-5 and plane.inlier_fraction > 0.5


def test_specks_are_ignored_and_noise_tolerated():
    big, speck = (0.0, 0.0, 0.06, 0.1), (0.15, 0.1, 0.008, 0.03)
    depth, K, pose, both = _scene([big, speck])
    truth = _scene([big])[3]
    assert 0 < both.sum() - truth.sum() < 13  # the speck: under 0.1 % of 96 x 128 pixels
    rng = np.random.default_rng(0)
    noisy = depth + rng.normal(0.0, 0.001, depth.shape).astype(np.float32)  # 1 mm
    obs = observation_from_rgbd(_rgb(depth), noisy, K, pose)
    assert _iou(obs["mask"], truth) > 0.97


def test_no_object_and_several_objects_raise():
    depth, K, pose, _ = _scene([])
    with pytest.raises(ValueError, match="no object above the table plane"):
        observation_from_rgbd(_rgb(depth), depth, K, pose)
    depth, K, pose, _ = _scene([(-0.1, 0.0, 0.04, 0.1), (0.1, 0.05, 0.04, 0.06)])
    with pytest.raises(ValueError, match=r"found 2 objects above the table .*pass mask="):
        observation_from_rgbd(_rgb(depth), depth, K, pose)
    _, _, _, truth = _scene([(-0.1, 0.0, 0.04, 0.1), (0.1, 0.05, 0.04, 0.06)])
    left = truth.copy()
    left[:, depth.shape[1] // 2 :] = False
    obs = observation_from_rgbd(_rgb(depth), depth, K, pose, mask=left)  # a mask resolves it
    assert _iou(obs["mask"], left) == 1.0


def test_no_table_plane_raises():
    depth, K, pose, _ = _scene([])
    rng = np.random.default_rng(1)
    clutter = rng.uniform(0.3, 1.5, depth.shape).astype(np.float32)
    with pytest.raises(ValueError, match="no table plane could be fitted"):
        observation_from_rgbd(_rgb(depth), clutter, K, pose)
    few = np.full(depth.shape, np.nan, np.float32)
    few[0, :5] = 0.5
    with pytest.raises(ValueError, match="no table plane could be fitted"):
        observation_from_rgbd(_rgb(depth), few, K, pose)


def test_segment_above_table_returns_the_plane():
    depth, K, pose, truth = _scene([(0.0, 0.0, 0.05, 0.07)])
    valid = np.isfinite(depth)
    v, u = np.mgrid[0 : depth.shape[0], 0 : depth.shape[1]]
    cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(u.shape)], -1)
    points = (cam * np.nan_to_num(depth)[..., None]) @ pose[:3, :3].T + pose[:3, 3]
    mask, plane = segment_above_table(points, valid, pose[:3, 3])
    assert _iou(mask, truth) == 1.0 and plane.normal[2] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="no object above the table plane"):
        segment_above_table(points, valid, pose[:3, 3], TableSegmentation(min_height=0.08))


# ---------------------------------------------------------------------------------------------
# Degenerate inputs


@pytest.fixture(scope="module")
def driver_frame(frame):
    return to_opencv(frame)


@pytest.mark.parametrize(
    "K, message",
    [
        (np.zeros((3, 3)), "singular"),
        ([[100, 0, 63.5], [0, 0, 63.5], [0, 0, 1]], "singular"),
        ([[100, 0, 63.5], [5, 100, 63.5], [0, 0, 1]], "upper triangular"),
        ([[100, 0, 63.5], [0, 100, 63.5], [0, 0, 2]], "last row"),
        ([[-100, 0, 63.5], [0, 100, 63.5], [0, 0, 1]], "focal lengths must be > 0"),
        ([[100, 0, np.nan], [0, 100, 63.5], [0, 0, 1]], "finite"),
        ([[100, 0, 320], [0, 100, 240], [0, 0, 1]], "another resolution"),
        (np.eye(4), r"shape \(3, 3\)"),
    ],
)
def test_bad_intrinsics_raise(driver_frame, K, message):
    rgb, depth, _, pose = driver_frame
    with pytest.raises(ValueError, match=message):
        observation_from_rgbd(rgb, depth, np.asarray(K, dtype=float), pose)


def _bad_poses(pose):
    scaled, sheared, mirrored, row, nan = (pose.copy() for _ in range(5))
    scaled[:3, :3] *= 1.001
    sheared[0, 1] += 0.01
    mirrored[:3, 0] *= -1.0
    row[3] = [0, 0, 0.1, 1]
    nan[0, 3] = np.nan
    return [(scaled, "rigid"), (sheared, "rigid"), (mirrored, "determinant"), (row, "last row")] + [
        (nan, "finite"),
        (pose[:3], r"shape \(4, 4\)"),
    ]


def test_bad_cam_to_world_raises(driver_frame):
    rgb, depth, K, pose = driver_frame
    for bad, message in _bad_poses(pose):
        with pytest.raises(ValueError, match=message):
            observation_from_rgbd(rgb, depth, K, bad)
    nearly = pose.copy()
    nearly[:3, :3] *= 1 + 1e-6  # stored with 6 decimals: accepted and made rigid
    obs = observation_from_rgbd(rgb, depth, K, nearly)
    rotation = cam2world_cv(obs["view_matrix"])[:3, :3]
    assert np.abs(rotation.T @ rotation - np.eye(3)).max() < 1e-6


def test_no_valid_depth_raises(driver_frame):
    rgb, depth, K, pose = driver_frame
    for empty in (
        np.zeros_like(depth),
        np.full(depth.shape, np.nan, np.float32),
        np.full(depth.shape, 3000, np.uint16),  # all beyond far
    ):
        with pytest.raises(ValueError, match="depth has no valid reading"):
            observation_from_rgbd(rgb, empty, K, pose)
    with pytest.raises(ValueError, match="depth_scale"):
        observation_from_rgbd(rgb, depth, K, pose, depth_scale=0.0)
    with pytest.raises(ValueError, match=">= 0"):
        observation_from_rgbd(rgb, -depth.astype(np.float32) * 0.001, K, pose)


def test_sizes_and_dtypes_must_match(driver_frame, frame):
    rgb, depth, K, pose = driver_frame
    with pytest.raises(ValueError, match="share one"):
        observation_from_rgbd(rgb[:100], depth, K, pose)
    with pytest.raises(ValueError, match="share one"):
        observation_from_rgbd(rgb, depth, K, pose, mask=frame["mask"][:, :100])
    with pytest.raises(ValueError, match="uint8"):
        observation_from_rgbd(rgb.astype(np.float32), depth, K, pose)
    with pytest.raises(ValueError, match="depth must"):
        observation_from_rgbd(rgb, depth[None], K, pose)
    with pytest.raises(ValueError, match="near < far"):
        observation_from_rgbd(rgb, depth, K, pose, near=1.0, far=0.5)


def test_object_out_of_view_raises(driver_frame, frame):
    rgb, depth, K, pose = driver_frame
    with pytest.raises(ValueError, match="mask is empty"):
        observation_from_rgbd(rgb, depth, K, pose, mask=np.zeros_like(frame["mask"]))
    with pytest.raises(ValueError, match="touches all four image borders"):
        observation_from_rgbd(rgb, depth, K, pose, mask=np.ones_like(frame["mask"]))
    no_depth = depth.copy()
    no_depth[frame["mask"][..., 0] > 0] = 0
    with pytest.raises(ValueError, match="no pixel under the mask has a depth"):
        observation_from_rgbd(rgb, no_depth, K, pose, mask=frame["mask"])
    # A camera turned away from the object sees only the table.
    tabletop = np.where(frame["mask"][..., 0] > 0, 0, depth).astype(np.uint16)
    with pytest.raises(ValueError, match="no object above the table plane"):
        observation_from_rgbd(rgb, tabletop, K, pose)
