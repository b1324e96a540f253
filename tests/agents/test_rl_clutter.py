"""RL in clutter rounds: the clutter design's config, a fine-tune's start and the policy planner."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import grasp_env  # noqa: E402,F401 - registers the envs
from agents.clutter import CLUTTER_RECORD_CODES, round_set, run_rounds  # noqa: E402
from agents.rl import RLConfig, load_policy  # noqa: E402
from agents.rl.clutter import ClutterPolicyPlanner  # noqa: E402
from agents.rl.models import build_model  # noqa: E402
from agents.rl.training import env_spaces, init_model_path, start_weights  # noqa: E402

CLUTTER = {"design": "clutter-object-centric", "observation": "heightmap"}


@pytest.fixture(scope="module")
def shipped():
    return load_policy("ppo-object-centric")


def test_the_clutter_design_has_the_single_object_policy_spaces(shipped):
    config = RLConfig(**CLUTTER, n_envs=1, vec="dummy")
    assert config.env_id == "VRGraspClutterObjectCentric-v0"
    observation, action = env_spaces(config)
    assert observation == shipped.model.observation_space
    assert action == shipped.model.action_space


def test_a_fine_tune_starts_from_the_policy_weights_with_its_counters_at_zero(shipped):
    config = RLConfig(**CLUTTER, n_envs=1, vec="dummy", init="ppo-object-centric")
    model = build_model(config, policy_spaces=env_spaces(config))
    start_weights(model, config.init)
    assert model.num_timesteps == 0 and model._n_updates == 0
    mine, theirs = model.policy.state_dict(), shipped.model.policy.state_dict()
    assert mine.keys() == theirs.keys()
    assert all(np.array_equal(mine[k].numpy(), theirs[k].numpy()) for k in mine)


def test_init_names_a_shipped_policy_or_a_file(tmp_path):
    assert init_model_path("ppo-object-centric").name == "model.zip"
    with pytest.raises(FileNotFoundError, match="neither a shipped policy"):
        init_model_path(str(tmp_path / "nothing"))


def test_the_planner_plays_the_rounds_the_design_env_plays(shipped):
    rounds = round_set(("packed",), "kuka-test", 2, num_objects=3, seed=5)
    env = gym.make("VRGraspClutter-v0")
    planned = [r.record for r in run_rounds(env, ClutterPolicyPlanner(shipped), rounds, False)]
    env.close()
    design = gym.make("VRGraspClutterObjectCentric-v0")
    stepped = []
    for spec in rounds:
        options = {"scene": spec.scene, "split": spec.split, "num_objects": spec.num_objects}
        obs, _ = design.reset(seed=spec.seed, options=options)
        record, done = "", False
        while not done:
            obs, _, terminated, truncated, info = design.step(shipped.act(obs))
            record += CLUTTER_RECORD_CODES[info["outcome"]]
            done = terminated or truncated
        stepped.append(record)
    design.close()
    assert planned == stepped and all(planned)


def test_qtopt_fine_tunes_on_clutter_rounds_and_plays_them(tmp_path):
    import csv
    import json

    from agents.rl import train

    settings = {"learning_starts": 8, "batch_size": 8, "buffer_size": 64}
    config = RLConfig(
        **CLUTTER,
        algo="qtopt",
        n_envs=1,
        vec="dummy",
        steps=24,
        checkpoint_every=24,
        split="train",
        init="qtopt-object-centric",
        algo_kwargs=settings,
    )
    run = tmp_path / "run"
    train(config, run, progress=False)
    assert json.loads((run / "config.json").read_text())["timesteps"] == 24
    (log,) = (run / "monitor").glob("*.monitor.csv")
    lengths = [int(row["l"]) for row in csv.DictReader(log.read_text().splitlines()[1:])]
    # Rounds of several attempts went through the replay buffer (it refuses none of them).
    assert lengths and max(lengths) > 1
    policy = load_policy(run)
    rounds = round_set(("pile",), "kuka-test", 1, num_objects=3, seed=5)
    env = gym.make("VRGraspClutter-v0")
    (played,) = run_rounds(env, ClutterPolicyPlanner(policy), rounds, False)
    env.close()
    assert played.record and set(played.record) <= set(CLUTTER_RECORD_CODES.values())


def test_the_planner_refuses_a_policy_of_another_design(shipped):
    class Other:
        config = RLConfig(design="top-down", observation="heightmap")

    with pytest.raises(ValueError, match="heightmap observation"):
        ClutterPolicyPlanner(Other())


@pytest.mark.slow  # the card's 40 rounds: about a minute
def test_cli_fine_tunes_in_clutter_then_evaluates_and_ships_on_rounds(tmp_path, capsys):
    import json

    from agents.rl.shipped import CARD_ROUNDS
    from vrgrasp.cli import main

    out = tmp_path / "run"
    args = ["rl", "train", "--steps", "32", "--n-envs", "1", "--vec", "dummy", "--quiet"]
    args += ["--design", "clutter-object-centric", "--observation", "heightmap"]
    args += ["--init", "ppo-object-centric", "--split", "training", "--set", "n_steps=32"]
    args += ["--set", "batch_size=32", "--out", str(out)]
    assert main(args) == 0
    capsys.readouterr()
    record = json.loads((out / "config.json").read_text())
    assert record["timesteps"] == 32  # the counters started at 0, not at the init's 100,096
    assert record["config"]["init"] == "ppo-object-centric"
    assert main(["rl", "eval", str(out), "--episodes", "1", "--split", "test", "--quiet"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    report = json.loads("\n".join(printed[:-1]))
    assert report["design"] == "clutter-object-centric" and report["rounds"] == 2
    assert 0.0 <= report["gsr"] <= 1.0 and sum(report["outcomes"].values()) > 0
    shipped = tmp_path / "shipped"
    ship = ["rl", "ship", str(out), "--name", "ppo-tiny", "--out-dir", str(shipped), "--quiet"]
    assert main(ship) == 0
    card = json.loads((shipped / "ppo-tiny" / "card.json").read_text())
    assert card["evaluation"]["rounds_set"] == CARD_ROUNDS
    assert card["evaluation"]["rounds"] == 40 and card["budget"]["episodes"] == 32
    assert not any("optimizer" in name for name in _zip_names(shipped / "ppo-tiny" / "model.zip"))


def _zip_names(path):
    import zipfile

    with zipfile.ZipFile(path) as archive:
        return archive.namelist()
