"""RLConfig and the algorithm registry: settings per algorithm, overrides, checks, old configs."""

import json
import pickle

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC  # noqa: E402

from agents.rl import (  # noqa: E402
    COMMON_KWARGS,
    OneStepReplayBuffer,
    RLConfig,
    algorithm_names,
    get_algorithm,
    register_algorithm,
)
from vrgrasp.rl_cli import parse_settings  # noqa: E402


def test_each_algorithm_has_its_own_settings_on_top_of_the_common_ones():
    assert algorithm_names()[:2] == ("ppo", "sac")
    assert dict(COMMON_KWARGS) == {"learning_rate": 3e-4, "gamma": 0.0}
    # The numbers the flat RLConfig used to hold (ppo_* and sac_* fields).
    assert RLConfig(algo="ppo").settings() == {
        "learning_rate": 3e-4,
        "gamma": 0.0,
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 4,
        "ent_coef": 0.0,
    }
    assert RLConfig(algo="sac").settings() == {
        "learning_rate": 3e-4,
        "gamma": 0.0,
        "buffer_size": 20_000,
        "learning_starts": 1_000,
        "batch_size": 64,
        "train_freq": 1,
        "gradient_steps": 1,
        "replay_buffer_class": OneStepReplayBuffer,
    }
    assert get_algorithm("ppo").cls is PPO and get_algorithm("sac").cls is SAC


def test_overrides_replace_settings_and_merge_policy_kwargs():
    config = RLConfig(
        algo="ppo",
        algo_kwargs={"n_steps": 128, "learning_rate": 1e-3, "policy_kwargs": {"net_arch": [16]}},
    )
    settings = config.settings()
    assert settings["n_steps"] == 128 and settings["learning_rate"] == 1e-3
    assert settings["batch_size"] == 64  # untouched
    assert settings["policy_kwargs"] == {"net_arch": [16]}
    # SB3 settings that the entry does not list are allowed too (any constructor argument).
    assert RLConfig(algo="ppo", algo_kwargs={"clip_range": 0.1}).settings()["clip_range"] == 0.1
    assert RLConfig(algo="sac", algo_kwargs={"ent_coef": "auto_0.1"}).settings()["ent_coef"]


def test_an_unknown_setting_is_named_with_the_allowed_ones():
    with pytest.raises(ValueError, match="ppo has no setting 'n_step'; allowed: .*n_steps") as err:
        RLConfig(algo="ppo", algo_kwargs={"n_step": 32})
    assert "batch_size" in str(err.value) and "clip_range" in str(err.value)
    with pytest.raises(ValueError, match="sac has no setting 'n_epochs'"):
        RLConfig(algo="sac", algo_kwargs={"n_epochs": 3})  # a PPO setting
    for reserved in ("seed", "env", "device", "policy", "tensorboard_log"):
        with pytest.raises(ValueError, match=f"no setting '{reserved}'"):
            RLConfig(algo_kwargs={reserved: 1})  # the run sets these itself


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"algo": "dqn"}, "RLConfig.algo must be one of \\('ppo', 'sac'"),
        ({"reward": "shaped"}, "RLConfig.reward"),
        ({"vec": "fork"}, "RLConfig.vec"),
        ({"split": "val"}, "RLConfig.split"),
        ({"critic": ""}, "RLConfig.critic"),
        ({"steps": 0}, "RLConfig.steps must be an int in \\[1, 100_000_000\\], got 0"),
        ({"steps": True}, "RLConfig.steps"),
        ({"n_envs": 0}, "RLConfig.n_envs"),
        ({"seed": -1}, "RLConfig.seed must be an int >= 0"),
        ({"features_dim": 2.5}, "RLConfig.features_dim"),
        ({"features": "resnet"}, "RLConfig.features must be one of \\('grasp', 'critic-encoder'"),
        (
            {"features": "critic-encoder", "design": "top-down", "observation": "heightmap"},
            "'critic-encoder' reads the full observation",
        ),
        ({"algo_kwargs": {"learning_rate": 0.0}}, "learning_rate must be a number in \\(0.0, 1.0]"),
        ({"algo_kwargs": {"learning_rate": float("nan")}}, "JSON values"),
        ({"algo_kwargs": {"gamma": 1.5}}, "gamma"),
        ({"algo_kwargs": {"batch_size": 1}}, "ppo setting batch_size must be an int >= 2"),
        ({"algo_kwargs": {"n_steps": 0}}, "n_steps"),
        ({"algo_kwargs": {"ent_coef": -0.1}}, "ent_coef"),
        ({"algo": "sac", "algo_kwargs": {"buffer_size": 0}}, "sac setting buffer_size"),
        ({"algo": "sac", "algo_kwargs": {"learning_starts": -1}}, "learning_starts"),
        ({"algo": "sac", "algo_kwargs": {"train_freq": [4, "epoch"]}}, "train_freq"),
        ({"algo_kwargs": {"policy_kwargs": {"normalize_images": True}}}, "features_dim"),
        ({"algo_kwargs": {"n_steps": 1}, "n_envs": 1}, "n_steps \\* n_envs > 1, got 1 \\* 1"),
        ({"algo_kwargs": {"replay_buffer_class": OneStepReplayBuffer}}, "JSON values"),
        ({"algo_kwargs": ["n_steps", 3]}, "dict with str keys"),
        ({"design": "clutter-object-centric"}, "takes observation \\('heightmap',\\)"),
        (
            {"design": "clutter-object-centric", "observation": "heightmap", "reward": "critic"},
            "takes reward \\('sim',\\)",
        ),
        (
            {"design": "clutter-object-centric", "observation": "heightmap", "split": "all"},
            "takes split \\('train', 'training', 'test'\\)",
        ),
        ({"split": "training"}, "'training' is a clutter pool"),
        ({"init": ""}, "RLConfig.init must be a policy name or run folder"),
    ],
)
def test_config_rejects_bad_values(fields, match):
    with pytest.raises(ValueError, match=match):
        RLConfig(**fields)


