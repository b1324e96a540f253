"""CEM: seeded, finds a toy scorer's optimum, keeps poses near the object, rejects bad scorers."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from agents import CEMConfig, CEMPlanner, PoseBumpScorer
from agents.geometry import ObjectCloud
from agents.sampling import feasible
from agents.scoring import check_scores, symmetric_angle


def _target(placement):
    rotation = Rotation.from_euler("ZYZ", [0.7, np.pi - 1.5, 0.3])  # a near-horizontal approach
    return np.concatenate([placement + [0.005, -0.004, 0.12], rotation.as_quat()])


def test_same_seed_same_plan_and_history(bottle_obs):
    obs, placement = bottle_obs
    scorer = PoseBumpScorer(_target(placement))
    a, b = CEMPlanner(scorer, seed=3), CEMPlanner(scorer, seed=3)
    np.testing.assert_array_equal(a.plan(obs), b.plan(obs))
    assert len(a.last_history) == a.config.iterations + 1
    for ra, rb in zip(a.last_history, b.last_history, strict=True):
        np.testing.assert_array_equal(ra.samples, rb.samples)
        np.testing.assert_array_equal(ra.scores, rb.scores)
    other = CEMPlanner(scorer, seed=4).plan(obs)
    assert not np.array_equal(other, a.last_result.pose)


def test_finds_the_optimum_of_a_gaussian_bump(bottle_obs):
    obs, placement = bottle_obs
    target = _target(placement)
    for seed in range(3):
        planner = CEMPlanner(PoseBumpScorer(target), CEMConfig(robust_candidates=0), seed=seed)
        pose = planner.plan(obs)
        assert np.linalg.norm(pose[:3] - target[:3]) < 0.01  # metres
        assert symmetric_angle(pose[None, 3:], Rotation.from_quat(target[3:]))[0] < 0.15  # rad
        assert planner.last_score > 0.85
        best = [it.best_score for it in planner.last_history]
        assert best == sorted(best)  # best so far never gets worse
        assert best[-1] > best[0]  # the refits improve on the proposals
        assert planner.last_result.scored == planner.config.total_samples == 1500


def test_history_holds_what_a_plot_needs(bottle_obs):
    obs, placement = bottle_obs
    planner = CEMPlanner(PoseBumpScorer(_target(placement)), CEMConfig(iterations=2), seed=0)
    planner.plan(obs)
    first, *rest = planner.last_history
    assert first.samples.shape == (600, 7) and first.scores.shape == (600,)
    assert first.elite_indices.shape == (60,)
    assert first.scores[first.elite_indices[0]] == first.scores.max()
    for it in rest:
        assert it.samples.shape == (300, 7)
        assert it.elite_mean.shape == (7,) and it.elite_cov.shape == (6, 6)
        assert np.all(np.linalg.eigvalsh(it.elite_cov) >= 0.003**2 * 0.999)  # the floor holds
    np.testing.assert_allclose(np.linalg.norm(first.samples[:, 3:], axis=1), 1.0)


def test_samples_stay_near_the_object_and_above_the_table(bottle_obs):
    obs, _ = bottle_obs
    cloud = ObjectCloud.from_observation(obs)
    # The optimum lies under the table and far away: the search is held in its box.
    far_below = np.array([0.5, 0.5, -0.2, 0.0, 0.0, 0.0, 1.0])
    planner = CEMPlanner(PoseBumpScorer(far_below, position_scale=0.5), seed=0)
    planner.plan(obs)
    for it in planner.last_history:
        assert it.samples[:, 2].min() >= 0.01 - 1e-12
        assert np.all(it.samples[:, :3] >= cloud.lower - 0.03 - 1e-12)
        assert np.all(it.samples[:, :3] <= cloud.upper + 0.03 + 1e-12)


class _Bad:
    def __init__(self, kind):
        self.kind = kind

    def score(self, observation, poses):
        n = len(poses)
        if self.kind == "nan":
            out = np.full(n, 0.5)
            out[3] = np.nan
            return out
        if self.kind == "shape":
            return np.full((n, 1), 0.5)
        return np.full(n, 1.5)


@pytest.mark.parametrize(
    ("kind", "message"),
    [("nan", "non-finite"), ("shape", r"shape \(\d+, 1\)"), ("range", r"outside \[0, 1\]")],
)
def test_a_bad_scorer_gets_a_clear_error(bottle_obs, kind, message):
    obs, _ = bottle_obs
    with pytest.raises(ValueError, match=rf"scorer _Bad\.score .*{message}"):
        CEMPlanner(_Bad(kind), seed=0).plan(obs)


def test_check_scores_accepts_probabilities():
    out = check_scores([0.0, 0.25, 1.0], 3, object())
    assert out.dtype == np.float64 and out.tolist() == [0.0, 0.25, 1.0]


def test_config_and_inputs_are_validated(bottle_obs):
    with pytest.raises(ValueError, match="elite_fraction"):
        CEMConfig(elite_fraction=0.0)
    with pytest.raises(ValueError, match="iterations"):
        CEMConfig(iterations=-1)
    with pytest.raises(ValueError, match="position_std_floor"):
        CEMConfig(position_std_floor=0.0)
    for bad in ((0.01,), (0.01, -0.1), [0.01, 0.2], (0.01, float("nan"))):
        with pytest.raises(ValueError, match=r"robust_spacing must be None or a \(metres"):
            CEMConfig(robust_spacing=bad)
    with pytest.raises(TypeError, match="score"):
        CEMPlanner(object())
    obs, placement = bottle_obs
    empty = {**obs, "mask": np.zeros_like(obs["mask"])}
    with pytest.raises(ValueError, match="mask shows no object"):
        CEMPlanner(PoseBumpScorer(_target(placement))).plan(empty)


def test_first_round_draws_its_share_from_the_grasp_prior(bottle_obs):
    from agents.prior import GraspPrior

    obs, placement = bottle_obs
    at_anchor = GraspPrior(
        offsets=np.zeros((1, 3), np.float32),
        rotations=np.array([[0.0, 0.0, 0.0, 1.0]], np.float32),
        places=np.full((1, 2), 0.5, np.float32),
    )
    config = CEMConfig(prior_fraction=0.25, iterations=0)
    planner = CEMPlanner(PoseBumpScorer(_target(placement)), config, prior=at_anchor)
    planner.plan(obs)
    samples = planner.last_history[0].samples
    cloud = ObjectCloud.from_observation(obs)
    gap = np.linalg.norm(samples[:, None, :3] - cloud.points[None], axis=2).min(axis=1)
    on_points = gap[450:] < 1e-9  # the prior's 150: on visible points (zero offset) ...
    clipped = np.isclose(samples[450:, 2], planner.config.proposals.min_height)
    assert np.all(on_points | clipped) and on_points.mean() > 0.8  # ... unless kept off the table
    assert np.median(gap[:450]) > 0.002  # the geometric 450: pushed behind the surface
    up = Rotation.from_quat(samples[450:, 3:]).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(up[:, 2], 1.0, atol=1e-9)  # the anchor frame's z is world up
    assert CEMPlanner(PoseBumpScorer(_target(placement))).prior is not None  # shipped default


def test_robust_pick_is_the_best_neighbourhood(bottle_obs):
    obs, placement = bottle_obs
    planner = CEMPlanner(PoseBumpScorer(_target(placement)), seed=0)
    planner.plan(obs)
    robust = planner.last_result.robust
    assert robust.candidates.shape == (16, 7) and robust.scores.shape == (16, 16)
    means = robust.scores.mean(axis=1)
    assert robust.chosen == int(np.argmax(means))
    np.testing.assert_array_equal(planner.last_result.pose, robust.candidates[robust.chosen])
    assert planner.last_score == pytest.approx(means[robust.chosen])
    np.testing.assert_array_equal(robust.values, means)
    assert planner.last_result.scored == planner.config.total_samples == 1500 + 16 * 16


def test_robust_pick_by_a_quantile_is_pessimistic(bottle_obs):
    obs, placement = bottle_obs
    config = CEMConfig(robust_quantile=0.25)
    planner = CEMPlanner(PoseBumpScorer(_target(placement)), config, seed=0)
    planner.plan(obs)
    robust = planner.last_result.robust
    quartile = np.quantile(robust.scores, 0.25, axis=1)
    np.testing.assert_array_equal(robust.values, quartile)
    assert robust.chosen == int(np.argmax(quartile))
    assert planner.last_score == pytest.approx(quartile[robust.chosen])
    by_mean = int(np.argmax(robust.scores.mean(axis=1)))
    assert quartile[robust.chosen] >= quartile[by_mean]  # its worst quarter beats the mean's
    for bad in (-0.1, 1.5, "low"):
        with pytest.raises(ValueError, match="robust_quantile"):
            CEMConfig(robust_quantile=bad)


def test_poses_from_below_score_zero(bottle_obs):
    from agents.sampling import approach_polar

    obs, placement = bottle_obs
    below = np.concatenate([placement + [0.0, 0.0, 0.05], [0.0, 0.0, 0.0, 1.0]])  # approach up
    assert approach_polar(below[None, 3:])[0] == pytest.approx(np.pi)
    planner = CEMPlanner(PoseBumpScorer(below), CEMConfig(robust_candidates=0), seed=0)
    planner.plan(obs)
    for it in planner.last_history:
        steep = approach_polar(it.samples[:, 3:]) > planner.config.proposals.max_polar
        assert np.all(it.scores[steep] == 0.0)


def test_spread_out_keeps_the_best_poses_that_are_apart():
    from agents.cem import spread_out
    from grasp_env.poses import FINGER_SWAP

    base = Rotation.from_euler("x", 2.5)
    turned = base * Rotation.from_euler("x", 0.5)
    poses = np.array(
        [
            [0.0, 0.0, 0.1, *base.as_quat()],  # the best
            [0.004, 0.0, 0.1, *(base * FINGER_SWAP).as_quat()],  # its finger-swapped twin, 4 mm off
            [0.0, 0.0, 0.1, *turned.as_quat()],  # same place, 0.5 rad turned: apart
            [0.03, 0.0, 0.1, *base.as_quat()],  # 3 cm off: apart
            [0.031, 0.0, 0.1, *base.as_quat()],  # 1 mm from the last: near it
        ]
    )
    order = np.arange(5)
    assert spread_out(poses, order, 3, 0.01, 0.25).tolist() == [0, 2, 3]
    # too few apart: the best of the dropped fill up, in ranked order
    assert spread_out(poses, order, 5, 0.01, 0.25).tolist() == [0, 2, 3, 1, 4]
    # zero spacing drops nothing: the ranked order itself
    assert spread_out(poses, order[::-1], 5, 0.0, 0.0).tolist() == [4, 3, 2, 1, 0]


def test_robust_spacing_spreads_the_candidates(bottle_obs):
    from agents.cem import spread_out
    from grasp_env.poses import nearest_finger_swap

    obs, placement = bottle_obs

    def apart_pairs(candidates):
        count = 0
        for i in range(len(candidates)):
            for j in range(i):
                gap = np.linalg.norm(candidates[i, :3] - candidates[j, :3])
                angle = nearest_finger_swap(
                    Rotation.from_quat(candidates[i : i + 1, 3:]),
                    Rotation.from_quat(candidates[j, 3:]),
                )[1][0]
                count += gap > 0.01 or angle > 0.25
        return count

    config = CEMConfig(robust_spacing=(0.01, 0.25))
    planner = CEMPlanner(PoseBumpScorer(_target(placement)), config, seed=0)
    planner.plan(obs)
    candidates = planner.last_result.robust.candidates
    assert candidates.shape == (16, 7)
    assert apart_pairs(candidates) == 16 * 15 // 2  # a converged search: still 16 distinct poses
    plain = CEMPlanner(PoseBumpScorer(_target(placement)), seed=0)
    plain.plan(obs)
    assert apart_pairs(plain.last_result.robust.candidates) < 16 * 15 // 4  # mostly near-copies
    samples = np.concatenate([it.samples for it in planner.last_history])
    scores = np.concatenate([it.scores for it in planner.last_history])
    order = np.argsort(-scores, kind="stable")
    np.testing.assert_array_equal(candidates, samples[spread_out(samples, order, 16, 0.01, 0.25)])


def test_a_plan_checks_and_hashes_its_observation_once(bottle_obs, fresh_critic, monkeypatch):
    """One check and one digest per key set per plan, not one per function and per round."""
    import types

    import grasp_env.observation as observation

    obs, _ = bottle_obs
    checked, digests = [], []
    image, blake2b = observation._image, observation.hashlib.blake2b

    def counting_image(o, key):
        checked.append(key)
        return image(o, key)

    def counting_blake2b(**kwargs):
        digests.append(kwargs)
        return blake2b(**kwargs)

    monkeypatch.setattr(observation, "_image", counting_image)
    monkeypatch.setattr(observation, "hashlib", types.SimpleNamespace(blake2b=counting_blake2b))
    planner = CEMPlanner(fresh_critic, seed=0)
    pose = planner.plan(obs)
    assert len(planner.last_history) == planner.config.iterations + 1  # 5 scorer calls
    assert checked == ["depth", "mask"]  # one full check of the observation's images
    assert len(digests) == 2  # the cloud's (geometry keys) and the critic's (every key)
    monkeypatch.undo()
    again = CEMPlanner(fresh_critic, seed=0).plan(observation.CheckedObservation(obs))
    assert again.tobytes() == pose.tobytes()


def test_handing_the_checked_observation_down_changes_no_score(bottle_obs):
    """cem-generalist scores and plans exactly as the public API scores one call at a time.

    Every round's scores equal a freshly loaded critic's `score` of the same poses on the plain
    observation dict (nothing cached, nothing handed down), and the plan equals the one the code
    made before the observation was checked once (recorded from it, commit 71ca133).
    """
    pytest.importorskip("torch")
    import critic
    from agents import planners
    from critic.shipped import weights_dir

    if not (weights_dir() / "generalist.pt").is_file():
        pytest.skip("the shipped generalist's weights are not in this checkout")
    obs, _ = bottle_obs
    planner = planners.build("cem-generalist", seed=0)
    planner.reseed(0)
    result = planner.search(obs)
    fresh = critic.load("generalist")
    for it in result.history:
        expected = np.where(feasible(it.samples, planner.config.proposals), 1.0, 0.0)
        expected *= fresh.score(dict(obs), it.samples)
        assert it.scores.tobytes() == expected.tobytes()
    recorded = [
        -0.011140752478615581,
        -0.028178435444471725,
        0.19324985233357955,
        0.9375382718910598,
        -0.3046900282657101,
        -0.14584190980669076,
        -0.08316316948567587,
    ]
    assert result.pose.tolist() == recorded
    assert result.score == 0.998762988361839
