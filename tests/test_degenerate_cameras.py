"""Degenerate cameras (issue 14 goals) give a ValueError that says what was expected, everywhere.

Three cases, each through every reader of an observation: the real-camera frame
(`grasp_env.rgbd.observation_from_rgbd`), the critic (`GraspCritic.score`, `predict_shape`,
`critic.views`), CEM over the critic, and the heuristics (antipodal, random):

- the object out of view (a camera turned away renders an empty mask);
- depth all background (nothing in front of the far plane);
- a singular ``K`` (a zero focal length in the projection matrix).
"""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from agents import planners
from agents.heuristics import AntipodalPlanner, AntipodalScorer, RandomPlanner
from critic.api import load
from critic.views import content_placement, to_critic_camera
from grasp_env.camera import CameraConfig, CameraRanges
from grasp_env.observation import require_object
from grasp_env.rgbd import observation_from_rgbd, to_opencv

OUT_OF_VIEW = "mask shows no object: it is empty, so the object is out of view"
NO_DEPTH = "shows no object: its depth has no reading"
SINGULAR = "zero focal length .* intrinsics K are singular"
POSES = np.array([[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def views():
    """A good observation, a camera turned away from the object, and one aimed 30 cm off it."""
    env = gym.make("VRGrasp-v0")
    good, _ = env.reset(seed=3, options={"object": "mug_01", "elevation": 30})
    env.close()
    turned = gym.make("VRGrasp-v0", camera_ranges=CameraRanges(aim_offset=0.6))
    away, _ = turned.reset(seed=0, options={"object": "mug_01"})
    turned.close()
    wide = CameraRanges(
        distance=(0.5, 0.5), fov_deg=(80.0, 80.0), elevation_deg=(45.0, 45.0), aim_offset=0.3
    )
    aside_env = gym.make("VRGrasp-v0", camera_ranges=wide)
    aside, _ = aside_env.reset(seed=0, options={"object": "mug_01"})
    aside_env.close()
    return good, away, aside


def _degenerate(good, away):
    background = dict(good, depth=np.full_like(good["depth"], 2.5))
    cases = [(away, OUT_OF_VIEW), (dict(good, mask=np.zeros_like(good["mask"])), OUT_OF_VIEW)]
    cases.append((background, NO_DEPTH))
    for index in (0, 5):  # fx, fy
        projection = good["projection_matrix"].copy()
        projection[index] = 0.0
        cases.append((dict(good, projection_matrix=projection), SINGULAR))
    return cases


def test_the_cases_are_what_they_say(views):
    good, away, aside = views
    assert away["mask"].sum() == 0 and (away["depth"] < 2.4).mean() > 0.2  # table, no mug
    assert aside["mask"].sum() > 100  # the mug is in the frame ...
    assert to_critic_camera(aside, CameraConfig(), "view")["mask"].sum() == 0  # ... not the aim's
    require_object(good)  # a good observation passes


def test_observation_from_rgbd(views):
    good, away, _ = views
    rgb, depth, K, pose = to_opencv(good)
    _, away_depth, _, away_pose = to_opencv(away)
    with pytest.raises(ValueError, match="no object above the table plane: .* is the object in"):
        observation_from_rgbd(rgb, away_depth, K, away_pose)
    with pytest.raises(ValueError, match="mask is empty: the object is out of view"):
        observation_from_rgbd(rgb, depth, K, pose, mask=np.zeros(depth.shape, np.uint8))
    with pytest.raises(ValueError, match="depth has no valid reading"):
        observation_from_rgbd(rgb, np.zeros_like(depth), K, pose)
    singular = K.copy()
    singular[1, 1] = 0.0
    with pytest.raises(ValueError, match="K is singular"):
        observation_from_rgbd(rgb, depth, singular, pose)


@pytest.fixture(scope="module")
def critic():
    return load("geometry-aware")


@pytest.mark.parametrize("aim", ["view", "content", "auto"])
def test_the_critic(views, critic, aim):
    good, away, _ = views
    critic.aim = aim
    for observation, message in _degenerate(good, away):
        with pytest.raises(ValueError, match=message):
            critic.score(observation, POSES)
        with pytest.raises(ValueError, match=message):
            critic.predict_shape(observation)
        with pytest.raises(ValueError, match=message):
            content_placement(observation)
    critic.aim = "auto"
    assert critic.score(good, POSES).shape == (1,)  # and a good one still scores


def test_the_critic_says_when_its_aim_misses_the_object(views, critic):
    _, _, aside = views
    critic.aim = "view"
    with pytest.raises(ValueError, match="outside the critic's view: .* critic.aim = 'content'"):
        critic.score(aside, POSES)
    for aim in ("content", "auto"):  # "auto", the default, falls back to the visible points
        critic.aim = aim
        assert critic.score(aside, POSES).shape == (1,)


def test_planners_and_heuristics(views):
    good, away, _ = views
    users = {
        "cem": planners.build("cem-geometry-aware", seed=0).plan,
        "antipodal": AntipodalPlanner(samples=50).plan,
        "antipodal score": lambda obs: AntipodalScorer().score(obs, POSES),
        "random": RandomPlanner().plan,
    }
    for name, use in users.items():
        for observation, message in _degenerate(good, away):
            with pytest.raises(ValueError, match=message):
                use(observation)
        assert np.isfinite(use(good)).all(), name