def test_sac_batch_size_one_is_fine_ppo_needs_two():
    assert RLConfig(algo="sac", algo_kwargs={"batch_size": 1}).settings()["batch_size"] == 1
    assert RLConfig(algo="sac", algo_kwargs={"train_freq": [1, "episode"]}).settings()


def test_config_round_trips_through_json_and_pickle():
    config = RLConfig(
        algo="sac", reward="critic", steps=10, algo_kwargs={"train_freq": (4, "step")}
    )
    assert config.algo_kwargs == {"train_freq": [4, "step"]}  # as config.json will hold it
    data = json.loads(json.dumps(config.to_dict()))
    assert RLConfig.from_dict(data) == config
    assert pickle.loads(pickle.dumps(config)) == config
    with pytest.raises(TypeError):
        config.algo_kwargs["batch_size"] = 3  # frozen, like the rest of the config
    with pytest.raises(ValueError, match="unknown"):
        RLConfig.from_dict({**config.to_dict(), "batch": 3})


def test_config_json_from_before_algo_kwargs_still_reads():
    legacy = {  # RLConfig.to_dict() of the flat config, with two changed settings
        "algo": "ppo",
        "reward": "sim",
        "critic": "geometry-aware",
        "steps": 30000,
        "n_envs": 1,
        "vec": "dummy",
        "seed": 0,
        "split": "train",
        "learning_rate": 1e-3,
        "gamma": 0.0,
        "features_dim": 256,
        "checkpoint_every": 5000,
        "torch_threads": 1,
        "ppo_n_steps": 32,
        "ppo_batch_size": 64,
        "ppo_n_epochs": 4,
        "ppo_ent_coef": 0.0,
        "sac_buffer_size": 20000,
        "sac_learning_starts": 1000,
        "sac_batch_size": 64,
        "sac_train_freq": 1,
        "sac_gradient_steps": 1,
    }
    config = RLConfig.from_dict(legacy)
    assert config == RLConfig(
        steps=30000, n_envs=1, vec="dummy", algo_kwargs={"learning_rate": 1e-3, "n_steps": 32}
    )
    sac = RLConfig.from_dict({**legacy, "algo": "sac", "sac_batch_size": 16})
    assert sac.algo_kwargs == {"learning_rate": 1e-3, "batch_size": 16}


def test_register_refuses_bad_entries():
    with pytest.raises(ValueError, match="registered already"):
        register_algorithm("ppo", PPO)
    with pytest.raises(ValueError, match="lower case"):
        register_algorithm("My PPO", PPO)
    with pytest.raises(TypeError, match="SB3 algorithm class"):
        register_algorithm("dict", dict)
    with pytest.raises(ValueError, match="Algorithm.kwargs: ppo2 has no setting 'buffer_size'"):
        register_algorithm("ppo2", PPO, {"buffer_size": 10})
    with pytest.raises(ValueError, match="n_epochs"):
        register_algorithm("ppo2", PPO, {"n_epochs": 0})  # its own defaults are checked too
    assert "ppo2" not in algorithm_names()


