"""SB3 baselines: PPO/SAC smoke runs (dummy/subproc, sim/critic), save/load, extractor, CLI."""

import csv
import json
import shutil

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.vec_env import VecTransposeImage  # noqa: E402

from agents.rl import (  # noqa: E402
    GraspFeatures,
    OneStepReplayBuffer,
    RLConfig,
    load_policy,
    make_vec_env,
    train,
)
from vrgrasp.cli import main  # noqa: E402

TINY = {"n_envs": 1, "vec": "dummy", "checkpoint_every": 64, "features_dim": 32}


def _monitor_rewards(run_dir):
    rewards = {}
    for path in sorted((run_dir / "monitor").glob("*.monitor.csv")):
        with path.open() as f:
            next(f)  # Monitor's JSON header line
            rewards[path.name] = [float(row["r"]) for row in csv.DictReader(f)]
    return rewards


def _observations(env, n=3):
    return [env.reset(seed=seed, options={"object": "mug_00"})[0] for seed in range(n)]


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rl") / "ppo-sim"
    path = train(RLConfig(algo="ppo", steps=128, **TINY), out, progress=False)
    assert path == out / "model.zip"
    return out


def test_ppo_run_writes_model_config_checkpoints_and_logs(ppo_run):
    run = json.loads((ppo_run / "config.json").read_text())
    assert run["status"] == "complete" and run["algo"] == "ppo"
    assert run["timesteps"] == 128 and run["episodes"] == 128 and run["resumed_from"] == 0
    assert run["episodes_per_s"] > 1.0 and run["wall_s"] > 0
    assert 0.0 <= run["mean_reward_last_100"] <= 1.0
    assert run["config"] == RLConfig(algo="ppo", steps=128, **TINY).to_dict()
    assert set(run["versions"]) >= {"stable_baselines3", "torch", "gymnasium", "vrgrasp"}
    # Saved when the next rollout starts, after the update: the final one is model.zip.
    assert [p.name for p in (ppo_run / "checkpoints").iterdir()] == ["model_64_steps.zip"]
    assert list((ppo_run / "tb").glob("ppo_1/events.out.tfevents.*"))
    (rewards,) = _monitor_rewards(ppo_run).values()
    assert len(rewards) == 128 and set(rewards) <= {0.0, 1.0}  # the simulated trial's 0/1
    assert np.mean(rewards[-100:]) == pytest.approx(run["mean_reward_last_100"])


def test_save_load_gives_identical_actions(ppo_run, env, tmp_path):
    policy = load_policy(ppo_run)
    assert policy.algo == "ppo" and policy.run["status"] == "complete"
    policy.model.save(tmp_path / "again.zip")
    again = load_policy(tmp_path / "again.zip")
    assert again.run == {}  # a bare model file: no config.json beside it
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


def test_same_seed_same_weights_other_seed_other_weights(tmp_path):
    params = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        config = RLConfig(algo="ppo", steps=64, seed=seed, **TINY)
        params.append(load_policy(train(config, tmp_path / name, progress=False)).model.policy)
    first, again, other = (p.state_dict() for p in params)
    for key, value in first.items():
        torch.testing.assert_close(value, again[key], rtol=0, atol=0)
    assert any(not torch.equal(value, other[key]) for key, value in first.items())


def test_ppo_with_two_subprocess_envs(tmp_path):
    config = RLConfig(algo="ppo", steps=128, n_envs=2, vec="subproc", ppo_n_steps=32)
    train(config, tmp_path, progress=False)
    run = json.loads((tmp_path / "config.json").read_text())
    assert run["timesteps"] == 128 and run["episodes"] == 128
    rewards = _monitor_rewards(tmp_path)
    assert sorted(rewards) == ["0.monitor.csv", "1.monitor.csv"]
    assert [len(r) for r in rewards.values()] == [64, 64]
    assert load_policy(tmp_path).act is not None


