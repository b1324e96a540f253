"""Reading grasps off VGN's volumes: the surface mask, the threshold, suppression, the order."""

import numpy as np
import pytest

from agents.vgn.readout import ReadoutConfig, near_surface, read_grasps
from agents.vgn.tsdf import fuse_tsdf
from grasp_env.camera import look_at_view_matrix, perspective_projection_matrix


@pytest.fixture(scope="module")
def table():
    """A TSDF of a bare table seen straight down from 80 cm."""
    view = look_at_view_matrix(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    proj = perspective_projection_matrix(fov_deg=60.0, aspect=1.0, near=0.1, far=2.0)
    return fuse_tsdf(np.full((128, 128), 0.8, dtype=np.float32), view, proj)


def _volumes(tsdf, peaks):
    """Quality zero but at `peaks` {(i, j, k): q}; each voxel's rotation encodes its index."""
    r = tsdf.resolution
    quality = np.zeros((r, r, r))
    for index, q in peaks.items():
        quality[index] = q
    rotation = np.zeros((4, r, r, r))
    rotation[3] = 1.0  # identity everywhere
    rotation[:, 10, 20, 2] = [0.0, 0.0, np.sin(0.3), np.cos(0.3)]
    return quality, rotation, np.full((r, r, r), 0.05)


def test_only_voxels_near_the_seen_surface_may_hold_a_grasp(table):
    mask = near_surface(table, ReadoutConfig(surface_dilation=0))
    heights = table.lower[2] + (np.arange(40) + 0.5) * table.voxel_size
    seen_band = (heights > -table.truncation) & (heights < 0.5 * table.truncation)
    assert np.array_equal(mask[20, 20], seen_band & (heights >= 0.0))
    dilated = near_surface(table, ReadoutConfig(surface_dilation=2))
    assert dilated.sum() > mask.sum() and np.all(dilated[mask])


def test_the_best_grasps_come_first_with_their_voxels_pose(table):
    # k = 2: the voxel centred 3.75 mm above the table; k = 30: open air, masked out
    peaks = {(10, 20, 2): 1.0, (30, 5, 2): 0.95, (20, 20, 30): 1.0}
    quality, rotation, width = _volumes(table, peaks)
    grasps = read_grasps(quality, rotation, width, table, ReadoutConfig(smoothing_sigma=0.0))
    assert len(grasps) == 2
    assert np.array_equal(grasps.voxels, [[10, 20, 2], [30, 5, 2]])
    assert np.allclose(grasps.scores, [1.0, 0.95])
    assert np.allclose(grasps.positions[0], table.lower + (np.array([10, 20, 2]) + 0.5) * 0.0075)
    assert np.allclose(grasps.quaternions[0], [0.0, 0.0, np.sin(0.3), np.cos(0.3)])
    assert np.allclose(grasps.widths, 0.05) and grasps.poses().shape == (2, 7)


def test_the_threshold_and_suppression(table):
    peaks = {(10, 20, 2): 1.0, (11, 20, 2): 0.99, (30, 5, 2): 0.5}
    quality, rotation, width = _volumes(table, peaks)
    config = ReadoutConfig(smoothing_sigma=0.0, threshold=0.9)
    grasps = read_grasps(quality, rotation, width, table, config)
    assert np.array_equal(grasps.voxels, [[10, 20, 2]])  # its neighbour suppressed, 0.5 below
    none = read_grasps(quality * 0.5, rotation, width, table, config)
    assert len(none) == 0 and none.poses().shape == (0, 7)


def test_smoothing_spreads_a_lone_voxel(table):
    quality, rotation, width = _volumes(table, {(10, 20, 2): 1.0})
    grasps = read_grasps(quality, rotation, width, table, ReadoutConfig(threshold=0.0))
    assert len(grasps) == 1 and grasps.scores[0] < 0.2  # a single voxel is not a region


@pytest.mark.parametrize(
    "bad",
    [
        {"threshold": 1.5},
        {"smoothing_sigma": -1.0},
        {"surface_band": -1.0},
        {"suppression": 0},
        {"max_grasps": 0},
    ],
)
def test_bad_configs_are_refused(bad):
    with pytest.raises(ValueError):
        ReadoutConfig(**bad)


def test_volumes_of_the_wrong_shape_are_refused(table):
    quality, rotation, width = _volumes(table, {})
    with pytest.raises(ValueError, match="volumes must be"):
        read_grasps(quality[:-1], rotation, width, table)
