"""The shipped critic on depth from a noisy sensor (grasp_env.depth_noise): scored, barely moved.

The same poses are scored on a clean observation and on the same observation with the default
(RealSense-like) noise; the critic was trained on clean depth only, so this measures how much
such noise alone moves its scores, not a trained-in robustness.
"""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from agents.geometry import ObjectCloud
from agents.sampling import ProposalConfig, sample_proposals
from critic.api import load
from grasp_env.depth_noise import DepthNoise, noisy_observation

OBJECTS = ("mug_01", "bottle_06", "bowl_03", "cup_02", "teapot_00")


@pytest.fixture(scope="module")
def scored():
    """Per object: (clean, noisy) scores of 256 proposals, for the content and the view aim."""
    env = gym.make("VRGrasp-v0")
    shipped = load("geometry-aware")  # the figures below were measured with it
    out = {}
    for name in OBJECTS:
        obs, _ = env.reset(seed=3, options={"object": name, "elevation": 30})
        poses = sample_proposals(
            ObjectCloud.from_observation(obs), 256, np.random.default_rng(0), ProposalConfig()
        )
        noisy = noisy_observation(obs, DepthNoise(), np.random.default_rng(1))
        for aim in ("view", "content"):
            shipped.aim = aim
            out[name, aim] = (shipped.score(obs, poses), shipped.score(noisy, poses))
    env.close()
    return out


def test_the_critic_scores_noisy_observations(scored):
    for clean, noisy in scored.values():
        assert noisy.shape == clean.shape and np.isfinite(noisy).all()
        assert ((noisy >= 0.0) & (noisy <= 1.0)).all()
        assert not np.array_equal(noisy, clean)  # the noise reaches the networks


def test_noise_moves_the_scores_only_moderately(scored):
    # Measured with critic.load("geometry-aware"), per object and aim: mean |difference|
    # 0.003-0.049, correlation 0.885-0.995, 18-20 of the clean top 20 in the noisy top 40.
    for (name, aim), (clean, noisy) in scored.items():
        correlation = np.corrcoef(clean, noisy)[0, 1]
        assert np.abs(clean - noisy).mean() < 0.08, (name, aim)
        assert correlation > 0.8, (name, aim, correlation)
        best = set(np.argsort(-clean)[:20])  # the critic's top picks mostly stay on top
        assert len(best & set(np.argsort(-noisy)[:40])) >= 15, (name, aim)
