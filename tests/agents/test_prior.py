"""The grasp prior: frames, carrying grasps over, the shipped file, fitting on a dataset."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from agents.geometry import ObjectCloud
from agents.prior import GraspPrior, anchor_frames, fit_prior, load_prior, shipped_prior


def test_anchor_frames_are_rotations_radial_and_up(bottle_obs):
    cloud = ObjectCloud.from_observation(bottle_obs[0])
    frames, places = anchor_frames(cloud, cloud.points[::7])
    gram = np.einsum("nji,njk->nik", frames, frames)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-9)
    np.testing.assert_allclose(frames[:, :, 2], [[0.0, 0.0, 1.0]] * len(frames))
    centre = cloud.points[:, :2].mean(axis=0)
    radial = cloud.points[::7, :2] - centre
    far = np.linalg.norm(radial, axis=1) > 0.005
    assert np.all(np.einsum("ni,ni->n", frames[far, :2, 0], radial[far]) > 0)  # x points outward
    assert places.shape == (len(frames), 2) and places.min() >= 0 and places.max() <= 1


def test_a_stored_grasp_is_carried_over_to_the_anchor_frame(bottle_obs):
    cloud = ObjectCloud.from_observation(bottle_obs[0])
    local = Rotation.from_euler("y", 0.6)
    prior = GraspPrior(
        offsets=np.array([[0.02, 0.0, 0.01]], np.float32),
        rotations=local.as_quat()[None].astype(np.float32),
        places=np.array([[0.5, 0.5]], np.float32),
    )
    rng = np.random.default_rng(0)
    poses = prior.sample(cloud, 50, rng)
    anchors = cloud.points[np.random.default_rng(0).integers(len(cloud.points), size=50)]
    frames, _ = anchor_frames(cloud, anchors)
    np.testing.assert_allclose(poses[:, :3], anchors + frames @ [0.02, 0.0, 0.01], atol=1e-8)
    expected = Rotation.from_matrix(frames) * local
    angle = (Rotation.from_quat(poses[:, 3:]).inv() * expected).magnitude()
    assert angle.max() < 1e-6
    np.testing.assert_array_equal(poses, prior.sample(cloud, 50, np.random.default_rng(0)))


def test_save_and_load_round_trip_and_corrupt_files(tmp_path):
    rng = np.random.default_rng(1)
    prior = GraspPrior(
        offsets=rng.normal(0, 0.02, (40, 3)).astype(np.float32),
        rotations=Rotation.random(40, random_state=1).as_quat().astype(np.float32),
        places=rng.random((40, 2)).astype(np.float32),
        meta={"grasps": 40},
    )
    path = prior.save(tmp_path / "p.npz")
    back = load_prior(path)
    assert len(back) == 40 and back.meta == {"grasps": 40} and back.bins == 8
    np.testing.assert_allclose(back.offsets, prior.offsets, atol=1e-4)  # float16 on disk
    np.testing.assert_allclose(np.linalg.norm(back.rotations, axis=1), 1.0, atol=1e-6)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt"):
        load_prior(path)
    with pytest.raises(FileNotFoundError, match="vrgrasp agents prior"):
        load_prior(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="offsets"):
        GraspPrior(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 2)))


def test_the_shipped_prior_holds_training_grasps_only():
    prior = shipped_prior()
    assert len(prior) == 20_000 and prior.meta["grasps_available"] > 50_000
    from grasp_env.objects import VALIDATION_OBJECTS

    assert set(prior.meta["excluded_objects"]) == set(VALIDATION_OBJECTS)
    assert np.abs(prior.offsets).max() < 0.2  # metres: near their anchors


def test_fit_prior_on_a_dataset(critic_dataset):
    prior = fit_prior(critic_dataset, max_grasps=50, exclude_objects=("mug_00",), progress=False)
    assert 0 < len(prior) <= 50 and prior.meta["units"] > 0
    assert "mug_00" in prior.meta["excluded_objects"]
    assert np.linalg.norm(prior.offsets, axis=1).max() <= 0.08 + 1e-6
    again = fit_prior(critic_dataset, max_grasps=50, exclude_objects=("mug_00",), progress=False)
    np.testing.assert_array_equal(prior.offsets, again.offsets)
