"""The shipped RL policies: files, cards, loading by name, and their success on new episodes."""

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from scipy.stats import fisher_exact  # noqa: E402

from agents.evaluation import episode_set, run_episodes, summarize  # noqa: E402
from agents.rl import SHIPPED, RLConfig, load_policy, shipped_card  # noqa: E402
from agents.rl.config import CLUTTER_DESIGNS  # noqa: E402
from agents.rl.shipped import (  # noqa: E402
    CARD_FORMAT,
    CARD_ROUNDS,
    MAX_BYTES,
    POLICIES_DIR,
    shipped_path,
)
from grasp_env import list_objects  # noqa: E402

EPISODES = 84
"""New episodes per policy: each of the 21 novel objects at its 4 elevations (about 5 s)."""
ALPHA = 0.01
"""A policy fails when its success on `EPISODES` new episodes is lower than its card's (252
episodes) by a one-sided Fisher exact test at this level: only a drop that chance would give
less than once in a hundred times. On 84 episodes that allows a policy carded at 95.2 % down
to 73 successes (86.9 %), at 79.8 % down to 56 (66.7 %), at 75.0 % down to 52 (61.9 %)."""


CLUTTER = [n for n in SHIPPED if shipped_card(n)["config"]["design"] in CLUTTER_DESIGNS]
"""The shipped policies of clutter rounds (carded on `CARD_ROUNDS`); the others act on one
object (carded on 252 novel episodes)."""
SINGLE = [n for n in SHIPPED if n not in CLUTTER]
ROUNDS = 10
"""New clutter rounds per scene type for a clutter policy's check (about a minute)."""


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
    if name in CLUTTER:
        assert evaluation["rounds_set"] == CARD_ROUNDS and evaluation["rounds"] == 40
        for rate in ("gsr", "dr"):
            low, high = evaluation[f"{rate}_ci95"]
            assert low <= evaluation[rate] <= high
    else:
        assert evaluation["episodes"] == 252
        low, high = evaluation["ci95"]
        assert low <= evaluation["success"] <= high
    assert card["budget"]["episodes"] > 0


@pytest.mark.parametrize("name", CLUTTER)
def test_a_shipped_clutter_policy_holds_its_recorded_gsr_on_new_rounds(name):
    import gymnasium as gym

    from agents.clutter import round_set, run_rounds, summarize_rounds
    from agents.rl.clutter import ClutterPolicyPlanner

    policy = load_policy(name)
    card = shipped_card(name)
    assert policy.config == RLConfig.from_dict(card["config"])
    env = gym.make("VRGraspClutter-v0")
    try:  # rounds no run was chosen or carded on: seeds from 2000 of the novel tableware
        rounds = round_set(("packed", "pile"), "test", ROUNDS, seed=2000)
        summary = summarize_rounds(run_rounds(env, ClutterPolicyPlanner(policy), rounds, False))
    finally:
        env.close()
    assert summary["rounds"] == 2 * ROUNDS and summary["outcomes"]["success"] > 0
    held, tried = summary["outcomes"]["success"], summary["attempts"]
    carded = card["evaluation"]
    carded_held, carded_tried = carded["outcomes"]["success"], carded["attempts"]
    table = [[held, tried - held], [carded_held, carded_tried - carded_held]]
    p_value = fisher_exact(table, alternative="less").pvalue
    assert p_value >= ALPHA, (name, held, tried, carded["gsr"], p_value)


@pytest.mark.parametrize("name", SINGLE)
def test_a_shipped_policy_acts_in_its_env_and_holds_its_recorded_success(name):
    policy = load_policy(name)
    card = shipped_card(name)
    assert policy.config == RLConfig.from_dict(card["config"])  # fields added since: defaults
    env = policy.make_env(split="test")
    try:
        # Episodes no run was chosen or carded on: seed 2 of the novel objects.
        episodes = episode_set("test", EPISODES, seed=2)
        results = run_episodes(env, policy, episodes, progress=False)
        workspace, jitter = env.unwrapped.workspace, env.unwrapped.placement_jitter
    finally:
        env.close()
    assert len(results) == EPISODES and {r.episode.object for r in results} == set(
        list_objects(split="test")
    )
    held = sum(r.success for r in results)
    assert summarize(results)["success"] == held / EPISODES
    carded = round(card["evaluation"]["success"] * card["evaluation"]["episodes"])
    table = [[held, EPISODES - held], [carded, card["evaluation"]["episodes"] - carded]]
    p_value = fisher_exact(table, alternative="less").pvalue
    assert p_value >= ALPHA, (name, held, EPISODES, card["evaluation"]["success"], p_value)
    # Every episode tried a real pose: finite, a unit quaternion, inside the workspace box
    # around the placement point (which lies within the jitter of the table's centre).
    poses = np.stack([r.pose for r in results])
    assert all(r.outcome != "unseen" for r in results) and np.isfinite(poses).all()
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-6)
    reach = workspace.half_extent_xy + jitter + 1e-6
    assert np.all(np.abs(poses[:, :2]) <= reach), poses[:, :2].max(axis=0)
    assert np.all(poses[:, 2] >= workspace.z_min - 1e-6)
    assert np.all(poses[:, 2] <= workspace.z_max + 1e-6)
