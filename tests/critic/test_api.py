"""The public critic: loading, scoring invariances, shapes, and every bad input."""

import numpy as np
import pytest
import torch

import critic
from critic.api import export_weights, read_card, record_metrics


@pytest.fixture(scope="module")
def observation():
    import gymnasium as gym

    env = gym.make("VRGrasp-v0")
    obs, _ = env.reset(seed=3, options={"object": "mug_00", "elevation": 30})
    env.close()
    return obs


def _poses(n, seed=0):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    position = rng.uniform([-0.08, -0.08, 0.01], [0.08, 0.08, 0.2], size=(n, 3))
    quaternion = Rotation.random(n, random_state=seed).as_quat()
    return np.concatenate([position, quaternion], axis=1)


@pytest.fixture(scope="module", params=["baseline", "ga"])
def loaded(request, trained_runs):
    return critic.load(trained_runs[request.param])


def test_scores_are_probabilities_independent_of_order_and_batching(loaded, observation):
    poses = _poses(300)
    p = loaded.score(observation, poses)
    assert p.shape == (300,) and p.dtype == np.float64
    assert ((p >= 0) & (p <= 1)).all()
    order = np.random.default_rng(1).permutation(300)
    assert np.allclose(loaded.score(observation, poses[order]), p[order], atol=1e-6)
    assert np.allclose(loaded.score(observation, poses, batch_size=7), p, atol=1e-6)
    assert loaded.score(observation, poses[:1]).shape == (1,)
    assert loaded.score(observation, np.zeros((0, 7))).shape == (0,)


def test_a_changed_observation_is_encoded_again(loaded, observation):
    poses = _poses(20)
    before = loaded.score(observation, poses)
    other = dict(observation)
    other["depth"] = observation["depth"] + 0.05
    assert not np.allclose(loaded.score(other, poses), before)
    assert np.array_equal(loaded.score(observation, poses), before)


def test_load_twice_and_export_round_trip(trained_runs, observation, tmp_path):
    poses = _poses(64)
    a = critic.load(trained_runs["ga"]).score(observation, poses)
    b = critic.load(trained_runs["ga"]).score(observation, poses)
    assert np.array_equal(a, b)
    path = export_weights(trained_runs["ga"], tmp_path / "ga.pt", recipe={"steps": 3})
    exported = critic.load(path)
    c = exported.score(observation, poses)
    assert np.array_equal(c, critic.load(path).score(observation, poses))
    assert np.abs(c - a).max() < 0.02  # float16 weights
    card = read_card(path)
    assert card["recipe"]["steps"] == 3 and card["kind"] == "geometry-aware"
    assert card["recipe"]["make"] == "make critic-weights"
    record_metrics(path, {"novel": 50.0})
    assert critic.load(path).metrics == {"novel": 50.0}


def test_predict_shape(trained_runs, observation):
    occupancy, lower = critic.load(trained_runs["ga"]).predict_shape(observation)
    assert occupancy.shape == (32, 32, 32) and occupancy.dtype == np.float32
    assert ((occupancy >= 0) & (occupancy <= 1)).all()
    assert lower.shape == (3,) and lower[2] == pytest.approx(-0.01)
    with pytest.raises(ValueError, match="no shape network"):
        critic.load(trained_runs["baseline"]).predict_shape(observation)


@pytest.mark.parametrize(
    "change, error, match",
    [
        (lambda o: o.pop("depth"), ValueError, "lacks"),
        (lambda o: o.update(rgb=o["rgb"][:64]), ValueError, r"one size.*'rgb': \(64, 128\)"),
        (lambda o: o.update(rgb=o["rgb"].astype(np.float32)), ValueError, "uint8"),
        (lambda o: o.update(depth=o["depth"].astype(np.int32)), ValueError, "float"),
        (lambda o: o.update(depth=np.full_like(o["depth"], np.nan)), ValueError, "non-finite"),
        (lambda o: o.update(view_matrix=o["view_matrix"][:12]), ValueError, "16 finite"),
        (lambda o: o.update(mask=o["mask"][:5]), ValueError, "mask"),
    ],
)
def test_bad_observations_are_refused(loaded, observation, change, error, match):
    obs = {k: np.array(v) for k, v in observation.items()}
    change(obs)
    with pytest.raises(error, match=match):
        loaded.score(obs, _poses(2))


