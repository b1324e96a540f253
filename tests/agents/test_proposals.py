"""Antipodal proposals in CEM's first round, and the product of two scorers."""

import numpy as np
import pytest

from agents import AntipodalScorer, CEMConfig, CEMPlanner, PoseBumpScorer
from agents.scoring import ProductScorer


def _bump(placement):
    return PoseBumpScorer(np.concatenate([placement + [0.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0]]))


def _poses_above(placement, n, seed):
    """(n, 7) poses a few cm around a point 8 cm above the placement, one orientation."""
    positions = placement + np.random.default_rng(seed).normal(0, 0.03, (n, 3)) + [0, 0, 0.08]
    return np.concatenate([positions, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))], axis=1)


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
    poses = _poses_above(placement, 50, seed=0)
    product = ProductScorer(a, b, weights=(1.0, 0.5)).score(obs, poses)
    expected = a.score(obs, poses) * np.sqrt(b.score(obs, poses))
    np.testing.assert_allclose(product, expected)
    assert ((product >= 0) & (product <= 1)).all()
    with pytest.raises(ValueError, match="weights"):
        ProductScorer(a, b, weights=(1.0, -1.0))
    with pytest.raises(TypeError, match="score"):
        ProductScorer(a, object())
    assert ProductScorer(a, b).check_env(None) == []  # neither knows a rig


class _Aimed(PoseBumpScorer):
    """A bump with an aim and a rig check, as a critic has."""

    aim = "auto"

    def check_env(self, env, strict=False):
        return [f"{self.aim} checked"]


def test_the_mean_of_scorers(bottle_obs):
    from agents.planners import build_scorer
    from agents.scoring import MeanScorer

    obs, placement = bottle_obs
    a, b = _bump(placement), AntipodalScorer()
    poses = _poses_above(placement, 40, seed=1)
    first, second = a.score(obs, poses), b.score(obs, poses)
    np.testing.assert_allclose(MeanScorer([a, b]).score(obs, poses), (first + second) / 2)
    weighted = MeanScorer([a, b], weights=(3.0, 1.0))
    np.testing.assert_allclose(weighted.weights, [0.75, 0.25])
    np.testing.assert_allclose(weighted.score(obs, poses), 0.75 * first + 0.25 * second)
    for bad in ((1.0,), (1.0, -1.0), (0.0, 0.0), (1.0, float("nan"))):
        with pytest.raises(ValueError, match="weights"):
            MeanScorer([a, b], weights=bad)
    with pytest.raises(ValueError, match="at least 2"):
        MeanScorer([a])
    with pytest.raises(TypeError, match=r"scorers\[1\]"):
        MeanScorer([a, object()])
    # the aim reaches every member that has one; the rig check asks each of them
    pose = np.concatenate([placement + [0, 0, 0.1], [1.0, 0.0, 0.0, 0.0]])
    aimed = MeanScorer([_Aimed(pose), _Aimed(pose), b])
    assert aimed.aim == "auto"
    aimed.aim = "view"
    assert [s.aim for s in aimed.scorers[:2]] == ["view", "view"] and aimed.aim == "view"
    assert aimed.check_env(None) == ["view checked", "view checked"]
    # by name: members joined by '+'
    built = build_scorer("antipodal+antipodal")
    assert isinstance(built, MeanScorer) and len(built.scorers) == 2
    np.testing.assert_allclose(built.score(obs, poses), second)
    for bad in ("antipodal+", "+antipodal", "antipodal+nonsense"):
        with pytest.raises(ValueError, match="ensemble|unknown scorer"):
            build_scorer(bad)
