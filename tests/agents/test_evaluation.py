"""The benchmark's episode set, loop and summary: fixed, seeded, order-independent, honest CIs."""

import math
from collections import Counter

import numpy as np
import pytest

from agents import RandomPlanner
from agents.evaluation import (
    EVALUATION_SETS,
    OUTCOMES,
    RECORD_CODES,
    UNSEEN,
    episode_record,
    episode_set,
    evaluation_objects,
    paired_comparison,
    run_episodes,
    summarize,
    wilson_interval,
)
from grasp_env.objects import TRAINING_SPLITS, list_objects, split_of
from grasp_env.observation import ObjectNotInView, require_object


def test_episode_set_covers_every_object_and_elevation_evenly():
    episodes = episode_set("test", 84, seed=0)
    pairs = Counter((e.object, e.elevation_deg) for e in episodes)
    assert len(pairs) == 21 * 4 and set(pairs.values()) == {1}
    assert {e.object for e in episodes} == set(list_objects("test"))
    assert [e.seed for e in episodes] == list(range(84))
    more = episode_set("test", 100, seed=0)
    counts = Counter((e.object, e.elevation_deg) for e in more)
    assert sum(counts.values()) == 100 and sorted(set(counts.values())) == [1, 2]
    assert sum(v == 2 for v in counts.values()) == 16


def test_episode_set_is_fixed_per_seed_and_disjoint_across_seeds():
    assert episode_set("train", 50, seed=3) == episode_set("train", 50, seed=3)
    a, b = episode_set("train", 50, seed=0), episode_set("train", 50, seed=1)
    assert {e.seed for e in a}.isdisjoint({e.seed for e in b})
    assert len({(e.object, e.elevation_deg) for e in a}) == 50  # fewer than pairs: distinct


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"objects": "novel", "episodes": 5}, "split must be"),
        ({"objects": "test", "episodes": 0}, r"episodes must be an int >= 1"),
        ({"objects": "test", "episodes": 5, "seed": -1}, "seed"),
        ({"objects": [], "episodes": 5}, "empty"),
        ({"objects": "test", "episodes": 5, "elevations_deg": [95.0]}, "elevations_deg"),
    ],
)
def test_episode_set_rejects_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        episode_set(**kwargs)


def test_episode_set_rejects_an_unknown_object_before_any_episode():
    with pytest.raises(ValueError, match="mug_99"):
        episode_set(["mug_01", "mug_99"], 4)


def test_evaluation_sets_name_the_benchmark_objects_and_only_train_is_trainable():
    kuka = evaluation_objects("kuka-test")
    assert len(kuka) == 100 and kuka[:2] == ["kuka_000", "kuka_010"] and kuka[-1] == "kuka_990"
    assert evaluation_objects("novel") == "test" and evaluation_objects("train") == "train"
    assert list_objects(evaluation_objects("extra")) == [
        "pybullet_duck",
        "pybullet_teddy",
        "pybullet_mug",
    ]
    for name in EVALUATION_SETS:
        source = evaluation_objects(name)
        objects = list_objects(source) if isinstance(source, str) else source
        trainable = {split_of(o) in TRAINING_SPLITS for o in objects}
        assert trainable == {name == "train"}, name
    episodes = episode_set(kuka, 400, seed=0)  # the benchmark's: every object at 4 elevations
    assert Counter(e.object for e in episodes) == dict.fromkeys(kuka, 4)
    with pytest.raises(ValueError, match="evaluation set must be one of"):
        evaluation_objects("custom")


def test_wilson_interval_matches_known_values():
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(1 - high) and low == pytest.approx(0.2366, abs=1e-4)
    low, high = wilson_interval(230, 252)
    assert low < 230 / 252 < high and high - low < 0.08
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_run_episodes_is_order_independent_and_summarized(env):
    episodes = episode_set(["bottle_06", "mug_01"], 3, seed=0)
    first = run_episodes(env, RandomPlanner(seed=9), episodes, progress=False)
    alone = run_episodes(env, RandomPlanner(seed=123), episodes[-1:], progress=False)
    # Reseeded per episode: the last episode plans alike whatever ran before it.
    np.testing.assert_array_equal(first[-1].pose, alone[0].pose)
    assert first[-1].outcome == alone[0].outcome
    summary = summarize(first)
    assert summary["episodes"] == 3
    assert sum(summary["outcomes"].values()) == 3 and list(summary["outcomes"]) == list(OUTCOMES)
    wins = sum(r.success for r in first)
    assert summary["success"] == wins / 3
    assert summary["ci95"] == list(wilson_interval(wins, 3))
    assert set(summary["by_category"]) == {r.category for r in first}
    assert all(r.plan_s > 0 and r.pose.shape == (7,) for r in first)
    row = first[0].to_dict()
    assert row["object"] == episodes[0].object and len(row["pose"]) == 7