def test_observation_must_be_a_dict(loaded):
    with pytest.raises(TypeError, match="dict"):
        loaded.score([1, 2, 3], _poses(2))


@pytest.mark.parametrize(
    "poses, match",
    [
        (np.zeros((3, 6)), r"\(N, 7\)"),
        (np.zeros((2, 3, 7)), r"\(N, 7\)"),
        (np.concatenate([np.zeros((1, 3)), [[0, 0, 0, 2.0]]], 1), "norm 2.0000"),
        (np.array([[np.nan, 0, 0, 0, 0, 0, 1.0]]), "non-finite"),
    ],
)
def test_bad_poses_are_refused(loaded, observation, poses, match):
    with pytest.raises(ValueError, match=match):
        loaded.score(observation, poses)


def test_bad_batch_size(loaded, observation):
    with pytest.raises(ValueError, match="batch_size"):
        loaded.score(observation, _poses(2), batch_size=0)


def test_bad_files_are_refused_with_their_name(trained_runs, tmp_path):
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint" * 100)
    with pytest.raises(ValueError, match="garbage.pt"):
        critic.load(garbage)
    with pytest.raises(FileNotFoundError):
        critic.load(tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="'shape' checkpoint"):
        critic.load(trained_runs["shape"])

    ckpt = torch.load(trained_runs["ga"], weights_only=False)
    other = dict(ckpt, model_config={**ckpt["model_config"], "hidden": [64]})
    torch.save(other, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="another configuration"):
        critic.load(tmp_path / "other.pt")
    old = dict(ckpt, version="0.0.1")
    torch.save(old, tmp_path / "old.pt")
    with pytest.raises(ValueError, match="0.0.1"):
        critic.load(tmp_path / "old.pt")
    for version in ("0.1.0", "0.2.0"):  # the layout has not changed since 0.1: both load
        torch.save(dict(ckpt, version=version), tmp_path / f"v{version}.pt")
        assert critic.load(tmp_path / f"v{version}.pt").meta["version"] == version


def test_damaged_weights_fail_their_checksum(trained_runs, tmp_path):
    path = export_weights(trained_runs["baseline"], tmp_path / "b.pt")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt"):
        critic.load(path)


