"""The shipped RL policies: files, cards, loading by name, and their success on new episodes."""

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from agents.evaluation import episode_set, run_episodes, summarize  # noqa: E402
from agents.rl import SHIPPED, RLConfig, load_policy, shipped_card  # noqa: E402
from agents.rl.shipped import CARD_FORMAT, MAX_BYTES, POLICIES_DIR, shipped_path  # noqa: E402

TOLERANCE = 0.2
"""A policy's success on 42 new episodes may fall at most 0.2 below its card's (252 episodes):
three standard errors of a 42-episode rate near 0.8 (sqrt(0.8 * 0.2 / 42) = 0.062)."""


def test_the_folder_holds_exactly_the_shipped_policies():
    on_disk = sorted(p.name for p in POLICIES_DIR.iterdir() if p.is_dir())
    assert on_disk == sorted(SHIPPED)
    assert len(SHIPPED) >= 1
    with pytest.raises(ValueError, match="no shipped policy 'nope'; shipped: "):
        shipped_path("nope")


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_is_small_and_carded(name):
    folder = shipped_path(name)
    assert sorted(p.name for p in folder.iterdir()) == ["card.json", "config.json", "model.zip"]
    assert sum(p.stat().st_size for p in folder.iterdir()) <= MAX_BYTES
    card = shipped_card(name)
    assert card["format"] == CARD_FORMAT and card["name"] == name
    evaluation = card["evaluation"]
    assert evaluation["episodes"] == 252
    low, high = evaluation["ci95"]
    assert low <= evaluation["success"] <= high
    assert card["budget"]["episodes"] > 0


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_acts_in_its_env_and_holds_its_recorded_success(name):
    policy = load_policy(name)
    card = shipped_card(name)
    assert policy.config == RLConfig.from_dict(card["config"])  # fields added since: defaults
    env = policy.make_env(split="test")
    try:
        # Episodes no run was chosen or carded on: seed 2 of the novel objects.
        results = run_episodes(env, policy, episode_set("test", 42, seed=2), progress=False)
    finally:
        env.close()
    success = summarize(results)["success"]
    assert success >= card["evaluation"]["success"] - TOLERANCE, (success, card["evaluation"])
    assert all(np.all(np.abs(r.pose[3:]) <= 1.0) for r in results)