def test_sac_trains_with_the_one_step_buffer_and_loads(tmp_path, env):
    config = RLConfig(
        algo="sac",
        steps=96,
        sac_learning_starts=32,
        sac_train_freq=16,
        sac_buffer_size=200,
        sac_batch_size=16,
        **TINY,
    )
    train(config, tmp_path, progress=False)
    policy = load_policy(tmp_path)
    assert policy.algo == "sac" and policy.model.num_timesteps == 96
    assert policy.model._n_updates == 4  # after steps 48, 64, 80, 96
    assert policy.model.replay_buffer_class is OneStepReplayBuffer
    obs = _observations(env, 1)[0]
    action = policy.act(obs)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(action, load_policy(tmp_path / "model.zip").act(obs))


def test_critic_reward_is_a_probability_per_episode(tmp_path):
    config = RLConfig(algo="ppo", reward="critic", critic="baseline", steps=64, **TINY)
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


def _space(env_space, transpose):
    keys = {
        k: VecTransposeImage.transpose_space(spaces.Box(0, 255, s.shape, np.uint8))
        if k in transpose
        else s
        for k, s in env_space.spaces.items()
    }
    return spaces.Dict(keys)


def test_extractor_reads_each_layout_from_its_space(env):
    observations = _observations(env, 2)
    batch = {k: torch.as_tensor(np.stack([o[k] for o in observations])) for k in observations[0]}
    features, images = [], []
    for transpose in ((), ("rgb",), ("rgb", "depth", "mask")):
        space = _space(env.observation_space, transpose)
        torch.manual_seed(0)
        extractor = GraspFeatures(space, features_dim=48)
        assert all(extractor.layouts[k] == "first" for k in transpose)
        data = {
            k: v.permute(0, 3, 1, 2) if k in transpose else v for k, v in batch.items()
        }  # laid out as the space says
        with torch.no_grad():
            features.append(extractor(data))
            images.append(extractor.image(data))
    for f in features:
        assert f.shape == (2, 48)
        torch.testing.assert_close(f, features[0], rtol=0, atol=0)
    image = images[0]
    assert image.shape == (2, 5, 64, 64)
    assert 0.0 <= image[:, :3].min() and image[:, :3].max() <= 1.0
    assert image[:, 3].min() >= -2.0 and image[:, 3].max() == pytest.approx(2.0)  # background
    mask = torch.as_tensor(observations[0]["mask"][..., 0]).float()
    torch.testing.assert_close(image[0, 4].sum() * 4, mask.sum())  # 2x2 average pooling


def test_extractor_rejects_other_spaces(env):
    space = env.observation_space.spaces
    with pytest.raises(ValueError, match="lacks"):
        GraspFeatures(spaces.Dict({k: v for k, v in space.items() if k != "mask"}))
    bad = dict(space, rgb=spaces.Box(0, 255, (128, 128, 4), np.uint8))
    with pytest.raises(ValueError, match="rgb"):
        GraspFeatures(spaces.Dict(bad))
    with pytest.raises(ValueError, match="one height and width"):
        GraspFeatures(spaces.Dict(dict(space, mask=spaces.Box(0, 1, (64, 64, 1), np.uint8))))


def test_one_step_buffer_stores_observations_once(env):
    obs_space = env.observation_space
    buffer = OneStepReplayBuffer(8, obs_space, spaces.Box(-1, 1, (6,), np.float32), "cpu")
    assert buffer.next_observations == {}
    obs, _ = env.reset(seed=0)
    batched = {k: v[None] for k, v in obs.items()}
    action = np.full((1, 6), 0.5, np.float32)
    buffer.add(batched, batched, action, np.array([1.0]), np.array([True]), [{}])
    sample = buffer.sample(4)
    assert sample.next_observations is sample.observations
    assert torch.equal(sample.observations["rgb"][0], torch.as_tensor(obs["rgb"]))
    assert torch.all(sample.dones == 1) and torch.all(sample.rewards == 1)
    with pytest.raises(ValueError, match="one-step"):
        buffer.add(batched, batched, action, np.array([0.0]), np.array([False]), [{}])


