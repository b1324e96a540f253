"""load_policy runs no code from the files: crafted pickles in data or .pth, bare zips, errors."""

import base64
import io
import json
import pathlib
import pickle
import shutil
import zipfile

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3.common import save_util  # noqa: E402
from stable_baselines3.common.base_class import BaseAlgorithm  # noqa: E402

from agents.rl import RLConfig, load_policy, train  # noqa: E402

SB3_JSON_TO_DATA = save_util.json_to_data  # before any test replaces it

CONFIG = RLConfig(
    algo="ppo",
    steps=64,
    n_envs=1,
    vec="dummy",
    features_dim=32,
    checkpoint_every=64,
    algo_kwargs={"policy_kwargs": {"net_arch": [16]}},
)


class Touch:
    """Unpickling it creates ``path``: how a crafted file would run code."""

    def __init__(self, path):
        self.path = pathlib.Path(path)

    def __reduce__(self):
        return (pathlib.Path.touch, (self.path,))


def _rewrite(source, target, **members):
    """Copy a zip, replacing the named members' bytes."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            new.writestr(name, members.get(name.replace(".", "_"), old.read(name)))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rl") / "ppo"
    train(CONFIG, out, progress=False)
    return out


@pytest.fixture
def no_sb3_load(monkeypatch):
    """Fail the test if anything calls SB3's unpickling loader."""

    def refuse(*args, **kwargs):
        raise AssertionError("SB3's unpickling loader was called")

    monkeypatch.setattr(BaseAlgorithm, "load", classmethod(refuse))
    monkeypatch.setattr(save_util, "json_to_data", refuse)


def test_a_pickle_in_data_does_not_run_and_the_weights_load(run, tmp_path, env, no_sb3_load):
    marker = tmp_path / "pwned"
    data = json.loads(zipfile.ZipFile(run / "model.zip").read("data"))
    payload = base64.b64encode(pickle.dumps(Touch(marker), protocol=4)).decode()
    for key in ("observation_space", "lr_schedule", "policy_class"):
        data[key] = {":type:": "<class 'object'>", ":serialized:": payload}
    crafted = tmp_path / "crafted"
    shutil.copytree(run, crafted)
    _rewrite(run / "model.zip", crafted / "model.zip", data=json.dumps(data).encode())
    policy = load_policy(crafted)
    assert not marker.exists()
    obs, _ = env.reset(seed=0, options={"object": "mug_00"})
    np.testing.assert_array_equal(policy.act(obs), load_policy(run).act(obs))
    SB3_JSON_TO_DATA(json.dumps(data))  # the payload is live: SB3's own decoding runs it
    assert marker.exists()


def test_a_pickle_in_a_weights_file_does_not_run_and_is_refused(run, tmp_path, no_sb3_load):
    marker = tmp_path / "pwned"
    buffer = io.BytesIO()
    torch.save({"mlp_extractor.weight": Touch(marker)}, buffer)
    crafted = tmp_path / "crafted"
    shutil.copytree(run, crafted)
    _rewrite(run / "model.zip", crafted / "model.zip", policy_pth=buffer.getvalue())
    with pytest.raises(ValueError, match="not a stable-baselines3 model file"):
        load_policy(crafted)
    assert not marker.exists()
    torch.load(io.BytesIO(buffer.getvalue()), weights_only=False)  # the payload is live
    assert marker.exists()


def test_a_bare_zip_needs_its_algorithm(run, tmp_path, env):
    bare = tmp_path / "bare.zip"
    shutil.copy(run / "model.zip", bare)
    with pytest.raises(ValueError, match="no config.json beside it.*algo="):
        load_policy(bare)
    # Told only the algorithm, it is built with the defaults (features_dim 256): no fit.
    with pytest.raises(ValueError, match="do not fit a PPO"):
        load_policy(bare, algo="ppo")
    with pytest.raises(ValueError, match="do not fit a SAC|state dicts"):
        load_policy(bare, algo="sac")
    with pytest.raises(ValueError, match="algo='sac' but config.algo is 'ppo'"):
        load_policy(bare, algo="sac", config=CONFIG)
    policy = load_policy(bare, config=CONFIG)
    assert policy.run == {} and policy.model.num_timesteps == 64
    obs, _ = env.reset(seed=1, options={"object": "mug_00"})
    np.testing.assert_array_equal(policy.act(obs), load_policy(run).act(obs))


