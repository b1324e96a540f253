"""Antipodal proposals in CEM's first round, and the product of two scorers."""

import numpy as np
import pytest

from agents import AntipodalScorer, CEMConfig, CEMPlanner, PoseBumpScorer
from agents.scoring import ProductScorer


def _bump(placement):
    return PoseBumpScorer(np.concatenate([placement + [0.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0]]))


def test_the_antipodal_share_is_the_heuristics_best_picks(bottle_obs):
    obs, placement = bottle_obs
    config = CEMConfig(prior_fraction=0.5, antipodal_fraction=0.25, iterations=0)
    planner = CEMPlanner(_bump(placement), config, seed=0)
    planner.plan(obs)
    first = planner.last_history[0].samples
    assert len(first) == config.initial_samples
    n = round(config.initial_samples * config.antipodal_fraction)
    heuristic = AntipodalScorer()
    picked = heuristic.score(obs, first[-n:])
    geometric = heuristic.score(obs, first[: config.initial_samples // 4])
    assert picked.mean() > 10 * geometric.mean()  # ranked picks beat plain geometric draws
    assert picked.max() > 0.1
    again = CEMPlanner(_bump(placement), config, seed=0)
    again.plan(obs)
    np.testing.assert_array_equal(again.last_history[0].samples, first)  # seeded


def test_shares_are_checked():
    with pytest.raises(ValueError, match=r"antipodal_fraction must be in \[0, 1 - prior"):
        CEMConfig(prior_fraction=0.8, antipodal_fraction=0.3)
    with pytest.raises(ValueError, match="antipodal_pool"):
        CEMConfig(antipodal_pool=0)
    assert CEMConfig(prior_fraction=0.6, antipodal_fraction=0.4).antipodal_fraction == 0.4


def test_the_product_of_two_scorers(bottle_obs):
    obs, placement = bottle_obs
    a, b = _bump(placement), AntipodalScorer()
    poses = np.concatenate(
        [
            placement + np.random.default_rng(0).normal(0, 0.03, (50, 3)) + [0, 0, 0.08],
            np.tile([1.0, 0.0, 0.0, 0.0], (50, 1)),
        ],
        axis=1,
    )
    product = ProductScorer(a, b, weights=(1.0, 0.5)).score(obs, poses)
    expected = a.score(obs, poses) * np.sqrt(b.score(obs, poses))
    np.testing.assert_allclose(product, expected)
    assert ((product >= 0) & (product <= 1)).all()
    with pytest.raises(ValueError, match="weights"):
        ProductScorer(a, b, weights=(1.0, -1.0))
    with pytest.raises(TypeError, match="score"):
        ProductScorer(a, object())
    assert ProductScorer(a, b).check_env(None) == []  # neither knows a rig
