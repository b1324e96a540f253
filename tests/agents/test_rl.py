"""SB3 baselines: PPO/SAC runs (dummy/subproc, sim/critic), records, resume, determinism, CLI."""

import csv
import io
import json
import shutil
import zipfile

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from agents.rl import (  # noqa: E402
    OneStepReplayBuffer,
    RLConfig,
    load_policy,
    make_vec_env,
    train,
)
from agents.rl.records import episode_clock, space_from_json  # noqa: E402
from agents.rl.training import env_spaces  # noqa: E402
from vrgrasp.cli import main  # noqa: E402

TINY = {"n_envs": 1, "vec": "dummy", "checkpoint_every": 64, "features_dim": 32}
SMALL_NET = {"policy_kwargs": {"net_arch": [16]}}


def tiny(algo="ppo", steps=64, algo_kwargs=None, **fields):
    """A tiny run: one env in this process, small networks."""
    kwargs = {**SMALL_NET, **(algo_kwargs or {})}
    return RLConfig(algo=algo, steps=steps, algo_kwargs=kwargs, **{**TINY, **fields})


def _monitor_rewards(run_dir):
    rewards = {}
    for path in sorted((run_dir / "monitor").glob("*.monitor.csv")):
        with path.open() as f:
            next(f)  # Monitor's JSON header line
            rewards[path.name] = [float(row["r"]) for row in csv.DictReader(f)]
    return rewards


def _observations(env, n=3):
    return [env.reset(seed=seed, options={"object": "mug_00"})[0] for seed in range(n)]


def _weights(policy):
    return policy.model.policy.state_dict()


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rl") / "ppo-sim"
    path = train(tiny("ppo", 128), out, progress=False)
    assert path == out / "model.zip"
    return out


def test_ppo_run_writes_model_config_checkpoints_and_logs(ppo_run):
    run = json.loads((ppo_run / "config.json").read_text())
    assert run["status"] == "complete" and run["algo"] == "ppo"
    assert run["timesteps"] == 128 and run["episodes"] == 128 and run["resumed_from"] == 0
    assert run["episodes_per_s"] > 1.0 and run["wall_s"] > 0
    assert 0.0 <= run["mean_reward_last_100"] <= 1.0
    assert run["config"] == tiny("ppo", 128).to_dict()
    # What benchmarks/grasp_success.py reads.
    assert (run["config"]["algo"], run["config"]["reward"], run["config"]["steps"]) == (
        "ppo",
        "sim",
        128,
    )
    assert set(run["versions"]) >= {"stable_baselines3", "torch", "gymnasium", "vrgrasp"}
    # Saved when the next rollout starts, after the update: the final one is model.zip.
    assert [p.name for p in (ppo_run / "checkpoints").iterdir()] == ["model_64_steps.zip"]
    assert list((ppo_run / "tb").glob("ppo_1/events.out.tfevents.*"))
    (rewards,) = _monitor_rewards(ppo_run).values()
    assert len(rewards) == 128 and set(rewards) <= {0.0, 1.0}  # the simulated trial's 0/1
    assert np.mean(rewards[-100:]) == pytest.approx(run["mean_reward_last_100"])


def test_config_json_records_the_algorithm_and_every_setting(ppo_run):
    algorithm = json.loads((ppo_run / "config.json").read_text())["algorithm"]
    assert algorithm["name"] == "ppo"
    assert algorithm["class"] == "stable_baselines3.ppo.ppo.PPO"
    assert algorithm["kwargs"] == {
        "learning_rate": 3e-4,
        "gamma": 0.0,
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 4,
        "ent_coef": 0.0,
        "policy_kwargs": {
            "net_arch": [16],
            "features_extractor_class": "agents.rl.features.GraspFeatures",
            "features_extractor_kwargs": {"features_dim": 32},
            "normalize_images": False,
        },
    }