def test_load_errors_are_clear(run, tmp_path, env):
    with pytest.raises(FileNotFoundError, match="no run folder or model file"):
        load_policy(tmp_path / "nothing")
    other = tmp_path / "other"
    shutil.copytree(run, other)
    record = json.loads((other / "config.json").read_text())
    record["config"]["algo"] = "sac"
    (other / "config.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="records algorithm 'ppo' but its config says 'sac'"):
        load_policy(other)
    with pytest.raises(ValueError, match="says algo 'ppo', not 'sac'"):
        load_policy(run, algo="sac")
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a stable-baselines3 model"):
        load_policy(tmp_path / "junk.zip", algo="ppo")
    policy = load_policy(run)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="one observation"):
        policy.act({k: v[None] for k, v in obs.items()})
    with pytest.raises(ValueError, match="lacks"):
        policy.act({"rgb": obs["rgb"]})
    with pytest.raises(RuntimeError, match="no env"):
        policy.model.env.reset()


def _crafted(run, tmp_path, edit):
    """A copy of the run whose config.json ``edit(record)`` changed."""
    other = tmp_path / "crafted"
    shutil.copytree(run, other)
    record = json.loads((other / "config.json").read_text())
    edit(record)
    (other / "config.json").write_text(json.dumps(record))
    return other


def test_a_record_without_its_algorithm_or_config_is_refused(run, tmp_path):
    crafted = _crafted(run, tmp_path, lambda r: r.pop("algorithm"))
    with pytest.raises(ValueError, match="has no algorithm record"):
        load_policy(crafted)
    with pytest.raises(ValueError, match="has no algorithm record"):
        train(CONFIG, crafted, progress=False, resume=True)
    shutil.rmtree(crafted)
    crafted = _crafted(run, tmp_path, lambda r: r.pop("config"))
    with pytest.raises(ValueError, match="has no config record"):
        load_policy(crafted)


def test_an_unbounded_record_is_refused_before_anything_is_allocated(run, tmp_path):
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    crafted = _crafted(run, tmp_path, lambda r: r["config"].update(n_envs=10**9))
    with pytest.raises(ValueError, match="RLConfig.n_envs must be an int in \\[1, 64\\]"):
        load_policy(crafted)
    shutil.rmtree(crafted)

    def huge_space(record):
        record["spaces"]["observation"]["spaces"]["depth"]["shape"] = [10**6, 10**6, 1]

    crafted = _crafted(run, tmp_path, huge_space)
    with pytest.raises(ValueError, match="at most MAX_SPACE_SIZE"):
        load_policy(crafted)
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 200  # kilobytes on Linux: nothing near a buffer of 10**9 envs was made


def test_load_policy_names_the_shipped_policies_when_it_finds_nothing():
    from agents.rl import SHIPPED

    with pytest.raises(FileNotFoundError, match="not a shipped policy") as err:
        load_policy("no-such")
    assert all(name in str(err.value) for name in SHIPPED)
    for empty in ("", None):
        with pytest.raises(ValueError, match="takes a shipped policy's name"):
            load_policy(empty)


def test_a_runs_critic_is_a_shipped_name_or_a_file_inside_the_run(tmp_path):
    import dataclasses

    from agents.rl.records import run_critic

    encoder = dataclasses.replace(CONFIG, features="critic-encoder")
    run_dir = tmp_path / "run"
    (run_dir / "critics").mkdir(parents=True)
    assert run_critic(encoder, run_dir) == encoder  # "geometry-aware": shipped
    inside = dataclasses.replace(encoder, critic="critics/mine.pt")
    assert run_critic(inside, run_dir).critic == str((run_dir / "critics/mine.pt").resolve())
    absolute = dataclasses.replace(encoder, critic=str(run_dir / "critics" / "mine.pt"))
    assert run_critic(absolute, run_dir).critic == str((run_dir / "critics/mine.pt").resolve())
    for outside in ("../mine.pt", "critics/../../mine.pt", "/etc/passwd", str(tmp_path / "x.pt")):
        with pytest.raises(ValueError, match="neither a shipped critic .* nor a file inside"):
            run_critic(dataclasses.replace(encoder, critic=outside), run_dir)
        # Features that never read the critic at load leave it as recorded.
        plain = dataclasses.replace(CONFIG, reward="critic", critic=outside)
        assert run_critic(plain, run_dir) is plain
    with pytest.raises(ValueError, match="nor a file inside"):  # train refuses it up front
        train(dataclasses.replace(encoder, critic="../mine.pt"), run_dir / "new", progress=False)
    assert not (run_dir / "new").exists()


def test_load_policy_refuses_a_recorded_critic_outside_the_run(run, tmp_path):
    from agents.rl.models import model_settings
    from agents.rl.records import jsonable

    def point_outside(record):
        config = RLConfig.from_dict(
            {**record["config"], "features": "critic-encoder", "critic": "../../elsewhere.pt"}
        )
        record["config"] = config.to_dict()
        record["algorithm"]["kwargs"] = json.loads(json.dumps(jsonable(model_settings(config))))

    with pytest.raises(ValueError, match="'../../elsewhere.pt', which is neither a shipped"):
        load_policy(_crafted(run, tmp_path, point_outside))
