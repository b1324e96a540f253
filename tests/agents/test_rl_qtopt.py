"""agents.rl.qtopt: the design decoding, the Q-network's points, CEM, and a tiny QT-Opt run."""

import hashlib
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from scipy.spatial.transform import Rotation  # noqa: E402

from agents.rl import GraspFeatures, RLConfig, load_policy, make_env, train  # noqa: E402
from agents.rl.qtopt import (  # noqa: E402
    CEMSearch,
    GraspQNetwork,
    QTOpt,
    cem_actions,
    gripper_points,
    local_pose,
)

TINY = {
    "algo": "qtopt",
    "n_envs": 1,
    "vec": "dummy",
    "checkpoint_every": 48,
    "design": "top-down",
    "observation": "heightmap",
    "algo_kwargs": {
        "learning_starts": 16,
        "batch_size": 8,
        "buffer_size": 64,
        "policy_kwargs": {"hidden": 16, "cem_samples": 8, "cem_iterations": 2, "cem_elites": 2},
    },
}


def design_wrapper(env):
    while not hasattr(env, "pose"):
        env = env.env
    return env


@pytest.mark.parametrize("design, size", [("top-down", 4), ("object-centric", 6)])
def test_local_pose_is_the_pose_the_design_tries(design, size):
    env = make_env(RLConfig(**{**TINY, "design": design}), split="test")
    obs, _ = env.reset(seed=3, options={"object": "mug_01"})
    wrapper = design_wrapper(env)
    visible = wrapper.visible
    actions = np.random.default_rng(0).uniform(-1, 1, size=(25, size))
    scale = torch.as_tensor(obs["scale"], dtype=torch.float64)
    position, rotation = local_pose(design, torch.as_tensor(actions), scale)
    for k, action in enumerate(actions):
        world_position, quaternion = wrapper.pose(action)
        expected = visible.centroid + visible.frame @ [*position[k, :2].tolist(), 0.0]
        expected[2] = position[k, 2].item()
        # float32 scale in the observation: micrometres
        np.testing.assert_allclose(expected, world_position, atol=1e-6)
        np.testing.assert_allclose(
            visible.frame @ rotation[k].numpy(),
            Rotation.from_quat(quaternion).as_matrix(),
            atol=1e-6,
        )
    env.close()


def test_gripper_points_put_the_pads_an_opening_apart_and_the_tips_over_the_table():
    scale = torch.tensor([0.06, 0.028, 0.10, 0.11, 0.05], dtype=torch.float64)
    lowest = torch.tensor([[0.0, 0.0, -1.0, 0.0]], dtype=torch.float64)  # yaw 0: closing along x
    points = gripper_points("top-down", lowest, scale)[0]
    assert points.shape == (15, 3)
    pads = points[:6]
    np.testing.assert_allclose(pads[:3, 0].numpy(), -0.055)
    np.testing.assert_allclose(pads[3:, 0].numpy(), 0.055)
    assert pads[:, 2].min().item() == pytest.approx(0.003)  # the tips: L/2 + 3 mm - L/2
    assert points[-3:, 2].min().item() > pads[:, 2].max().item()  # the palm above the fingers
    half_turn = torch.tensor([[0.0, 0.0, -1.0, 1.0]], dtype=torch.float64)  # yaw pi/2
    turned = gripper_points("top-down", half_turn, scale)[0]
    np.testing.assert_allclose(turned[:3, 1].numpy(), -0.055, atol=1e-12)


class Bowl:
    """A stand-in network whose logit peaks at one action."""

    target = torch.tensor([0.3, -0.5, 0.7, -0.2])

    def score(self, encoding, candidates):
        return -((candidates - self.target) ** 2).sum(-1)


def test_cem_climbs_to_the_best_action_and_repeats_with_a_seed():
    encoding = type("E", (), {"context": torch.zeros(3, 1)})()
    search = CEMSearch(samples=64, iterations=5, elites=6)
    best, logit = cem_actions(Bowl(), encoding, 4, search, torch.Generator().manual_seed(0))
    assert best.shape == (3, 4) and logit.shape == (3,)
    assert (best - Bowl.target).abs().max().item() < 0.1
    again, _ = cem_actions(Bowl(), encoding, 4, search, torch.Generator().manual_seed(0))
    assert torch.equal(best, again)
    one_round, _ = cem_actions(
        Bowl(), encoding, 4, CEMSearch(64, 1, 6), torch.Generator().manual_seed(0)
    )
    assert (logit >= Bowl().score(None, one_round)).all()  # later rounds only improve