def test_cli_settings_parse_as_json_else_text():
    parsed = parse_settings(
        ["n_steps=128", "ent_coef=0.01", "ent_coef=auto", 'policy_kwargs={"net_arch": [16]}']
    )
    assert parsed == {"n_steps": 128, "ent_coef": "auto", "policy_kwargs": {"net_arch": [16]}}
    assert parse_settings(None) == {}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_settings(["n_steps"])


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"n_envs": 10**9}, "RLConfig.n_envs must be an int in \\[1, 64\\], got 1000000000"),
        ({"steps": 10**12}, "RLConfig.steps must be an int in \\[1, 100_000_000\\]"),
        ({"features_dim": 10**6}, "RLConfig.features_dim must be an int in \\[1, 4_096\\]"),
        ({"torch_threads": 10**4}, "RLConfig.torch_threads"),
        ({"checkpoint_every": 10**12}, "RLConfig.checkpoint_every"),
        ({"algo": "sac", "algo_kwargs": {"buffer_size": 10**9}}, "buffer_size must be an int in"),
        (
            {
                "algo": "qtopt",
                "design": "top-down",
                "observation": "heightmap",
                "algo_kwargs": {"buffer_size": 10**9},
            },
            "qtopt setting buffer_size",
        ),
        ({"algo_kwargs": {"batch_size": 10**9}}, "batch_size must be an int in \\[1, 65_536\\]"),
        ({"algo_kwargs": {"n_steps": 10**9}}, "n_steps must be an int in \\[1, 1_000_000\\]"),
        ({"algo_kwargs": {"n_steps": 100_000}, "n_envs": 64}, "n_steps \\* n_envs must be at most"),
        ({"algo_kwargs": {"n_epochs": 10**9}}, "n_epochs"),
        ({"algo": "sac", "algo_kwargs": {"gradient_steps": 10**9}}, "gradient_steps"),
        ({"algo": "sac", "algo_kwargs": {"learning_starts": 10**12}}, "learning_starts"),
        ({"algo_kwargs": {"policy_kwargs": {"net_arch": [10**9]}}}, "layer width"),
        ({"algo_kwargs": {"policy_kwargs": {"net_arch": {"pi": [16] * 100}}}}, "at most 16"),
        ({"algo_kwargs": {"policy_kwargs": {"net_arch": "big"}}}, "list of at most"),
        (
            {"algo": "sac", "algo_kwargs": {"replay_buffer_class": "agents.rl.buffers.X"}},
            "replay_buffer_class must be None or a subclass of SB3's ReplayBuffer",
        ),
        ({"algo_kwargs": {"rollout_buffer_class": "x"}}, "rollout_buffer_class"),
        ({"algo": "sac", "algo_kwargs": {"action_noise": 0.1}}, "ActionNoise"),
        ({"algo": "sac", "algo_kwargs": {"replay_buffer_kwargs": [1]}}, "must be a dict"),
    ],
)
def test_config_sizes_are_bounded_before_anything_is_allocated(fields, match):
    with pytest.raises(ValueError, match=match):
        RLConfig(**fields)
    with pytest.raises(ValueError, match=match):  # a config.json's config reads the same way
        RLConfig.from_dict({**RLConfig().to_dict(), **fields})


def test_the_bounds_are_named_constants_and_the_largest_values_pass():
    from agents.rl.algorithms import MAX_BATCH_SIZE, MAX_BUFFER_SIZE
    from agents.rl.config import MAX_N_ENVS, MAX_STEPS

    assert (MAX_N_ENVS, MAX_STEPS, MAX_BUFFER_SIZE, MAX_BATCH_SIZE) == (
        64,
        100_000_000,
        1_000_000,
        65_536,
    )
    config = RLConfig(
        algo="sac",
        n_envs=MAX_N_ENVS,
        steps=MAX_STEPS,
        algo_kwargs={"buffer_size": MAX_BUFFER_SIZE, "batch_size": MAX_BATCH_SIZE},
    )
    assert config.settings()["buffer_size"] == MAX_BUFFER_SIZE


def test_the_rl_default_critic_is_the_named_reward_critic():
    import critic
    from agents.rl import REWARD_CRITIC

    assert RLConfig().critic == REWARD_CRITIC == "geometry-aware"
    assert REWARD_CRITIC in critic.SHIPPED
    for name in ("ppo-object-centric", "qtopt-object-centric", "qtopt-top-down"):
        from agents.rl.shipped import shipped_path

        record = json.loads((shipped_path(name) / "config.json").read_text())
        assert record["config"]["critic"] == REWARD_CRITIC  # what the records were made with
