"""agents.clutter_cem: CEM over a whole clutter scene, its proposals, elites and stop."""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  registers the envs
from agents.cem import CEMConfig, reconfigured
from agents.clutter import (
    NO_GRASP,
    object_observation,
    round_set,
    run_rounds,
    visible_objects,
)
from agents.clutter_cem import ELITE_RADIUS, SceneCEMPlanner
from agents.geometry import ObjectCloud
from agents.heuristics import AntipodalScorer
from agents.scoring import NoGraspFound
from grasp_env.dataset.presets import load_preset
from grasp_env.observation import ObjectNotInView

SMALL = CEMConfig(initial_samples=90, samples_per_iteration=40, iterations=2, robust_candidates=4)
"""A cheap search: the tests ask what the planner does, not how well."""


@pytest.fixture(scope="module")
def scene():
    objects = list(load_preset("clutter-small").objects)
    env = gym.make("VRGraspClutter-v0", split=objects, num_objects=3)
    obs, info = env.reset(seed=3, options={"scene": "packed"})
    yield env, obs, info
    env.close()


class _Constant:
    """A scorer that rates every pose alike."""

    def __init__(self, value):
        self.value = value

    def score(self, observation, poses):
        return np.full(len(poses), self.value)


def test_proposals_come_from_every_visible_object(scene):
    _, obs, _ = scene
    planner = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=0)
    planner.plan(obs)
    first = planner.last_history[0].samples
    assert len(first) == SMALL.initial_samples
    ids = visible_objects(obs)
    assert len(ids) >= 2
    share = SMALL.initial_samples // len(ids)
    margin = SMALL.proposals.object_margin + 1e-9
    for k, sid in enumerate(ids):  # each object's share, in the order of its id
        cloud = ObjectCloud.from_observation(object_observation(obs, sid))
        part = first[k * share : (k + 1) * share, :3]
        assert np.all(part >= cloud.lower - margin) and np.all(part <= cloud.upper + margin)


def test_elites_lie_near_the_best_pose(scene):
    _, obs, _ = scene
    planner = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=0)
    planner.plan(obs)
    for it in planner.last_history:
        elites = it.samples[it.elite_indices, :3]
        assert np.all(np.linalg.norm(elites - elites[0], axis=1) <= ELITE_RADIUS + 1e-12)
    anywhere = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=0, elite_radius=None)
    anywhere.plan(obs)
    it = anywhere.last_history[0]
    assert len(it.elite_indices) == SMALL.elite_count(SMALL.initial_samples)


def test_the_plan_is_seeded_and_reconfigured_planners_keep_their_kind(scene):
    _, obs, _ = scene
    a = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=4).plan(obs)
    b = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=4).plan(obs)
    assert np.array_equal(a, b)
    planner = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=4, stop_below=0.3)
    changed = reconfigured(planner, {"iterations": 1}, seed=4)
    assert isinstance(changed, SceneCEMPlanner) and changed.stop_below == 0.3
    assert changed.config.iterations == 1


def test_the_stop_rule(scene):
    _, obs, _ = scene
    pose = SceneCEMPlanner(_Constant(0.3), SMALL, stop_below=0.2).plan(obs)
    assert pose.shape == (7,)
    planner = SceneCEMPlanner(_Constant(0.3), SMALL, stop_below=0.5)
    with pytest.raises(NoGraspFound, match="under 0.5"):
        planner.plan(obs)
    assert planner.last_score == pytest.approx(0.3)
    with pytest.raises(ObjectNotInView):
        planner.plan({**obs, "segmentation": np.zeros_like(obs["segmentation"])})
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        SceneCEMPlanner(_Constant(0.3), stop_below=1.5)
    with pytest.raises(ValueError, match="elite_radius"):
        SceneCEMPlanner(_Constant(0.3), elite_radius=0.0)


def test_a_single_object_observation_is_one_object():
    env = gym.make("VRGrasp-v0")
    obs, _ = env.reset(seed=0, options={"object": "mug_00"})
    env.close()
    planner = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=0)
    pose = planner.plan(obs)
    cloud = ObjectCloud.from_observation(obs)
    assert np.all(pose[:3] >= cloud.lower - SMALL.proposals.object_margin - 1e-9)
    assert np.all(pose[:3] <= cloud.upper + SMALL.proposals.object_margin + 1e-9)


def test_cem_clears_clutter_small_rounds_and_a_stopped_round_is_the_prefix():
    """On clutter-small's objects, CEM over the scene clears objects; and a planner that stops
    below a threshold plays exactly the stop-free round's prefix (`stopped_below`)."""
    objects = list(load_preset("clutter-small").objects)
    env = gym.make("VRGraspClutter-v0")
    rounds = round_set(["packed", "pile"], objects, rounds=1, num_objects=3, seed=2)
    free = run_rounds(env, SceneCEMPlanner(AntipodalScorer(), SMALL, seed=0), rounds, False)
    assert sum(r.cleared for r in free) >= 2
    scores = [s for r in free for s in r.scores]
    assert len(scores) == sum(r.attempts for r in free) and all(0 <= s <= 1 for s in scores)
    threshold = float(np.median(scores))
    stopping = SceneCEMPlanner(AntipodalScorer(), SMALL, seed=0, stop_below=threshold)
    stopped = run_rounds(env, stopping, rounds, False)
    env.close()
    for played, free_round in zip(stopped, free, strict=True):
        expected = free_round.stopped_below(threshold)
        assert played.record == expected.record and played.cleared == expected.cleared
        assert played.ended == expected.ended and played.scores == expected.scores
    assert any(r.ended == NO_GRASP for r in stopped)
