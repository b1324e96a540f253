"""The VGN planner on a clutter frame, its stop, and its file: round trip and refusals."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import grasp_env  # noqa: F401  (registers the envs)
from agents.scoring import NoGraspFound
from agents.vgn.network import VGNConfig, VGNNet
from agents.vgn.planner import VGN_FORMAT, VGNPlanner, load_vgn, save_vgn
from agents.vgn.readout import ReadoutConfig


@pytest.fixture(scope="module")
def frame():
    env = gym.make("VRGraspClutter-v0", split="kuka-test", num_objects=3)
    obs, _ = env.reset(seed=2, options={"scene": "packed"})
    env.close()
    return obs


@pytest.fixture(scope="module")
def planner():
    torch.manual_seed(0)
    return VGNPlanner(VGNNet(VGNConfig(channels=(4, 8, 8))), ReadoutConfig(threshold=0.0))


def test_a_plan_is_a_pose_in_the_volume_near_the_seen_surface(frame, planner):
    pose = planner.plan(frame)
    assert pose.shape == (7,) and np.isclose(np.linalg.norm(pose[3:]), 1.0)
    tsdf = planner.last_tsdf
    index = tsdf.index_of(pose[None, :3])[0]
    assert np.all(index >= 0)
    assert tsdf.observed[tuple(index)] or planner.readout.surface_dilation > 0
    assert planner.last_score == pytest.approx(planner.last_grasps.scores[0])
    assert np.all(np.diff(planner.last_grasps.scores) <= 0)
    again = VGNPlanner(planner.net, planner.readout).plan(frame)
    assert np.array_equal(again, pose)  # a function of the observation


def test_no_grasp_above_the_threshold_stops(frame, planner):
    strict = planner.with_readout(threshold=1.0)
    with pytest.raises(NoGraspFound, match="no grasp"):
        strict.plan(frame)
    assert strict.last_score is None and planner.readout.threshold == 0.0


def test_the_file_round_trips_byte_for_byte_in_its_plans(frame, planner, tmp_path):
    path = tmp_path / "vgn.pt"
    planner.card = {"data": "clutter-small"}
    save_vgn(planner, path)
    back = load_vgn(path)
    assert back.net.config == planner.net.config and back.readout == planner.readout
    assert back.card == {"data": "clutter-small"}
    assert np.array_equal(back.plan(frame), planner.plan(frame))


def test_files_that_are_not_vgn_files_are_refused(planner, tmp_path):
    wrong = tmp_path / "wrong.pt"
    torch.save({"format": "critic", "version": 1}, wrong)
    with pytest.raises(ValueError, match="not a VGN file"):
        load_vgn(wrong)
    shape = tmp_path / "shape.pt"
    save_vgn(planner, shape)
    data = torch.load(shape, weights_only=True)
    data["config"]["channels"] = [16, 32, 64]  # weights of another network
    torch.save(data, shape)
    with pytest.raises(ValueError, match="does not load"):
        load_vgn(shape)
    code = tmp_path / "code.pt"
    torch.save({"format": VGN_FORMAT, "payload": np.random.default_rng(0)}, code)
    with pytest.raises(ValueError, match="nothing in it ran"):
        load_vgn(code)
    with pytest.raises(FileNotFoundError):
        load_vgn(tmp_path / "missing.pt")


def test_the_shipped_file_matches_its_card_and_plans_on_a_frame(frame):
    import hashlib
    import json

    from agents.vgn.planner import SHIPPED_VGN, shipped_vgn

    card = json.loads(SHIPPED_VGN.with_suffix(".json").read_text())
    blob = SHIPPED_VGN.read_bytes()
    assert card["sha256"] == hashlib.sha256(blob).hexdigest()
    assert card["bytes"] == len(blob) <= 10_000_000  # the size cap
    planner = shipped_vgn()
    assert planner.readout.threshold == card["readout"]["threshold"] == card["threshold"]["value"]
    assert planner.card["step"] == card["step"] and card["data"]["preset"] == "clutter"
    pose = planner.plan(frame)  # three of Kuka's test objects: it finds a grasp
    assert pose.shape == (7,) and np.isclose(np.linalg.norm(pose[3:]), 1.0)
    assert planner.last_grasps.scores[0] >= planner.readout.threshold