def test_save_load_gives_identical_actions(ppo_run, env, tmp_path):
    policy = load_policy(ppo_run)
    assert policy.algo == "ppo" and policy.run["status"] == "complete"
    assert policy.model.num_timesteps == 128
    policy.model.save(tmp_path / "again.zip")
    # A bare model file: no config.json says what it is; the caller does.
    again = load_policy(tmp_path / "again.zip", config=tiny("ppo", 128))
    assert again.run == {}
    checkpoint = load_policy(ppo_run / "checkpoints" / "model_64_steps.zip")
    assert checkpoint.run["status"] == "complete"  # the run's config.json, one folder up
    # PPO counts n_epochs updates per rollout: the checkpoint holds the first rollout's.
    assert (checkpoint.model._n_updates, policy.model._n_updates) == (4, 8)
    moved = []
    for obs in _observations(env):
        action = policy.act(obs)
        assert action.shape == (6,) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0)
        np.testing.assert_array_equal(action, policy.act(obs))  # deterministic
        np.testing.assert_array_equal(action, again.act(obs))  # same weights, same action
        moved.append(np.abs(action - checkpoint.act(obs)).max())
        position, quaternion = env.unwrapped.action_to_pose(action)
        assert position.shape == (3,) and np.linalg.norm(quaternion) == pytest.approx(1.0)
    assert max(moved) > 1e-6  # the second update changed the policy: the check has teeth


def test_sb3_transposes_rgb_only_and_the_extractor_follows(ppo_run):
    model = load_policy(ppo_run).model
    assert model.observation_space["rgb"].shape == (3, 128, 128)  # VecTransposeImage
    assert model.observation_space["depth"].shape == (128, 128, 1)  # float: not an image to SB3
    assert model.observation_space["mask"].shape == (128, 128, 1)  # uint8 in [0, 1]: neither
    assert model.policy.normalize_images is False
    assert model.policy.features_extractor.layouts == {
        "rgb": "first",
        "depth": "last",
        "mask": "last",
    }
    # The recorded spaces are the training env's, as SB3 saw them; rebuilt without an env.
    recorded = json.loads((ppo_run / "config.json").read_text())["spaces"]
    observation, action = env_spaces(tiny())
    assert space_from_json(recorded["observation"]) == observation == model.observation_space
    assert space_from_json(recorded["action"]) == action == model.action_space
    for key, space in observation.spaces.items():
        np.testing.assert_array_equal(model.observation_space[key].low, space.low)
        np.testing.assert_array_equal(model.observation_space[key].high, space.high)


@pytest.mark.parametrize(
    "algo, steps, algo_kwargs",
    [
        ("ppo", 64, {}),
        ("sac", 48, {"learning_starts": 16, "train_freq": 16, "buffer_size": 64, "batch_size": 8}),
    ],
)
def test_same_seed_same_weights_other_seed_other_weights(tmp_path, algo, steps, algo_kwargs):
    weights = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        config = tiny(algo, steps, algo_kwargs, seed=seed)
        weights.append(_weights(load_policy(train(config, tmp_path / name, progress=False))))
    first, again, other = weights
    assert first.keys() == again.keys()
    for key, value in first.items():
        torch.testing.assert_close(value, again[key], rtol=0, atol=0)
    assert any(not torch.equal(value, other[key]) for key, value in first.items())
    assert json.loads((tmp_path / "a" / "config.json").read_text())["timesteps"] == steps


def test_ppo_with_two_subprocess_envs(tmp_path):
    config = tiny("ppo", 128, {"n_steps": 32}, n_envs=2, vec="subproc")
    train(config, tmp_path, progress=False)
    run = json.loads((tmp_path / "config.json").read_text())
    assert run["timesteps"] == 128 and run["episodes"] == 128
    assert run["algorithm"]["kwargs"]["n_steps"] == 32
    rewards = _monitor_rewards(tmp_path)
    assert sorted(rewards) == ["0.monitor.csv", "1.monitor.csv"]
    assert [len(r) for r in rewards.values()] == [64, 64]
    assert load_policy(tmp_path).model.n_steps == 32


