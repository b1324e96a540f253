"""The heuristics: seeded, scores in [0, 1], and the antipodal planner grasps simple objects."""

import numpy as np
import pytest

from agents import AntipodalPlanner, AntipodalScorer, CEMConfig, CEMPlanner, RandomPlanner
from agents.geometry import ObjectCloud


def test_normals_face_the_camera_and_are_unit(bottle_obs):
    cloud = ObjectCloud.from_observation(bottle_obs[0])
    n = cloud.normals[cloud.has_normal]
    assert cloud.has_normal.mean() > 0.6
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    towards_eye = np.einsum("ij,ij->i", n, -cloud.rays[cloud.has_normal])
    assert np.all(towards_eye >= 0.0)


def test_random_planner_is_seeded_and_near_the_object(bottle_obs):
    obs, _ = bottle_obs
    cloud = ObjectCloud.from_observation(obs)
    a, b = RandomPlanner(seed=1), RandomPlanner(seed=1)
    poses = np.array([a.plan(obs) for _ in range(5)])
    np.testing.assert_array_equal(poses, [b.plan(obs) for _ in range(5)])
    assert np.all(poses[:, :3] >= cloud.lower - 0.03) and np.all(poses[:, :3] <= cloud.upper + 0.03)
    scores = a.score(obs, poses)
    assert scores.shape == (5,) and np.all((scores >= 0) & (scores <= 1))


def test_antipodal_scores_are_probabilities_and_zero_below_the_table(bottle_obs):
    obs, placement = bottle_obs
    scorer = AntipodalScorer()
    poses = np.array([RandomPlanner(seed=s).plan(obs) for s in range(20)])
    scores = scorer.score(obs, poses)
    assert scores.shape == (20,) and np.all((scores >= 0.0) & (scores <= 1.0))
    sunk = poses.copy()
    sunk[:, 2] = -0.05
    np.testing.assert_array_equal(scorer.score(obs, sunk), 0.0)
    empty_air = poses.copy()
    empty_air[:, :3] = placement + [0.0, 0.0, 0.5]
    np.testing.assert_array_equal(scorer.score(obs, empty_air), 0.0)  # nothing between the jaws


def test_antipodal_beats_random_and_cem_uses_it(bottle_obs):
    obs, _ = bottle_obs
    scorer = AntipodalScorer()
    planner = AntipodalPlanner(seed=0)
    planner.plan(obs)
    random_scores = scorer.score(obs, [RandomPlanner(seed=s).plan(obs) for s in range(50)])
    assert planner.last_score > np.quantile(random_scores, 0.9)
    cem = CEMPlanner(scorer, CEMConfig(iterations=2), seed=0)
    cem.plan(obs)
    assert cem.last_history[-1].best_score >= cem.last_history[0].best_score
    assert cem.last_score > np.quantile(random_scores, 0.9)  # the robust pick's neighbourhood


@pytest.mark.parametrize(("name", "needed"), [("bottle_00", 3), ("bottle_06", 3), ("cup_00", 2)])
def test_antipodal_planner_grasps_simple_objects(env, name, needed):
    outcomes = []
    for seed in range(4):
        obs, _ = env.reset(seed=seed, options={"object": name})
        pose = AntipodalPlanner(seed=seed).plan(obs)
        _, reward, *_, info = env.step(env.unwrapped.pose_to_action(pose[:3], pose[3:]))
        outcomes.append(info["outcome"])
    assert sum(o == "success" for o in outcomes) >= needed, outcomes
