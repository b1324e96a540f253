import numpy as np
import pytest
import torch

from critic import grid


@pytest.fixture(scope="module")
def env():
    import gymnasium as gym

    e = gym.make("VRGrasp-v0")
    yield e
    e.close()


@pytest.mark.parametrize("elevation", [15, 30, 45, 60])
def test_placement_found_from_the_observation(env, elevation):
    for seed in range(3):
        obs, info = env.reset(seed=seed, options={"object": "mug_00", "elevation": elevation})
        found = grid.placement_from_view(obs["view_matrix"])
        assert np.abs(found - info["placement_point"]).max() < 1e-5  # float32 matrices


def test_placement_holds_for_other_camera_distances():
    from grasp_env.camera import CameraConfig, camera_matrices, make_viewpoint

    config = CameraConfig(distance=0.8)
    placement = np.array([0.02, -0.03, 0.0])
    for elevation in (15, 60):
        view, _ = camera_matrices(make_viewpoint(placement, config, elevation, 123.0), config)
        assert np.allclose(grid.placement_from_view(view), placement, atol=1e-5)


def test_batched_placement_matches_single():
    from grasp_env.camera import CameraConfig, camera_matrices, make_viewpoint

    config = CameraConfig()
    views = [
        camera_matrices(make_viewpoint(np.array([x, 0.01, 0]), config, 30, 40 * x), config)[0]
        for x in (-0.02, 0.0, 0.03)
    ]
    batched = grid.placement_from_view(np.stack(views))
    assert batched.shape == (3, 3)
    assert np.allclose(batched[:, 0], [-0.02, 0.0, 0.03], atol=1e-5)


def test_horizontal_camera_is_rejected():
    view = np.eye(4).T.reshape(16)  # looks along -z of the world: fine
    assert grid.placement_from_view(view).shape == (3,)
    side = np.array([[0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1.0]])
    with pytest.raises(ValueError, match="parallel to the table"):
        grid.placement_from_view(side.T.reshape(16))


def test_grid_geometry():
    placement = np.array([0.01, -0.02, 0.0])
    lower = grid.grid_lower(placement)
    assert np.allclose(lower, [0.01 - 0.16, -0.02 - 0.16, -0.01])
    centres = grid.voxel_centers(placement)
    assert centres.shape == (32, 32, 32, 3)
    assert np.allclose(centres[0, 0, 0], lower + 0.005)
    assert np.allclose(centres[31, 31, 31], lower + 0.315)
    # the tallest bottle (28.8 cm) fits above the table with the 1 cm margin below it
    assert lower[2] + grid.SIZE_M > 0.288


def test_sample_coords_order_and_range():
    lower = torch.tensor([[0.0, 0.0, 0.0]])
    corner = torch.tensor([[[0.32, 0.0, 0.16]]])
    c = grid.sample_coords(corner, lower)
    assert torch.allclose(c, torch.tensor([[[0.0, -1.0, 1.0]]]))  # (z, y, x)
    # grid_sample reads volume[x, y, z] at those coordinates
    vol = torch.zeros(1, 1, 32, 32, 32)
    vol[0, 0, 3, 7, 11] = 1.0
    point = torch.tensor([[[0.035, 0.075, 0.115]]])  # voxel (3, 7, 11) centre
    sampled = torch.nn.functional.grid_sample(
        vol, grid.sample_coords(point, lower).reshape(1, 1, 1, 1, 3), align_corners=False
    )
    assert float(sampled) == pytest.approx(1.0)
