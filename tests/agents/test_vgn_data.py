"""VGN's samples from clutter-small: grasps at their voxels, labels, quarter turns."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from agents.vgn.data import VGNSample, rotate_sample, sample_views, split_units, view_sample
from agents.vgn.tsdf import VOLUME_LOWER
from grasp_env.dataset.storage import load_shard
from grasp_env.depth_noise import DepthNoise


@pytest.fixture(scope="module")
def views(clutter_small):
    return list(sample_views(clutter_small))


def test_every_view_of_every_unit_in_order(views, clutter_small):
    units = [u for u, _, _ in views]
    assert units == sorted(units) and set(units) == {0, 1, 2, 3}
    assert [v for u, _, v in views if u == units[0]] == list(
        range(len(views[0][1]["views"]["scene"]))
    )
    assert [u for u, _, _ in sample_views(clutter_small, [2])] == [2] * units.count(2)
    with pytest.raises(ValueError, match="not in"):
        list(sample_views(clutter_small, [99]))


def test_a_sample_holds_its_scenes_grasps_at_their_voxels(views):
    _, shard, view = views[0]
    sample = view_sample(shard, view)
    assert isinstance(sample, VGNSample) and sample.tsdf.shape == (40, 40, 40)
    grasps = shard["grasps"]
    rows = np.flatnonzero(grasps["scene"] == shard["views"]["scene"][view])
    assert 0 < len(sample) <= len(rows)
    centres = np.asarray(VOLUME_LOWER) + (sample.voxels + 0.5) * 0.0075
    # each label sits at the voxel of one of the scene's grasps, with its label and pose
    poses = grasps["pose"][rows]
    for g in range(len(sample)):
        match = np.flatnonzero(np.all(np.abs(poses[:, :3] - centres[g]) <= 0.00375 + 1e-9, axis=1))
        assert match.size
        assert np.any(
            np.all(np.isclose(poses[match, 3:], sample.quaternions[g], atol=1e-6), axis=1)
        )
    assert sample.success.dtype == bool and set(np.unique(sample.success)) <= {False, True}
    assert (
        sample.success.sum()
        == grasps["success"][rows][
            np.all(
                (poses[:, :3] >= VOLUME_LOWER) & (poses[:, :3] < np.asarray(VOLUME_LOWER) + 0.3),
                axis=1,
            )
        ].sum()
    )
    assert np.all(sample.widths >= 0)


def test_noise_changes_the_tsdf_and_is_seeded(views):
    _, shard, view = views[0]
    clean = view_sample(shard, view)
    a = view_sample(shard, view, DepthNoise(), np.random.default_rng(0))
    b = view_sample(shard, view, DepthNoise(), np.random.default_rng(0))
    assert np.array_equal(a.tsdf, b.tsdf) and not np.array_equal(a.tsdf, clean.tsdf)
    assert np.array_equal(a.voxels, clean.voxels)
    with pytest.raises(ValueError, match="rng"):
        view_sample(shard, view, DepthNoise())
    with pytest.raises(ValueError, match="out of range"):
        view_sample(shard, 10**6)


def test_a_quarter_turn_turns_the_volume_the_voxels_and_the_poses_together(views):
    _, shard, view = views[0]
    sample = view_sample(shard, view)
    turned = rotate_sample(sample, 1)
    centre = lambda voxels: np.asarray(VOLUME_LOWER) + (voxels + 0.5) * 0.0075  # noqa: E731
    turn = Rotation.from_euler("z", 90, degrees=True)
    assert np.allclose(centre(turned.voxels), turn.apply(centre(sample.voxels)))
    assert np.allclose(
        np.abs(
            np.sum(
                turned.quaternions * (turn * Rotation.from_quat(sample.quaternions)).as_quat(),
                axis=1,
            )
        ),
        1.0,
        atol=1e-6,
    )
    i, j, k = sample.voxels.T
    ti, tj, tk = turned.voxels.T
    assert np.array_equal(turned.tsdf[ti, tj, tk], sample.tsdf[i, j, k])
    assert np.array_equal(turned.success, sample.success)
    back = rotate_sample(rotate_sample(turned, 2), 1)  # four quarter turns in all
    assert np.array_equal(back.tsdf, sample.tsdf) and np.array_equal(back.voxels, sample.voxels)
    assert rotate_sample(sample, 4) is sample


def test_units_split_by_id():
    train, validation = split_units(range(25))
    assert validation == [9, 19] and len(train) == 23 and not set(train) & set(validation)
    with pytest.raises(ValueError, match="at least 2"):
        split_units(range(5), every=1)


def test_a_single_object_shard_is_refused(critic_dataset):
    path = sorted((critic_dataset / "shards").glob("*.h5"))[0]
    with pytest.raises(ValueError, match="not a clutter shard"):
        view_sample(load_shard(path), 0)