def test_sac_trains_with_the_one_step_buffer_and_loads(tmp_path, env):
    settings = {"learning_starts": 32, "train_freq": 16, "buffer_size": 200, "batch_size": 16}
    train(tiny("sac", 96, settings), tmp_path, progress=False)
    run = json.loads((tmp_path / "config.json").read_text())
    assert run["algorithm"]["kwargs"]["replay_buffer_class"] == (
        "agents.rl.buffers.OneStepReplayBuffer"
    )
    policy = load_policy(tmp_path)
    assert policy.algo == "sac" and policy.model.num_timesteps == 96
    assert policy.model._n_updates == 4  # after steps 48, 64, 80, 96
    assert policy.model.replay_buffer_class is OneStepReplayBuffer
    # The learned entropy coefficient (a torch variable beside the state dicts) comes back too.
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        saved = torch.load(io.BytesIO(archive.read("pytorch_variables.pth")), weights_only=True)
    assert saved["log_ent_coef"].item() != 0.0  # moved from log(1) by the 4 updates
    torch.testing.assert_close(policy.model.log_ent_coef, saved["log_ent_coef"], rtol=0, atol=0)
    obs = _observations(env, 1)[0]
    action = policy.act(obs)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(action, load_policy(tmp_path / "model.zip").act(obs))


def test_critic_reward_is_a_probability_per_episode(tmp_path):
    config = tiny("ppo", 64, reward="critic", critic="baseline")
    assert config.env_id == "VRGraspCritic-v0"
    train(config, tmp_path, progress=False)
    (rewards,) = _monitor_rewards(tmp_path).values()
    assert len(rewards) == 64
    assert all(0.0 <= r <= 1.0 for r in rewards)
    assert any(0.0 < r < 1.0 for r in rewards)  # the critic's probability, not a 0/1 trial


def test_make_vec_env_seeds_env_k_with_seed_plus_k():
    config = RLConfig(n_envs=2, vec="dummy", seed=5)
    venv = make_vec_env(config)
    try:
        first = venv.reset()
        assert first["rgb"].shape == (2, 128, 128, 3)
        assert not np.array_equal(first["view_matrix"][0], first["view_matrix"][1])
        single = make_vec_env(RLConfig(n_envs=1, vec="dummy", seed=6))
        try:
            np.testing.assert_array_equal(single.reset()["view_matrix"][0], first["view_matrix"][1])
        finally:
            single.close()
    finally:
        venv.close()


def test_train_refuses_a_used_folder_and_resumes_it(ppo_run, tmp_path):
    config = tiny("ppo", 128)
    with pytest.raises(FileExistsError, match="resume"):
        train(config, ppo_run, progress=False)
    faster = tiny("ppo", 128, {"learning_rate": 1e-3})
    with pytest.raises(ValueError, match="differs in \\['algo_kwargs.learning_rate'\\]"):
        train(faster, ppo_run, resume=True)
    with pytest.raises(ValueError, match="differs in \\['features_dim'\\]"):
        train(tiny("ppo", 128, features_dim=16), ppo_run, resume=True)
    stamp = (ppo_run / "model.zip").stat().st_mtime_ns
    train(config, ppo_run, progress=False, resume=True)  # complete: nothing to do
    assert (ppo_run / "model.zip").stat().st_mtime_ns == stamp
    killed = tmp_path / "killed"  # as a run killed after its first checkpoint leaves it
    shutil.copytree(ppo_run, killed)
    (killed / "model.zip").unlink()
    record = json.loads((killed / "config.json").read_text())
    record = {k: record[k] for k in ("format", "config", "algorithm", "spaces")}
    (killed / "config.json").write_text(json.dumps({**record, "status": "running"}))
    with pytest.raises(FileNotFoundError, match="not finished"):
        load_policy(killed)
    checkpoint = _weights(load_policy(killed / "checkpoints" / "model_64_steps.zip"))
    train(tiny("ppo", 192), killed, progress=False, resume=True)
    run = json.loads((killed / "config.json").read_text())
    assert run["timesteps"] == 192 and run["resumed_from"] == 64 and run["episodes"] == 128
    resumed = load_policy(killed)
    assert resumed.model._n_updates == 12  # 4 from the checkpoint, 8 since
    assert (killed / "checkpoints" / "model_128_steps.zip").is_file()
    # It went on from the checkpoint's weights: its first rollout's update is in them.
    at_128 = _weights(load_policy(killed / "checkpoints" / "model_128_steps.zip"))
    assert any(not torch.equal(at_128[k], checkpoint[k]) for k in checkpoint)
    # The first segment's log is cut back to the checkpoint; the resumed episodes have their own.
    logs = _monitor_rewards(killed)
    counts = {name: len(rewards) for name, rewards in logs.items()}
    assert counts == {"0.monitor.csv": 64, "0.from64.monitor.csv": 128}
    assert logs["0.monitor.csv"] == _monitor_rewards(ppo_run)["0.monitor.csv"][:64]
    clock = episode_clock(killed)
    assert clock.shape == (192,) and np.all(np.diff(clock) >= 0)