def test_the_critic_never_imports_pybullet_and_the_world_never_imports_torch():
    import subprocess
    import sys

    code = (
        "import sys; import critic.api, critic.train, critic.evaluate, critic.voxelize; "
        "assert 'pybullet' not in sys.modules, 'critic imported pybullet'; "
        "import grasp_env, grasp_env.dataset, grasp_env.poses; import agents; "
        "print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr
    code = (
        "import sys, gymnasium as gym, grasp_env; env = gym.make('VRGrasp-v0'); "
        "env.reset(seed=0); assert 'torch' not in sys.modules, 'grasp_env imported torch'"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


class _RunsCode:
    """Pickles as a call that would create a marker file when unpickled."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        import pathlib

        return (pathlib.Path.touch, (pathlib.Path(self.marker),))


def test_loading_a_crafted_file_runs_no_code(trained_runs, tmp_path):
    from critic.data import load_scenes
    from critic.train import load_checkpoint

    marker = tmp_path / "ran"
    ckpt = torch.load(trained_runs["ga"], weights_only=True)
    evil = tmp_path / "evil.pt"
    torch.save({**ckpt, "payload": _RunsCode(marker)}, evil)
    for load in (critic.load, load_checkpoint, load_scenes):
        with pytest.raises(ValueError, match="nothing in it ran"):
            load(evil)
    assert not marker.exists()
    # the trap is real: an unrestricted load would have run it
    torch.load(evil, weights_only=False)
    assert marker.exists()


def test_checkpoints_and_cards_record_the_gripper_and_the_camera(trained_runs, tmp_path):
    from critic.train import load_checkpoint

    ckpt = load_checkpoint(trained_runs["ga"])
    assert ckpt["gripper"]["max_opening"] == 0.11 and ckpt["camera"]["width"] == 128
    assert ckpt["model_config"]["gripper"] == ckpt["gripper"]
    card = read_card(export_weights(trained_runs["ga"], tmp_path / "ga.pt"))
    assert card["gripper"] == ckpt["gripper"] and card["camera"] == ckpt["camera"]
    for name in critic.SHIPPED:
        shipped = critic.load(name)
        assert shipped.gripper.max_opening == 0.11 and shipped.camera.width == 128


def test_another_gripper_or_camera_is_named(trained_runs):
    import dataclasses
    import warnings

    from critic.api import CriticMismatchWarning
    from grasp_env.camera import CameraConfig
    from grasp_env.gripper import GripperConfig

    c = critic.load(trained_runs["ga"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert c.check_compatible(GripperConfig(), CameraConfig()) == []
        assert c.check_compatible(camera=CameraConfig(renderer="egl")) == []
    small = GripperConfig(max_opening=0.07)
    with pytest.warns(CriticMismatchWarning, match="gripper.max_opening is 0.07"):
        found = c.check_compatible(small, CameraConfig(fov_deg=60.0))
    assert len(found) == 2 and "camera.fov_deg is 60.0" in found[1]
    with pytest.raises(ValueError, match="another gripper or camera"):
        c.check_compatible(small, strict=True)

    class Env:  # what check_env reads of a VRGrasp-v0 env
        unwrapped = None

    env = Env()
    env.unwrapped = type("Base", (), {"gripper": small, "camera": CameraConfig()})()
    with pytest.raises(ValueError, match="max_opening"):
        c.check_env(env, strict=True)
    assert dataclasses.asdict(c.gripper) == dataclasses.asdict(GripperConfig())


def test_another_resolution_is_resampled_not_refused(loaded, observation):
    import gymnasium as gym

    from grasp_env.camera import CameraConfig

    env = gym.make("VRGrasp-v0", camera=CameraConfig(width=256, height=256))
    big, _ = env.reset(seed=3, options={"object": "mug_00", "elevation": 30})
    env.close()
    poses = _poses(200)
    a, b = loaded.score(observation, poses), loaded.score(big, poses)
    assert b.shape == (200,) and np.isfinite(b).all()
    assert np.mean(np.abs(a - b)) < 0.05  # the same scene, twice the pixels
    assert loaded.mismatches(camera=CameraConfig(width=256, height=256)) == [
        "camera.width is 256, the critic's is 128",
        "camera.height is 256, the critic's is 128",
    ]


def test_an_env_with_random_cameras_is_named(trained_runs):
    import gymnasium as gym

    from critic.api import CriticMismatchWarning
    from grasp_env.camera import CameraRanges

    c = critic.load(trained_runs["ga"])
    env = gym.make("VRGrasp-v0", camera_ranges=CameraRanges())
    with pytest.warns(CriticMismatchWarning, match="draws each episode's camera"):
        assert len(c.check_env(env)) == 1
    with pytest.raises(ValueError, match="draws each episode's camera"):
        c.check_env(env, strict=True)
    env.close()


def test_encode_many_then_score_encoded_equals_score_one_by_one(loaded):
    import gymnasium as gym

    env = gym.make("VRGrasp-v0")
    observations = [env.reset(seed=seed)[0] for seed in range(3)]
    env.close()
    poses = np.stack([_poses(5, seed) for seed in range(3)])  # (B=3, N=5, 7)
    one_by_one = np.stack([loaded.score(o, p) for o, p in zip(observations, poses, strict=True)])
    encoding = loaded.encode_many(observations)
    assert all(len(v) == 3 for v in encoding.values())
    batched = loaded.score_encoded(encoding, poses)
    assert batched.shape == (3, 5) and batched.dtype == np.float64
    np.testing.assert_allclose(batched, one_by_one, rtol=0, atol=1e-5)
    # Rows sliced out and put back together score as in the whole batch (float rounding aside).
    rows = {k: torch.cat([v[2:3], v[0:1]]) for k, v in encoding.items()}
    again = loaded.score_encoded(rows, poses[[2, 0]])
    np.testing.assert_allclose(again, batched[[2, 0]], rtol=0, atol=1e-7)


def test_encode_many_and_score_encoded_refuse_bad_input(loaded, observation):
    with pytest.raises(ValueError, match="at least one"):
        loaded.encode_many([])
    blank = {**observation, "mask": np.zeros_like(observation["mask"])}
    with pytest.raises(ValueError, match="observation 1: "):
        loaded.encode_many([observation, blank])
    encoding = loaded.encode_many([observation])
    with pytest.raises(ValueError, match=r"\(B, N, 7\) with B = 1"):
        loaded.score_encoded(encoding, _poses(2))  # (N, 7): no batch axis
    bad = _poses(2)[None].copy()
    bad[0, 1, 3:] *= 2.0  # not a unit quaternion
    with pytest.raises(ValueError, match="unit"):
        loaded.score_encoded(encoding, bad)


def test_the_aim_is_set_at_load_and_checked(trained_runs, observation):
    from critic.api import scoring_aim
    from critic.views import AIMS

    default = critic.load(trained_runs["ga"])
    assert default.aim == scoring_aim(default.meta) == "auto"
    poses = _poses(32)
    scores = {}
    for aim in AIMS:
        aimed = critic.load(trained_runs["ga"], aim=aim)
        assert aimed.aim == aim and repr(aimed).endswith(f"aim={aim!r})")
        scores[aim] = aimed.score(observation, poses)
        mutated = critic.load(trained_runs["ga"])
        mutated.aim = aim  # the old way still works, and agrees
        assert np.array_equal(mutated.score(observation, poses), scores[aim])
    # at the trained camera "auto" keeps the exact view placement; "content" moves it a little
    assert np.array_equal(scores["auto"], scores["view"])
    assert np.array_equal(scores["auto"], default.score(observation, poses))
    assert not np.array_equal(scores["content"], scores["view"])
    for bad in ("centre", "", 3):
        with pytest.raises(ValueError, match=r"aim must be one of \('view', 'content', 'auto'\)"):
            critic.load(trained_runs["ga"], aim=bad)
    with pytest.raises(ValueError, match="aim must be one of"):
        default.aim = "everywhere"
    assert default.aim == "auto"  # a refused aim leaves the old one


def test_a_checked_observation_scores_as_the_dict_it_was_made_from(loaded, observation):
    from grasp_env.observation import OBSERVATION_KEYS, CheckedObservation, check_observation

    checked = CheckedObservation(observation, OBSERVATION_KEYS)
    assert set(checked) == set(observation) and checked["rgb"] is observation["rgb"]
    assert check_observation(checked)["depth"] is checked.arrays["depth"]  # not checked again
    with pytest.raises(ValueError, match="read-only"):
        checked.arrays["depth"][0, 0] = 0.0
    poses = _poses(50)
    plain = loaded.score(dict(observation), poses)
    assert np.array_equal(loaded.score(checked, poses), plain)
    changed = dict(observation, depth=observation["depth"] + 0.05)  # the cache follows content
    assert not np.array_equal(loaded.score(CheckedObservation(changed), poses), plain)
    assert np.array_equal(loaded.score(checked, poses), plain)