class _FixedAction:
    """An `act` planner (as an RL policy is): straight down over the workspace centre."""

    def act(self, observation):
        return np.array([0.0, 0.0, -0.4, 0.0, -1.0, 0.0], dtype=np.float32)


def test_run_episodes_takes_act_planners(env):
    results = run_episodes(env, _FixedAction(), episode_set(["bottle_06"], 1), progress=False)
    assert results[0].outcome in OUTCOMES and math.isnan(results[0].score)
    assert np.isclose(np.linalg.norm(results[0].pose[3:]), 1.0)


class _Blind:
    """A planner that sees no object in every second episode (as a far camera on a tiny one)."""

    def __init__(self):
        self.calls = 0

    def plan(self, observation):
        self.calls += 1
        if self.calls % 2:
            require_object({**observation, "mask": np.zeros_like(observation["mask"])})
        return RandomPlanner(seed=0).plan(observation)


def test_an_episode_whose_planner_sees_no_object_fails_without_a_trial(env):
    with pytest.raises(ObjectNotInView, match="mask shows no object"):
        _Blind().plan(env.reset(seed=0, options={"object": "bottle_06"})[0])
    assert issubclass(ObjectNotInView, ValueError)  # what callers caught before it existed
    results = run_episodes(env, _Blind(), episode_set(["bottle_06"], 2), progress=False)
    unseen, seen = results
    assert unseen.outcome == UNSEEN and not unseen.success and np.isnan(unseen.pose).all()
    assert seen.outcome in OUTCOMES and unseen.to_dict()["pose"] is None
    summary = summarize(results)
    assert summary["outcomes"][UNSEEN] == 1 and sum(summary["outcomes"].values()) == 2
    assert summary["success"] == seen.success / 2
    assert episode_record(results) == "u" + RECORD_CODES[seen.outcome]


def test_every_outcome_has_its_own_letter():
    assert set(RECORD_CODES) == {*OUTCOMES, UNSEEN}
    assert len(set(RECORD_CODES.values())) == len(RECORD_CODES)


def test_paired_comparison_is_an_exact_sign_test():
    # 10 episodes: both hold 5, only the candidate 4, only the baseline 1, both fail 0
    candidate, baseline = "sssss" + "ssss" + "d", "sssss" + "cdec" + "s"
    result = paired_comparison(candidate, baseline)
    assert result == {
        "episodes": 10,
        "held": 9,
        "baseline_held": 6,
        "wins": 4,
        "losses": 1,
        "p_one_sided": 6 / 32,  # P(at least 4 of 5 fair coins) = (5 + 1) / 32
    }
    assert paired_comparison(baseline, candidate)["p_one_sided"] == 31 / 32
    assert paired_comparison("sd", "sd")["p_one_sided"] == 1.0  # no discordant episode
    # 20 wins and no loss: 2 ** -20
    assert paired_comparison("s" * 20, "d" * 20)["p_one_sided"] == 2.0**-20
    # a large one stays a float in [0, 1]: 1,100 wins of 2,000 discordant episodes
    big = paired_comparison("s" * 1100 + "d" * 900, "d" * 1100 + "s" * 900)
    assert 0.0 < big["p_one_sided"] < 1e-5
    with pytest.raises(ValueError, match="same length"):
        paired_comparison("ss", "s")
    with pytest.raises(ValueError, match="holds"):
        paired_comparison("sx", "ss")


def test_run_episodes_refuses_what_neither_plans_nor_acts():
    with pytest.raises(TypeError, match="plan"):
        run_episodes(None, object(), [])