def test_resume_refuses_a_run_trained_with_other_recorded_settings(ppo_run, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(ppo_run, other)
    record = json.loads((other / "config.json").read_text())
    record["algorithm"]["kwargs"]["n_epochs"] = 10  # as if the registry's default had changed
    (other / "config.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="other ppo settings.*\\['n_epochs'\\]"):
        train(tiny("ppo", 256), other, resume=True)
    with pytest.raises(ValueError, match="other ppo settings"):
        load_policy(other)


def test_cli_train_then_eval(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["rl", "train", "--steps", "64", "--n-envs", "1", "--vec", "dummy", "--quiet"]
    sets = [
        "--set",
        "n_steps=32",
        "--set",
        "batch_size=32",
        "--set",
        'policy_kwargs={"net_arch": [16]}',
    ]
    assert main([*args, *sets, "--out", str(out), "--seed", "1"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    summary = json.loads("\n".join(printed[:-1]))
    assert summary["timesteps"] == 64 and summary["model"] == str(out / "model.zip")
    assert printed[-1].startswith("ppo-sim: 64 episodes")
    run = json.loads((out / "config.json").read_text())
    assert run["config"]["algo_kwargs"] == {
        "n_steps": 32,
        "batch_size": 32,
        "policy_kwargs": {"net_arch": [16]},
    }
    assert run["algorithm"]["kwargs"]["n_steps"] == 32 and run["config"]["seed"] == 1
    assert main(["rl", "eval", str(out), "--episodes", "3", "--quiet"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    report = json.loads("\n".join(printed[:-1]))
    assert report["algo"] == "ppo" and report["episodes"] == 3 and report["split"] == "test"
    assert sum(report["outcomes"].values()) == 3
    low, high = report["ci95"]
    assert 0.0 <= low <= report["success"] <= high <= 1.0
    assert "% success (95 % CI" in printed[-1]
    assert main([*args, "--out", str(out)]) == 2  # a used folder without --resume
    assert "--resume" in capsys.readouterr().err
    assert main([*args, "--set", "n_step=3", "--out", str(tmp_path / "typo")]) == 2
    assert "no setting 'n_step'; allowed:" in capsys.readouterr().err
    assert main(["rl", "eval", str(tmp_path / "missing"), "--quiet"]) == 2
    assert "no run folder or model file" in capsys.readouterr().err


def test_a_finished_run_that_goes_on_keeps_its_final_model(ppo_run, tmp_path):
    longer = tmp_path / "longer"
    shutil.copytree(ppo_run, longer)
    final = (longer / "model.zip").read_bytes()
    assert not (longer / "checkpoints" / "model_128_steps.zip").exists()  # 128: the final step
    train(tiny("ppo", 192), longer, progress=False, resume=True)
    assert (longer / "checkpoints" / "model_128_steps.zip").read_bytes() == final
    run = json.loads((longer / "config.json").read_text())
    assert run["timesteps"] == 192 and run["resumed_from"] == 128
    assert (longer / "model.zip").read_bytes() != final
