"""The content aim when the camera looks 5-8 cm away from the object (issue 14, section 1).

Each case renders one scene twice with the same seed (the same object, yaw and placement): once
through the default camera, aimed 9 cm above the placement point, and once through a camera at
the same distance, elevation and azimuth whose aim is moved 5-8 cm sideways
(`CameraRanges.aim_offset`), so the object sits off the image centre. With ``aim="content"``:
the placement point found, the critic's scores of the same poses, and a planned grasp barely
change.
"""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from agents import planners
from agents.geometry import ObjectCloud
from agents.sampling import ProposalConfig, sample_proposals
from critic.api import load
from critic.views import content_placement
from grasp_env.camera import CameraRanges

# (seed, object): seeds whose drawn aim offset is 5-8 cm long (asserted below).
CASES = (
    (2, "bottle_06"),
    (4, "bowl_03"),
    (8, "cup_02"),
    (9, "mug_01"),
    (10, "sugarbowl_01"),
    (4, "teapot_00"),
    (2, "plate_02"),
)
OPEN = ("bowl_03", "cup_02", "plate_02")  # their far rim is in view
MOVED = CameraRanges(
    distance=(0.5, 0.5),
    fov_deg=(45.0, 45.0),
    elevation_deg=(30.0, 30.0),
    target_height=(0.09, 0.09),
    aim_offset=0.08,
)


@pytest.fixture(scope="module")
def scenes():
    """Per case: (centred observation, moved observation, moved info, seed, reset options)."""
    centred_env = gym.make("VRGrasp-v0")
    moved_env = gym.make("VRGrasp-v0", camera_ranges=MOVED)
    out = {}
    for seed, name in CASES:
        obs, info = centred_env.reset(seed=seed, options={"object": name, "elevation": 30})
        options = {"object": name, "elevation": 30, "azimuth": info["azimuth_deg"]}
        moved, moved_info = moved_env.reset(seed=seed, options=options)
        np.testing.assert_array_equal(moved_info["placement_point"], info["placement_point"])
        out[name] = (obs, moved, moved_info, seed, options)
    yield out, moved_env
    centred_env.close()
    moved_env.close()


def test_the_camera_aims_away_and_the_object_is_off_centre(scenes):
    out, _ = scenes
    for name, (obs, moved, info, _, _) in out.items():
        offset = np.linalg.norm(info["aim_point"][:2] - info["placement_point"][:2])
        assert 0.05 <= offset <= 0.08, name
        centred = np.mean(np.nonzero(obs["mask"][..., 0]), axis=1)
        off = np.mean(np.nonzero(moved["mask"][..., 0]), axis=1)
        assert np.linalg.norm(off - centred) > 10, name  # pixels: the object moved in the image


def test_content_placement_finds_the_object(scenes):
    out, _ = scenes
    for name, (_, moved, info, _, _) in out.items():
        error = np.linalg.norm(content_placement(moved)[:2] - info["placement_point"][:2])
        # Measured 0.3-2.8 mm for open objects; the others show only their near half, which
        # pulls the visible box towards the camera: 3-19 mm (bottle_06, the mug's handle).
        assert error < (0.006 if name in OPEN else 0.025), (name, error)


def test_the_critic_scores_the_same_poses_alike(scenes):
    out, _ = scenes
    critic = load("geometry-aware")  # its figures were measured with it
    critic.aim = "content"
    for name, (obs, moved, *_) in out.items():
        poses = sample_proposals(
            ObjectCloud.from_observation(obs), 256, np.random.default_rng(0), ProposalConfig()
        )
        centred, off = critic.score(obs, poses), critic.score(moved, poses)
        # Measured (geometry-aware): correlation 0.952-0.998, mean |difference| <= 0.019.
        assert np.corrcoef(centred, off)[0, 1] > 0.9, name
        assert np.abs(centred - off).mean() < 0.05, name


def test_a_content_aimed_planner_grasps_the_moved_view(scenes):
    out, moved_env = scenes
    planner = planners.build("cem-geometry-aware-refined", seed=0)
    planner.scorer.aim = "content"
    successes = 0
    for name, (_, moved, _, seed, options) in out.items():
        moved_env.reset(seed=seed, options=options)  # the scene of `moved`, for the trial
        planner.reseed(0)
        pose = planner.plan(moved)
        cloud = ObjectCloud.from_observation(moved)
        nearest = np.linalg.norm(cloud.points - pose[:3], axis=1).min()
        assert nearest < 0.03, (name, nearest)  # between the jaws: within 3 cm of the object
        successes += bool(moved_env.unwrapped.grasp(pose[:3], pose[3:])["success"])
    # Measured 6 of 7 (the teapot collides), 7 of 7 from the centred camera.
    assert successes >= 5
