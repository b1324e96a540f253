"""The observation's depth and matrices agree with the object's mesh in the world."""

import gymnasium as gym
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import grasp_env
from grasp_env.camera import backproject_depth


@pytest.mark.parametrize(
    "name, elevation", [("mug_01", 15), ("bowl_02", 30), ("teapot_00", 45), ("plate_03", 60)]
)
def test_backprojected_depth_lies_on_the_mesh(name, elevation):
    env = gym.make("VRGrasp-v0")
    obs, _ = env.reset(seed=4, options={"object": name, "elevation": elevation})
    points = backproject_depth(
        obs["depth"], obs["view_matrix"], obs["projection_matrix"], obs["mask"]
    )
    assert len(points) > 100
    position, quaternion = env.unwrapped.object_pose()
    local = Rotation.from_quat(quaternion).inv().apply(points - position)
    mesh = grasp_env.load_mesh(name)
    _, distance, _ = trimesh.proximity.closest_point(mesh, local)
    env.close()
    assert np.median(distance) < 0.002, f"median {1000 * np.median(distance):.2f} mm"
    assert np.percentile(distance, 90) < 0.006


def test_mask_matches_the_object_silhouette():
    env = gym.make("VRGrasp-v0")
    obs, _ = env.reset(seed=0, options={"object": "bottle_00", "elevation": 30})
    depth, mask = obs["depth"][..., 0], obs["mask"][..., 0].astype(bool)
    far = env.unwrapped.camera.far
    # Object pixels are nearer than the table behind them and never at the far plane.
    assert depth[mask].max() < far
    assert mask.any() and (~mask).any()
    env.close()


def test_egl_renderer_matches_tiny_renderer_geometry():
    """Where pybullet's EGL plugin loads (a GPU, or Mesa's software EGL), its depth and mask
    agree with TinyRenderer's; colours differ (the two shade differently)."""
    from grasp_env.camera import CameraConfig

    try:
        egl = gym.make("VRGrasp-v0", camera=CameraConfig(renderer="egl"))
    except RuntimeError as err:
        pytest.skip(f"EGL plugin unavailable here: {err}")
    tiny = gym.make("VRGrasp-v0")
    for elevation in (15, 60):
        a, _ = tiny.reset(seed=2, options={"object": "teapot_03", "elevation": elevation})
        b, _ = egl.reset(seed=2, options={"object": "teapot_03", "elevation": elevation})
        ma, mb = a["mask"][..., 0] > 0, b["mask"][..., 0] > 0
        assert (ma & mb).sum() / (ma | mb).sum() > 0.97
        assert np.median(np.abs(a["depth"][ma & mb] - b["depth"][ma & mb])) < 0.001
        np.testing.assert_array_equal(a["view_matrix"], b["view_matrix"])
    assert egl.unwrapped.metadata["renderer"] == "egl"
    tiny.close()
    egl.close()