def test_network_scores_every_candidate_of_every_observation():
    env = make_env(RLConfig(**TINY), split="test")
    observations = [env.reset(seed=s)[0] for s in range(2)]
    env.close()
    batch = {k: torch.as_tensor(np.stack([o[k] for o in observations])) for k in observations[0]}
    net = GraspQNetwork("top-down", hidden=16)
    encoding = net.encode(batch)
    assert encoding.features.shape == (2, 32, 16, 16)
    logits = net.score(encoding, torch.rand(2, 5, 4) * 2 - 1)
    assert logits.shape == (2, 5) and torch.isfinite(logits).all()
    one = net(batch, torch.zeros(2, 4))
    torch.testing.assert_close(one, net.score(encoding, torch.zeros(2, 1, 4))[:, 0])
    with pytest.raises(ValueError, match="design must be one of"):
        GraspQNetwork("full")


def test_config_refuses_what_qtopt_cannot_read():
    with pytest.raises(ValueError, match="qtopt takes design"):
        RLConfig(algo="qtopt", observation="heightmap")
    with pytest.raises(ValueError, match="qtopt takes observation"):
        RLConfig(algo="qtopt", design="top-down", observation="compact")
    with pytest.raises(ValueError, match="heightmap' needs design"):
        RLConfig(observation="heightmap")
    with pytest.raises(ValueError, match="gamma must be 0"):
        RLConfig(**{**TINY, "algo_kwargs": {"gamma": 0.9}})
    with pytest.raises(ValueError, match="gamma must be 0"):
        QTOpt("MultiInputPolicy", None, gamma=0.9)


def _weights_digest(path):
    policy = load_policy(path)
    digest = hashlib.sha256()
    for name, tensor in sorted(policy.model.policy.state_dict().items()):
        digest.update(name.encode() + tensor.numpy().tobytes())
    return policy, digest.hexdigest()


def test_a_tiny_run_trains_saves_loads_and_repeats(tmp_path):
    config = RLConfig(**TINY, steps=48)
    first, second = tmp_path / "a", tmp_path / "b"
    train(config, first, progress=False)
    train(config, second, progress=False)
    policy, digest = _weights_digest(first)
    assert digest == _weights_digest(second)[1]  # same seed, same weights, bit for bit
    assert policy.model.num_timesteps == 48 and policy.model._n_updates > 0
    env = policy.make_env(split="test")
    obs, _ = env.reset(seed=5)
    action = policy.act(obs)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(action, policy.act(obs))  # deterministic acting
    _, reward, terminated, _, info = env.step(action)
    assert terminated and info["design"] == "top-down" and reward in (0.0, 1.0)
    env.close()


def test_features_read_the_heightmap_for_ppo_and_sac():
    env = make_env(RLConfig(design="top-down", observation="heightmap"), split="test")
    obs, _ = env.reset(seed=0)
    space = env.observation_space
    env.close()
    extractor = GraspFeatures(space, features_dim=32)
    assert extractor.heightmap and not extractor.compact
    batch = {k: torch.as_tensor(v[None]) for k, v in obs.items()}
    image = extractor.image(batch)
    assert image.shape == (1, 3, 64, 64)
    assert image[0, 0].max().item() == pytest.approx(obs["heightmap"][..., 0].max() / 0.1)
    assert extractor(batch).shape == (1, 32)
    assert math.isfinite(extractor(batch).sum().item())


def test_ship_copies_a_run_with_its_card_and_refuses_an_unfinished_one(tmp_path):
    from agents.rl import ship
    from agents.rl.shipped import CARD_FORMAT, MAX_BYTES

    run = tmp_path / "run"
    train(RLConfig(**{**TINY, "checkpoint_every": 16}, steps=32), run, progress=False)
    summary = {
        "episodes": 4,
        "success": 0.5,
        "ci95": [0.15, 0.85],
        "outcomes": {"success": 2, "collision": 2, "empty": 0, "dropped": 0},
        "by_category": {},
    }
    folder = ship(run, "tiny-top-down", summary, "a test", out_dir=tmp_path / "policies")
    card = __import__("json").loads((folder / "card.json").read_text())
    assert card["format"] == CARD_FORMAT and card["evaluation"]["success"] == 0.5
    assert card["budget"]["episodes"] == 32 and card["config"]["algo"] == "qtopt"
    assert sum(f.stat().st_size for f in folder.iterdir()) < MAX_BYTES
    policy = load_policy(folder)
    assert policy.config.design == "top-down"
    early = ship(
        run,
        "tiny-early",
        summary,
        out_dir=tmp_path / "policies",
        model=run / "checkpoints" / "model_16_steps.zip",
    )
    card = __import__("json").loads((early / "card.json").read_text())
    assert card["budget"]["episodes"] == 16
    assert card["budget"]["model"] == "checkpoint model_16_steps.zip"
    assert card["budget"]["train_wall_s"] > 0
    assert load_policy(early).model.num_timesteps == 16
    with pytest.raises(ValueError, match="lower case"):
        ship(run, "Tiny", summary, out_dir=tmp_path / "policies")
    with pytest.raises(ValueError, match="not a finished run"):
        ship(tmp_path / "nothing", "none", summary, out_dir=tmp_path / "policies")
