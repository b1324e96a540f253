"""agents.rl on the action designs and the compact observation: config, features, runs, eval."""

import json

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from agents.evaluation import episode_set, run_episodes, summarize  # noqa: E402
from agents.rl import (  # noqa: E402
    GraspFeatures,
    RandomPolicy,
    RLConfig,
    load_policy,
    make_env,
    train,
)
from agents.rl.training import env_spaces  # noqa: E402
from vrgrasp.cli import main  # noqa: E402

TINY = {
    "n_envs": 1,
    "vec": "dummy",
    "checkpoint_every": 64,
    "features_dim": 32,
    "algo_kwargs": {"policy_kwargs": {"net_arch": [16]}},
}


def compact_top_down(steps=64, **fields):
    return RLConfig(steps=steps, design="top-down", observation="compact", **{**TINY, **fields})


@pytest.fixture(scope="module")
def top_down_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rl") / "ppo-top-down"
    train(compact_top_down(), out, progress=False)
    return out


def test_config_names_the_design_and_keeps_old_runs_as_they_were():
    assert (RLConfig().design, RLConfig().observation) == ("full", "full")
    assert RLConfig().env_id == "VRGrasp-v0"
    assert RLConfig(design="top-down").env_id == "VRGraspTopDown-v0"
    assert RLConfig(design="object-centric").env_id == "VRGraspObjectCentric-v0"
    assert RLConfig(design="top-down", reward="critic").env_id == "VRGraspCritic-v0"
    config = compact_top_down()
    assert RLConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    old = {k: v for k, v in RLConfig().to_dict().items() if k not in ("design", "observation")}
    assert RLConfig.from_dict(old) == RLConfig()  # a config.json from before the designs
    with pytest.raises(ValueError, match="RLConfig.design must be one of \\('full'"):
        RLConfig(design="side")
    with pytest.raises(ValueError, match="RLConfig.observation"):
        RLConfig(observation="rgb")


def test_make_env_builds_each_design_and_observation():
    for design, observation, action, keys in (
        ("full", "full", 6, {"rgb", "depth", "mask", "view_matrix", "projection_matrix"}),
        ("full", "compact", 6, {"depth", "mask", "camera", "object"}),
        ("object-centric", "full", 6, {"rgb", "depth", "mask", "view_matrix", "projection_matrix"}),
        ("top-down", "compact", 4, {"depth", "mask", "camera", "object"}),
    ):
        env = make_env(RLConfig(design=design, observation=observation), split="test")
        assert env.action_space.shape == (action,)
        assert set(env.observation_space.spaces) == keys
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs) and info["split"] == "test"
        env.close()


def test_features_read_the_compact_observation_in_either_layout():
    env = make_env(compact_top_down())
    observations = [env.reset(seed=s, options={"object": "mug_00"})[0] for s in range(2)]
    space = env.observation_space
    env.close()
    batch = {k: torch.as_tensor(np.stack([o[k] for o in observations])) for k in space.spaces}
    torch.manual_seed(0)
    extractor = GraspFeatures(space, features_dim=24)
    assert extractor.compact and extractor.layouts == {"depth": "last", "mask": "last"}
    first = gym.spaces.Dict(
        {
            k: gym.spaces.Box(s.low.transpose(2, 0, 1), s.high.transpose(2, 0, 1), dtype=s.dtype)
            if s.shape == (64, 64, 1)
            else s
            for k, s in space.spaces.items()
        }
    )
    torch.manual_seed(0)
    transposed = GraspFeatures(first, features_dim=24)
    assert transposed.layouts == {"depth": "first", "mask": "first"}
    data = {k: v.permute(0, 3, 1, 2) if v.ndim == 4 else v for k, v in batch.items()}
    with torch.no_grad():
        image = extractor.image(batch)
        torch.testing.assert_close(extractor(batch), transposed(data), rtol=0, atol=0)
    assert image.shape == (2, 2, 64, 64)
    assert image[:, 0].max() == 1.0 and image[:, 0].min() > -1.0  # background at +0.25 m
    torch.testing.assert_close(image[0, 1], batch["mask"][0, ..., 0].float())
    no_mask = gym.spaces.Dict({k: s for k, s in space.spaces.items() if k != "mask"})
    assert GraspFeatures(no_mask).image(batch).shape == (2, 1, 64, 64)
    with pytest.raises(ValueError, match="lacks \\['object'\\]"):
        GraspFeatures(gym.spaces.Dict({k: s for k, s in space.spaces.items() if k != "object"}))


