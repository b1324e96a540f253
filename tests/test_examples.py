"""Every example in examples/ runs, with small budgets, and returns what it printed."""

import importlib.util
import json
import pathlib

import pytest

import critic
from agents.wrappers import REWARD_CRITIC

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
OUTCOMES = {"success", "collision", "empty", "dropped"}


def _example(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_random_agent(capsys):
    outcomes = _example("random_agent").main(["--episodes", "3"])
    assert sum(outcomes.values()) == 3 and set(outcomes) <= OUTCOMES
    assert "random grasps held" in capsys.readouterr().out


def test_cem_with_critic():
    rows = _example("cem_with_critic").main(["--objects", "bottle_06", "mug_01"])
    assert [r["object"] for r in rows] == ["bottle_06", "mug_01"]
    assert all(r["outcome"] in OUTCOMES and 0.0 <= r["score"] <= 1.0 for r in rows)
    assert {r["critic"] for r in rows} == {critic.RECOMMENDED}  # the one default


def test_ppo_critic_reward(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    summary = _example("ppo_critic_reward").main(
        ["--steps", "128", "--episodes", "2", "--out", str(out)]
    )
    assert summary["episodes"] == 2 and sum(summary["outcomes"].values()) == 2
    assert (out / "model.zip").is_file() and (out / "config.json").is_file()
    run = json.loads((out / "config.json").read_text())
    assert run["config"]["critic"] == REWARD_CRITIC == "geometry-aware"  # named, not the default


def test_own_object(tmp_path, capsys):
    outcomes = _example("own_object").main(["--episodes", "2"])
    assert len(outcomes) == 2 and set(outcomes) <= OUTCOMES
    assert "tin.obj" in capsys.readouterr().out


def test_real_camera(capsys):
    rows = _example("real_camera").main(["--objects", "mug_01"])
    assert [r["object"] for r in rows] == ["mug_01"]
    assert rows[0]["mask_iou"] > 0.95 and isinstance(rows[0]["success"], bool)
    assert "planned from frames without a mask" in capsys.readouterr().out
