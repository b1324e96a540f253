"""VGN's TSDF, fused from one VRGraspClutter-v0 frame, against the scene's true geometry."""

import gymnasium as gym
import numpy as np
import pytest
import trimesh

import grasp_env  # noqa: F401  (registers the envs)
from agents.vgn.tsdf import RESOLUTION, TSDF, VOLUME_LOWER, VOLUME_SIZE, fuse_tsdf
from grasp_env.camera import look_at_view_matrix, perspective_projection_matrix
from grasp_env.objects import load_mesh


@pytest.fixture(scope="module")
def scene():
    env = gym.make("VRGraspClutter-v0")
    obs, _ = env.reset(seed=3, options={"scene": "packed", "split": "test"})
    meshes = []
    for sid, (position, quaternion) in env.unwrapped.object_poses().items():
        mesh = load_mesh(env.unwrapped.objects[sid]).copy()
        transform = np.eye(4)
        transform[:3, :3] = trimesh.transformations.quaternion_matrix(np.roll(quaternion, 1))[
            :3, :3
        ]
        transform[:3, 3] = position
        meshes.append(mesh.apply_transform(transform))
    env.close()
    return obs, trimesh.util.concatenate(meshes)


def _sample(points: np.ndarray, n: int = 1500) -> np.ndarray:
    """At most `n` of the points, drawn without replacement (the mesh queries are slow)."""
    rng = np.random.default_rng(0)
    return points[rng.choice(len(points), size=min(n, len(points)), replace=False)]


def _surface_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Distance to the nearest true surface: the objects' or the table plane (z = 0)."""
    _, to_objects, _ = trimesh.proximity.closest_point(mesh, points)
    return np.minimum(to_objects, np.abs(points[:, 2]))


def test_the_volume_spans_the_workspace_in_vgns_voxels(scene):
    obs, _ = scene
    tsdf = fuse_tsdf(obs["depth"], obs["view_matrix"], obs["projection_matrix"])
    assert isinstance(tsdf, TSDF)
    assert tsdf.values.shape == tsdf.observed.shape == (RESOLUTION,) * 3
    assert tsdf.values.dtype == np.float32 and tsdf.resolution == 40
    assert tsdf.voxel_size == pytest.approx(0.0075) and tsdf.truncation == pytest.approx(0.03)
    assert np.allclose(tsdf.lower, VOLUME_LOWER) and VOLUME_SIZE == pytest.approx(0.30)
    assert tsdf.values.min() >= -1.0 and tsdf.values.max() <= 1.0
    assert np.all(tsdf.values[~tsdf.observed] == -1.0)
    centers = tsdf.centers()
    assert np.allclose(centers[0, 0, 0], np.asarray(VOLUME_LOWER) + 0.00375)
    assert np.array_equal(tsdf.index_of(centers[3, 5, 7][None]), [[3, 5, 7]])
    assert np.array_equal(tsdf.index_of(np.array([[1.0, 0.0, 0.0]])), [[-1, -1, -1]])


def test_the_zero_crossing_lies_on_the_true_surfaces(scene):
    obs, mesh = scene
    tsdf = fuse_tsdf(obs["depth"], obs["view_matrix"], obs["projection_matrix"])
    centers = tsdf.centers()
    near = tsdf.observed & (np.abs(tsdf.values) < 0.25)  # within a voxel of the surface
    assert near.sum() > 1000
    distance = _surface_distance(_sample(centers[near]), mesh)
    # a voxel's centre is within a voxel of the surface along the ray; a pixel's footprint
    # and the half voxel of discretisation add under a voxel more
    assert np.quantile(distance, 0.95) < tsdf.voxel_size
    assert distance.max() < 2 * tsdf.voxel_size
    # the objects are seen: near-surface voxels above the table, on them
    on_objects = near & (centers[..., 2] > 0.01)
    assert on_objects.sum() > 100


def test_free_space_is_outside_every_object(scene):
    obs, mesh = scene
    tsdf = fuse_tsdf(obs["depth"], obs["view_matrix"], obs["projection_matrix"])
    centers = tsdf.centers()
    free = tsdf.observed & (tsdf.values >= 1.0)
    assert free.sum() > 10_000
    inside = trimesh.proximity.signed_distance(mesh, _sample(centers[free]))  # > 0 inside
    assert inside.max() < tsdf.voxel_size
    assert np.all(centers[free][:, 2] > -tsdf.voxel_size)  # nothing free under the table


def test_a_flat_table_gives_the_projective_distance_along_the_optical_axis():
    view = look_at_view_matrix(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    proj = perspective_projection_matrix(fov_deg=60.0, aspect=1.0, near=0.1, far=2.0)
    depth = np.full((96, 96), 0.8, dtype=np.float32)  # a plane at z = 0 seen straight down
    tsdf = fuse_tsdf(depth, view, proj)
    z = tsdf.centers()[20, 20, :, 2]
    expected = np.where(z >= -tsdf.truncation, np.clip(z / tsdf.truncation, -1, 1), -1.0)
    assert np.allclose(tsdf.values[20, 20], expected, atol=1e-6)
    assert np.array_equal(tsdf.observed[20, 20], z >= -tsdf.truncation)


def test_pixels_without_depth_leave_their_voxels_unobserved():
    view = look_at_view_matrix(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    proj = perspective_projection_matrix(fov_deg=60.0, aspect=1.0, near=0.1, far=2.0)
    depth = np.zeros((64, 64), dtype=np.float32)
    tsdf = fuse_tsdf(depth, view, proj)
    assert not tsdf.observed.any() and np.all(tsdf.values == -1.0)
    far = fuse_tsdf(np.full((64, 64), 2.0), view, proj)  # the far plane: a hole, as noise reads
    assert not far.observed.any()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"depth": np.zeros((4, 4, 2))}, "depth must be"),
        ({"resolution": 0}, "positive"),
        ({"size": -0.3}, "positive"),
        ({"truncation_voxels": 0.0}, "positive"),
        ({"lower": (0.0, 0.0)}, "lower"),
    ],
)
def test_bad_arguments_are_refused(kwargs, match):
    view = look_at_view_matrix(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    proj = perspective_projection_matrix(fov_deg=60.0, aspect=1.0, near=0.1, far=2.0)
    args = {"depth": np.ones((8, 8)), "view_matrix": view, "projection_matrix": proj}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        fuse_tsdf(args.pop("depth"), args.pop("view_matrix"), args.pop("projection_matrix"), **args)


def test_under_depth_noise_the_surface_stays_within_two_voxels(scene):
    from grasp_env.depth_noise import DepthNoise, apply_depth_noise

    obs, mesh = scene
    noisy = apply_depth_noise(
        obs["depth"], obs["projection_matrix"], DepthNoise(), np.random.default_rng(0)
    )
    tsdf = fuse_tsdf(noisy, obs["view_matrix"], obs["projection_matrix"])
    clean = fuse_tsdf(obs["depth"], obs["view_matrix"], obs["projection_matrix"])
    near = tsdf.observed & (np.abs(tsdf.values) < 0.25)
    distance = _surface_distance(_sample(tsdf.centers()[near]), mesh)
    assert np.quantile(distance, 0.9) < 2 * tsdf.voxel_size
    # holes (3 % of this frame's pixels) leave voxels unseen
    assert tsdf.observed.sum() < clean.observed.sum()