def test_tiny_ppo_on_compact_top_down_trains_loads_and_acts(top_down_run):
    run = json.loads((top_down_run / "config.json").read_text())
    assert run["status"] == "complete" and run["timesteps"] == 64
    assert run["config"]["design"] == "top-down" and run["config"]["observation"] == "compact"
    assert set(run["spaces"]["observation"]["spaces"]) == {"depth", "mask", "camera", "object"}
    assert run["spaces"]["action"]["shape"] == [4]
    policy = load_policy(top_down_run)
    assert policy.config == compact_top_down()
    observation, action = env_spaces(policy.config)  # what a bare model file is rebuilt on
    assert observation == policy.model.observation_space and action == policy.model.action_space
    env = policy.make_env()
    obs, _ = env.reset(seed=0, options={"object": "cup_00"})
    action = policy.act(obs)
    assert action.shape == (4,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1)
    np.testing.assert_array_equal(action, policy.act(obs))
    with pytest.raises(ValueError, match="lacks.*design 'top-down'"):
        policy.act({"depth": obs["depth"]})
    with pytest.raises(ValueError, match="one observation"):
        policy.act({k: v[None] for k, v in obs.items()})
    env.close()


def test_same_config_same_run(top_down_run, tmp_path):
    again = tmp_path / "again"
    train(compact_top_down(), again, progress=False)
    a, b = (load_policy(p).model.policy.state_dict() for p in (top_down_run, again))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_episodes_step_the_design_env_and_record_the_pose_tried():
    episodes = episode_set("test", 4, seed=0)
    env = make_env(RLConfig(design="top-down"))
    results = run_episodes(env, RandomPolicy(env.action_space), episodes, progress=False)
    again = run_episodes(env, RandomPolicy(env.action_space), episodes, progress=False)
    env.close()
    assert [r.episode for r in results] == list(episodes)
    rows = [
        [{k: v for k, v in r.to_dict().items() if k != "plan_s"} for r in x]
        for x in (results, again)
    ]
    assert rows[0] == rows[1]  # seeded per episode
    for r in results:
        assert r.pose[2] > 0.025  # top-down: the fingertips above the table
        assert abs(np.linalg.norm(r.pose[3:]) - 1) < 1e-6
    assert summarize(results)["episodes"] == 4
    # On VRGrasp-v0 an act policy's recorded pose is its action's pose.
    full = gym.make("VRGrasp-v0")
    policy = RandomPolicy(full.action_space)
    results = run_episodes(full, policy, episodes[:2], progress=False)
    policy.reseed(episodes[1].seed)
    e = episodes[1]
    full.reset(seed=e.seed, options={"object": e.object, "elevation": e.elevation_deg})
    position, _ = full.unwrapped.action_to_pose(policy.act(None))
    np.testing.assert_allclose(results[1].pose[:3], position, atol=1e-6)
    full.close()
    with pytest.raises(TypeError, match="act"):
        run_episodes(full, object(), episodes)


def test_cli_trains_and_evaluates_a_design(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["rl", "train", "--steps", "32", "--n-envs", "1", "--vec", "dummy", "--quiet"]
    args += ["--design", "top-down", "--observation", "compact", "--set", "n_steps=32"]
    args += ["--set", "batch_size=32", "--out", str(out)]
    assert main(args) == 0
    assert (
        capsys.readouterr()
        .out.strip()
        .splitlines()[-1]
        .startswith("ppo-sim-top-down-compact: 32 episodes")
    )
    assert main(["rl", "eval", str(out), "--episodes", "3", "--quiet"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    report = json.loads("\n".join(printed[:-1]))
    assert (report["design"], report["observation"], report["episodes"]) == (
        "top-down",
        "compact",
        3,
    )
    assert sum(report["outcomes"].values()) == 3


def test_benchmark_reports_every_design_and_a_trained_run(top_down_run, tmp_path, capsys):
    import importlib.util
    import pathlib
    import sys

    root = pathlib.Path(__file__).resolve().parents[2]
    folder = root / "experiments"  # a study's driver (experiments/MOVED.md)
    paths = list(sys.path)
    try:  # the script puts benchmarks/ on sys.path for its shared helpers
        spec = importlib.util.spec_from_file_location("bench_rl_designs", folder / "rl_designs.py")
        bench = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(bench)
    finally:
        sys.path[:] = paths
    out = tmp_path / "rl_designs.json"
    argv = ["--episodes", "2", "--timing-episodes", "2", "--rounds", "1", "--quiet"]
    assert bench.main([*argv, "--rl", str(top_down_run), "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report["designs"]) == {"full", "object-centric", "top-down"}
    for row in report["designs"].values():
        assert row["random"]["episodes"] == 2 and sum(row["random"]["outcomes"].values()) == 2
        assert row["episodes_per_s"]["full"] > 0 and row["episodes_per_s"]["compact"] > 0
    assert report["designs"]["top-down"]["env_id"] == "VRGraspTopDown-v0"
    (run,) = report["trained"].values()
    assert run["timesteps"] == 64 and run["config"]["design"] == "top-down" and run["episodes"] == 2
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("rl_designs (2 novel")
