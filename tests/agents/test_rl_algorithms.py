"""Adding an algorithm is one register_algorithm call: A2C trains, records, saves and loads."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import A2C  # noqa: E402

from agents.rl import RLConfig, algorithm_names, load_policy, register_algorithm, train  # noqa: E402
from agents.rl import algorithms as registry  # noqa: E402


@pytest.fixture
def a2c(monkeypatch):
    # The registry as it was once the test ends (the entry lives for this test only).
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    return register_algorithm("a2c", A2C, {"n_steps": 8, "ent_coef": 0.0})  # the one call


def test_a_registered_algorithm_trains_records_and_loads(a2c, tmp_path, env):
    assert "a2c" in algorithm_names()
    config = RLConfig(
        algo="a2c",
        steps=32,
        n_envs=1,
        vec="dummy",
        features_dim=32,
        checkpoint_every=16,
        algo_kwargs={"policy_kwargs": {"net_arch": [16]}},
    )
    assert config.settings() == {
        "learning_rate": 3e-4,  # COMMON_KWARGS
        "gamma": 0.0,
        "n_steps": 8,
        "ent_coef": 0.0,
        "policy_kwargs": {"net_arch": [16]},
    }
    with pytest.raises(ValueError, match="a2c has no setting 'n_epochs'"):
        RLConfig(algo="a2c", algo_kwargs={"n_epochs": 4})
    train(config, tmp_path, progress=False)
    run = json.loads((tmp_path / "config.json").read_text())
    assert run["config"]["algo"] == run["algorithm"]["name"] == run["algo"] == "a2c"
    assert run["algorithm"]["class"] == "stable_baselines3.a2c.a2c.A2C"
    assert run["algorithm"]["kwargs"]["n_steps"] == 8 and run["timesteps"] == 32
    policy = load_policy(tmp_path)
    assert isinstance(policy.model, A2C) and policy.algo == "a2c"
    assert policy.model._n_updates == 4  # one per rollout of 8 steps
    checkpoint = load_policy(tmp_path / "checkpoints" / "model_16_steps.zip")
    assert checkpoint.model._n_updates == 2
    obs, _ = env.reset(seed=0, options={"object": "mug_00"})
    action = policy.act(obs)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(action, load_policy(tmp_path / "model.zip").act(obs))
    # Resuming goes on from the checkpoint through the same entry.
    train(RLConfig(**{**config.to_dict(), "steps": 48}), tmp_path, progress=False, resume=True)
    assert load_policy(tmp_path).model._n_updates == 6