@pytest.mark.parametrize(
    "field, value",
    [
        ("algo", "dqn"),
        ("reward", "shaped"),
        ("vec", "fork"),
        ("split", "val"),
        ("critic", ""),
        ("steps", 0),
        ("steps", True),
        ("n_envs", 0),
        ("seed", -1),
        ("learning_rate", 0.0),
        ("learning_rate", float("nan")),
        ("gamma", 1.5),
        ("ppo_batch_size", 1),
        ("sac_buffer_size", 0),
        ("sac_learning_starts", -1),
        ("ppo_ent_coef", -0.1),
    ],
)
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        RLConfig(**{field: value})


def test_config_round_trip_and_rollout_check():
    config = RLConfig(algo="sac", reward="critic", steps=10)
    assert RLConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown"):
        RLConfig.from_dict({**config.to_dict(), "batch": 3})
    with pytest.raises(ValueError, match="ppo_n_steps \\* n_envs"):
        RLConfig(ppo_n_steps=1, n_envs=1)


def test_load_errors_are_clear(ppo_run, tmp_path, env):
    with pytest.raises(FileNotFoundError, match="no run folder or model file"):
        load_policy(tmp_path / "nothing")
    other = tmp_path / "other"
    shutil.copytree(ppo_run, other)
    run = json.loads((other / "config.json").read_text())
    run["config"]["algo"] = "sac"
    (other / "config.json").write_text(json.dumps(run))
    with pytest.raises(ValueError, match="says algo 'sac'.*PPO"):
        load_policy(other)
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a stable-baselines3 model"):
        load_policy(tmp_path / "junk.zip")
    policy = load_policy(ppo_run)
    obs = _observations(env, 1)[0]
    with pytest.raises(ValueError, match="one observation"):
        policy.act({k: v[None] for k, v in obs.items()})
    with pytest.raises(ValueError, match="lacks"):
        policy.act({"rgb": obs["rgb"]})


def test_train_refuses_a_used_folder_and_resumes_it(ppo_run, tmp_path):
    config = RLConfig(algo="ppo", steps=128, **TINY)
    with pytest.raises(FileExistsError, match="resume"):
        train(config, ppo_run, progress=False)
    with pytest.raises(ValueError, match="learning_rate"):
        train(RLConfig(**{**config.to_dict(), "learning_rate": 1e-3}), ppo_run, resume=True)
    stamp = (ppo_run / "model.zip").stat().st_mtime_ns
    train(config, ppo_run, progress=False, resume=True)  # complete: nothing to do
    assert (ppo_run / "model.zip").stat().st_mtime_ns == stamp
    killed = tmp_path / "killed"  # as a run killed after its first checkpoint leaves it
    shutil.copytree(ppo_run, killed)
    (killed / "model.zip").unlink()
    record = {"format": "vrgrasp-rl", "config": config.to_dict(), "status": "running"}
    (killed / "config.json").write_text(json.dumps(record))
    with pytest.raises(FileNotFoundError, match="not finished"):
        load_policy(killed)
    train(RLConfig(**{**config.to_dict(), "steps": 192}), killed, progress=False, resume=True)
    run = json.loads((killed / "config.json").read_text())
    assert run["timesteps"] == 192 and run["resumed_from"] == 64 and run["episodes"] == 128
    assert load_policy(killed).model._n_updates == 12  # 4 from the checkpoint, 8 since
    assert (killed / "checkpoints" / "model_128_steps.zip").is_file()


def test_cli_train_then_eval(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["rl", "train", "--steps", "64", "--n-envs", "1", "--vec", "dummy", "--quiet"]
    assert main([*args, "--out", str(out), "--seed", "1"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    summary = json.loads("\n".join(printed[:-1]))
    assert summary["timesteps"] == 64 and summary["model"] == str(out / "model.zip")
    assert printed[-1].startswith("ppo-sim: 64 episodes")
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
    assert main(["rl", "eval", str(tmp_path / "missing"), "--quiet"]) == 2
    assert "no run folder or model file" in capsys.readouterr().err
