"""The projection layer against pybullet's renders, and as a differentiable layer."""

import numpy as np
import pytest
import torch

from critic import grid
from critic.camera import camera_rays
from critic.projection import _clip_to_cube, project, render_agreement, subsample
from critic.voxelize import voxelize_object


def _scene(env, name, elevation, seed=1):
    obs, info = env.reset(seed=seed, options={"object": name, "elevation": elevation})
    position, quaternion = env.unwrapped.object_pose()
    return obs, np.concatenate([position, quaternion]), info["placement_point"]


@pytest.fixture(scope="module")
def env():
    import gymnasium as gym

    e = gym.make("VRGrasp-v0")
    yield e
    e.close()


def _check_object(env, name, resolution, min_iou, max_depth_err):
    occupancy = None
    for elevation in (15, 30, 45, 60):
        obs, pose, placement = _scene(env, name, elevation)
        if occupancy is None:  # the same seed places the object the same way at every elevation
            occupancy = voxelize_object(name, pose, placement, resolution=resolution)
        iou, err = render_agreement(occupancy, obs, placement)
        assert iou >= min_iou, (name, elevation, iou)
        assert err < max_depth_err, (name, elevation, err)


@pytest.mark.parametrize("name", ["mug_03", "plate_02"])
def test_projected_true_mesh_matches_pybullet(env, name):
    """Thin-walled objects at every elevation: silhouette IoU >= 0.9, depth error < 1 cm.

    The mesh is voxelized at 64^3 (5 mm) so that the layer's geometry is tested, not the
    quantization of the critic's 1 cm grid (see the next test).
    """
    _check_object(env, name, 64, 0.9, 0.01)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bottle_05", "bowl_00", "cup_04", "sugarbowl_02", "teapot_04"])
def test_projected_true_mesh_matches_pybullet_every_category(env, name):
    _check_object(env, name, 64, 0.9, 0.01)


def test_quantization_of_the_critic_grid(env):
    """At the critic's 1 cm voxels a 4 mm wall reads ~0.4: IoU drops to ~0.85, still usable."""
    _check_object(env, "bottle_05", 32, 0.93, 0.01)
    _check_object(env, "mug_03", 32, 0.8, 0.015)


def test_rays_have_unit_optical_depth_and_pass_through_pixel_centres():
    from grasp_env.camera import (
        CameraConfig,
        cam2world_gl,
        camera_matrices,
        make_viewpoint,
        project_points,
    )

    config = CameraConfig()
    view, proj = camera_matrices(make_viewpoint(np.zeros(3), config, 30.0, 70.0), config)
    eye, direction = camera_rays(torch.tensor(view), torch.tensor(proj), 128, 128, stride=1)
    axis = -cam2world_gl(view)[:3, 2]
    assert torch.allclose(
        direction @ torch.tensor(axis, dtype=torch.float32), torch.ones(128, 128), atol=1e-5
    )
    point = (eye + 0.5 * direction[40, 90]).numpy()
    uv, depth = project_points(point[None], view, proj, 128, 128)
    assert np.allclose(uv[0], [90.5, 40.5], atol=1e-3)
    assert depth[0] == pytest.approx(0.5, abs=1e-5)


def test_subsample_lines_up_with_strided_rays():
    image = torch.arange(128 * 128).reshape(128, 128)
    assert subsample(image, 4)[1, 2] == image[4 + 2, 8 + 2]
    assert subsample(image, 4, 3)[1, 2] == image[4 + 3, 8 + 3]


def test_projection_is_batched_and_differentiable():
    from grasp_env.camera import CameraConfig, camera_matrices, make_viewpoint

    config = CameraConfig()
    mats = [
        camera_matrices(make_viewpoint(np.zeros(3), config, e, a), config)
        for e, a in ((15, 0), (60, 200), (30, 90))
    ]
    view = torch.tensor(np.stack([m[0] for m in mats]))[None].repeat(2, 1, 1)
    proj = torch.tensor(np.stack([m[1] for m in mats]))[None].repeat(2, 1, 1)
    lower = torch.tensor(grid.grid_lower(np.zeros(3))[None], dtype=torch.float32).repeat(2, 1)
    occ = torch.zeros(2, 1, 32, 32, 32)
    occ[0, 0, 12:20, 12:20, 1:10] = 1.0  # a box on the table in sample 0, nothing in sample 1
    occ.requires_grad_(True)
    sil, depth = project(occ, lower, view, proj, 128, 128, stride=4, n_samples=48)
    assert sil.shape == depth.shape == (2, 3, 32, 32)
    assert sil[0].amax() > 0.9 and sil[1].amax() == 0
    # where nothing is hit the depth is the ray's exit from the cube, beyond any object
    eye, direction = camera_rays(view[1], proj[1], 128, 128, stride=4)
    _, exit_ = _clip_to_cube(eye[:, None, None], direction, lower[1].reshape(1, 1, 1, 3))
    assert torch.allclose(depth[1], exit_, atol=1e-5)
    assert (depth[0] <= depth[1] + 1e-5).all()  # the box is hit before the rays leave the cube
    (sil.sum() + depth.sum()).backward()
    assert occ.grad[0].abs().sum() > 0


def test_projection_rejects_bad_shapes():
    lower = torch.zeros(1, 3)
    view = torch.zeros(1, 2, 16)
    with pytest.raises(ValueError, match=r"\(B, 1, X, Y, Z\)"):
        project(torch.zeros(1, 32, 32, 32), lower, view, view, 128, 128)
    with pytest.raises(ValueError, match="view_matrix"):
        project(torch.zeros(1, 1, 32, 32, 32), lower, torch.zeros(2, 16), view, 128, 128)
    with pytest.raises(ValueError, match="lower"):
        project(torch.zeros(1, 1, 32, 32, 32), torch.zeros(3), view, view, 128, 128)
