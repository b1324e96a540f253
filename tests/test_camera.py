"""Tests for grasp_env.camera: matrices against pybullet, and depth back-projection on renders.

pybullet is imported here only as the reference implementation; grasp_env.camera stays pure numpy.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json

import numpy as np
import pybullet as p
import pybullet_data
import pytest
from scipy.spatial.transform import Rotation

from grasp_env import camera
from grasp_env.camera import CameraConfig, Viewpoint

# ---------------------------------------------------------------------------------------------
# Matrices against pybullet


def _random_eye_target(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    target = rng.uniform(-1.0, 1.0, size=3)
    while True:
        eye = target + rng.uniform(-2.0, 2.0, size=3)
        direction = (target - eye) / np.linalg.norm(target - eye)
        if abs(direction[2]) < 0.95 and np.linalg.norm(target - eye) > 0.1:
            return eye, target


def test_view_matrix_equals_pybullet():
    rng = np.random.default_rng(0)
    for _ in range(50):
        eye, target = _random_eye_target(rng)
        ours = camera.look_at_view_matrix(eye, target)
        ref = np.asarray(p.computeViewMatrix(eye.tolist(), target.tolist(), [0, 0, 1]))
        assert ours.shape == (16,) and ours.dtype == np.float32
        np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)


def test_view_matrix_custom_up_equals_pybullet():
    rng = np.random.default_rng(1)
    for _ in range(20):
        eye, target = _random_eye_target(rng)
        up = rng.normal(size=3)
        ours = camera.look_at_view_matrix(eye, target, up)
        ref = np.asarray(p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist()))
        np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)


def test_projection_matrix_equals_pybullet():
    rng = np.random.default_rng(2)
    for _ in range(50):
        fov = rng.uniform(10.0, 120.0)
        aspect = rng.uniform(0.5, 2.0)
        near = rng.uniform(0.01, 0.5)
        far = near + rng.uniform(0.5, 10.0)
        ours = camera.perspective_projection_matrix(fov, aspect, near, far)
        ref = np.asarray(p.computeProjectionMatrixFOV(fov, aspect, near, far))
        assert ours.shape == (16,) and ours.dtype == np.float32
        np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)


def test_view_matrix_rejects_degenerate_input():
    with pytest.raises(ValueError, match="parallel"):
        camera.look_at_view_matrix([0, 0, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="differ"):
        camera.look_at_view_matrix([1, 2, 3], [1, 2, 3])
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        camera.look_at_view_matrix([1, 2], [0, 0, 0])
    with pytest.raises(ValueError, match=r"\(16,\)"):
        camera.view_matrix_4x4(np.eye(4))


def test_matrix_unflattening_is_column_major():
    eye, target = np.array([0.4, -0.3, 0.5]), np.array([0.0, 0.1, 0.1])
    view = camera.view_matrix_4x4(camera.look_at_view_matrix(eye, target))
    # The target lies on the OpenGL camera's -z axis, at the eye-target distance.
    target_cam = view @ np.append(target, 1.0)
    np.testing.assert_allclose(target_cam[:3], [0, 0, -np.linalg.norm(target - eye)], atol=1e-6)
    np.testing.assert_allclose(view[3], [0, 0, 0, 1])
    proj = camera.projection_matrix_4x4(camera.perspective_projection_matrix(45, 1.0, 0.1, 2.5))
    np.testing.assert_allclose(proj[3], [0, 0, -1, 0])
    assert camera.near_far(camera.perspective_projection_matrix(45, 1.0, 0.1, 2.5)) == (
        pytest.approx(0.1, rel=1e-5),
        pytest.approx(2.5, rel=1e-5),
    )


# ---------------------------------------------------------------------------------------------
# Camera frames and intrinsics


def test_cam2world_gl_inverts_view_matrix():
    rng = np.random.default_rng(3)
    for _ in range(10):
        eye, target = _random_eye_target(rng)
        view = camera.look_at_view_matrix(eye, target)
        pose = camera.cam2world_gl(view)
        np.testing.assert_allclose(pose @ camera.view_matrix_4x4(view), np.eye(4), atol=1e-5)
        np.testing.assert_allclose(pose[:3, 3], eye, atol=1e-5)
        np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-5)
        np.testing.assert_allclose(
            pose[:3, 2], -(target - eye) / np.linalg.norm(target - eye), atol=1e-5
        )


def test_cam2world_cv_axes():
    config = CameraConfig()
    viewpoint = camera.make_viewpoint((0.1, -0.2, 0.0), config, 30.0, 70.0)
    view, _ = camera.camera_matrices(viewpoint, config)
    pose = camera.cam2world_cv(view)
    eye, target = viewpoint.eye, np.asarray(viewpoint.target)
    forward = (target - eye) / np.linalg.norm(target - eye)
    np.testing.assert_allclose(pose[:3, 3], eye, atol=1e-5)
    np.testing.assert_allclose(pose[:3, 2], forward, atol=1e-5)  # z looks at the target
    assert abs(pose[2, 0]) < 1e-5  # x (right) stays horizontal with up = +z
    assert pose[2, 1] < 0.0  # y (down) points down in the world
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0, abs=1e-5)


def test_viewpoint_eye_geometry():
    viewpoint = Viewpoint(elevation_deg=30.0, azimuth_deg=90.0, distance=2.0, target=(1, 2, 3))
    np.testing.assert_allclose(viewpoint.eye, [1.0, 2.0 + np.sqrt(3.0), 4.0], atol=1e-12)
    np.testing.assert_allclose(camera.eye_position((0, 0, 0), 1.0, 0.0, 0.0), [1, 0, 0])
    assert viewpoint.target == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="elevation_deg"):
        Viewpoint(elevation_deg=90.0, azimuth_deg=0.0, distance=1.0, target=(0, 0, 0))
    with pytest.raises(ValueError, match="distance"):
        Viewpoint(elevation_deg=10.0, azimuth_deg=0.0, distance=0.0, target=(0, 0, 0))


@pytest.mark.parametrize(("width", "height"), [(128, 128), (160, 120), (64, 96)])
def test_intrinsic_cv(width, height):
    fov = 45.0
    proj = camera.perspective_projection_matrix(fov, width / height, 0.1, 2.5)
    k = camera.intrinsic_cv(proj, width, height)
    focal = height / 2.0 / np.tan(np.deg2rad(fov) / 2.0)  # vertical field of view
    assert k[0, 0] == pytest.approx(k[1, 1], rel=1e-6)  # square pixels
    assert k[1, 1] == pytest.approx(focal, rel=1e-6)
    assert k[0, 2] == pytest.approx(width / 2.0) and k[1, 2] == pytest.approx(height / 2.0)
    np.testing.assert_allclose(k[2], [0, 0, 1])
    assert k[0, 1] == 0.0


def test_project_points_matches_intrinsics():
    config = CameraConfig(width=160, height=120)
    view, proj = camera.camera_matrices(
        camera.make_viewpoint((0, 0, 0), config, 45.0, 10.0), config
    )
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.1, 0.1, size=(20, 3))
    uv, depth = camera.project_points(points, view, proj, config.width, config.height)
    pose = camera.cam2world_cv(view)
    points_cv = (points - pose[:3, 3]) @ pose[:3, :3]
    pixels = points_cv @ camera.intrinsic_cv(proj, config.width, config.height).T
    np.testing.assert_allclose(uv, pixels[:, :2] / pixels[:, 2:], atol=1e-4)
    np.testing.assert_allclose(depth, points_cv[:, 2], atol=1e-6)
    # The aim point projects to the image centre.
    uv_target, _ = camera.project_points(
        np.array([[0, 0, config.target_height]]), view, proj, config.width, config.height
    )
    np.testing.assert_allclose(uv_target[0], [80.0, 60.0], atol=1e-4)


def test_linearize_depth():
    near, far = 0.1, 2.5
    metres = np.array([[0.1, 0.5], [1.0, 2.5]])
    zbuffer = (1.0 / near - 1.0 / metres) / (1.0 / near - 1.0 / far)  # the OpenGL z-buffer
    depth = camera.linearize_depth(zbuffer.astype(np.float32), near, far)
    assert depth.shape == (2, 2) and depth.dtype == np.float32
    np.testing.assert_allclose(depth, metres, rtol=1e-5)
    background = camera.linearize_depth(np.ones((3, 4, 1), np.float32), near, far)
    assert background.shape == (3, 4) and np.all(background == np.float32(far))
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        camera.linearize_depth(np.ones((2, 2, 2)), near, far)


def test_backproject_accepts_channel_and_validates_mask():
    config = CameraConfig(width=8, height=6)
    view, proj = camera.camera_matrices(camera.make_viewpoint((0, 0, 0), config, 30, 0), config)
    depth = np.full((6, 8, 1), 0.5, np.float32)
    depth[0, 0, 0] = config.far  # background is dropped
    assert camera.backproject_depth(depth, view, proj).shape == (47, 3)
    mask = np.zeros((6, 8, 1), np.uint8)
    mask[2, 3] = 1
    points = camera.backproject_depth(depth, view, proj, mask)
    assert points.shape == (1, 3) and points.dtype == np.float64
    with pytest.raises(ValueError, match="mask"):
        camera.backproject_depth(depth, view, proj, np.ones((5, 8)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        camera.project_points(np.zeros(3), view, proj, 8, 6)


# ---------------------------------------------------------------------------------------------
# Config and random viewpoints


@pytest.mark.parametrize(
    ("kwargs", "field_name"),
    [
        ({"width": -1}, "width"),
        ({"height": 0}, "height"),
        ({"width": 12.5}, "width"),
        ({"near": 0.0}, "near"),
        ({"near": 1.0, "far": 1.0}, "far"),
        ({"near": 2.0, "far": 1.0}, "far"),
        ({"fov_deg": 180.0}, "fov_deg"),
        ({"distance": 3.0}, "distance"),
        ({"target_height": float("nan")}, "target_height"),
        ({"renderer": "opengl"}, "renderer"),
    ],
)
def test_camera_config_rejects_bad_values(kwargs, field_name):
    with pytest.raises(ValueError, match=rf"CameraConfig\.{field_name}"):
        CameraConfig(**kwargs)


def test_image_sizes_must_be_ints_of_at_least_one():
    with pytest.raises(ValueError, match=r"CameraConfig\.width must be an int >= 1, got 12\.5"):
        CameraConfig(width=12.5)
    with pytest.raises(ValueError, match=r"CameraConfig\.height must be an int >= 1, got True"):
        CameraConfig(height=True)
    assert type(CameraConfig(width=np.int64(64)).width) is int
    proj = camera.perspective_projection_matrix(45.0, 1.0, 0.1, 2.5)
    with pytest.raises(ValueError, match=r"width must be an int >= 1, got 0"):
        camera.intrinsic_cv(proj, 0, 8)
    with pytest.raises(ValueError, match=r"height must be an int >= 1, got -8"):
        camera.render_projection_matrix(proj, 8, -8, "tiny")


def test_camera_config_json_round_trip():
    config = CameraConfig(width=96, height=72, fov_deg=50.0, distance=0.6, renderer="egl")
    data = json.loads(json.dumps(config.to_dict()))
    assert data["width"] == 96 and data["renderer"] == "egl"
    assert CameraConfig.from_dict(data) == config
    assert CameraConfig.from_dict({}) == CameraConfig()
    with pytest.raises(ValueError, match=r"unknown CameraConfig key\(s\) \['fx'\]"):
        CameraConfig.from_dict({"fx": 100.0})
    with pytest.raises(ValueError, match="JSON object"):
        CameraConfig.from_dict([96, 72])


def test_camera_config_defaults_are_frozen():
    config = CameraConfig()
    assert (config.width, config.height, config.renderer) == (128, 128, "tiny")
    assert config.renderer in camera.RENDERERS
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.width = 64  # type: ignore[misc]


def test_elevation_splits():
    assert set(camera.TRAIN_ELEVATIONS_DEG) | set(camera.NOVEL_ELEVATIONS_DEG) == set(
        camera.ELEVATIONS_DEG
    )
    assert not set(camera.TRAIN_ELEVATIONS_DEG) & set(camera.NOVEL_ELEVATIONS_DEG)


def test_random_viewpoint_is_deterministic():
    config = CameraConfig()
    placement = (0.05, -0.02, 0.0)
    first = [camera.random_viewpoint(np.random.default_rng(7), placement, config) for _ in range(2)]
    assert first[0] == first[1]
    rng = np.random.default_rng(7)
    draws = [camera.random_viewpoint(rng, placement, config) for _ in range(200)]
    assert {v.elevation_deg for v in draws} == set(camera.ELEVATIONS_DEG)
    azimuths = np.array([v.azimuth_deg for v in draws])
    assert azimuths.min() >= 0.0 and azimuths.max() < 360.0 and azimuths.std() > 80.0
    assert all(v.distance == config.distance for v in draws)
    assert all(v.target == (0.05, -0.02, config.target_height) for v in draws)
    rng = np.random.default_rng(8)
    novel = [camera.random_viewpoint(rng, placement, config, camera.NOVEL_ELEVATIONS_DEG)]
    assert novel[0].elevation_deg in camera.NOVEL_ELEVATIONS_DEG
    fixed = camera.random_viewpoint(np.random.default_rng(9), placement, config, 30.0)
    assert fixed.elevation_deg == 30.0
    with pytest.raises(TypeError, match="Generator"):
        camera.random_viewpoint(np.random.RandomState(0), placement, config)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# Back-projection of a pybullet render onto a known box

BOX_HALF_EXTENTS = np.array([0.05, 0.035, 0.07])
BOX_POSITION = np.array([0.02, -0.01, 0.07])
BOX_ROTATION = Rotation.from_euler("z", 25.0, degrees=True)


def _load_egl(client):
    spec = importlib.util.find_spec("eglRenderer")
    if spec is None or spec.origin is None:
        pytest.skip("pybullet's eglRenderer plugin is not installed")
    if p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=client) < 0:
        pytest.skip("pybullet's eglRenderer plugin did not load (no EGL here)")


@pytest.fixture(scope="module", params=["tiny", "egl"])
def box_scene(request):
    """A plane and a yawed box, in a client that renders with the parametrized renderer."""
    client = p.connect(p.DIRECT)
    try:
        if request.param == "egl":
            _load_egl(client)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
        p.loadURDF("plane.urdf", physicsClientId=client)
        collision = p.createCollisionShape(
            p.GEOM_BOX, halfExtents=BOX_HALF_EXTENTS.tolist(), physicsClientId=client
        )
        visual = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=BOX_HALF_EXTENTS.tolist(),
            rgbaColor=[0.8, 0.3, 0.2, 1.0],
            physicsClientId=client,
        )
        box = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=BOX_POSITION.tolist(),
            baseOrientation=BOX_ROTATION.as_quat().tolist(),
            physicsClientId=client,
        )
        yield client, box, request.param
    finally:
        p.disconnect(client)


_PYBULLET_RENDERERS = {"tiny": p.ER_TINY_RENDERER, "egl": p.ER_BULLET_HARDWARE_OPENGL}


def _render(client, view, proj, config):
    """What World.render does: getCameraImage, reshaped to (H, W)."""
    _, _, _, zbuffer, seg = p.getCameraImage(
        config.width,
        config.height,
        viewMatrix=np.asarray(view).tolist(),
        projectionMatrix=np.asarray(proj).tolist(),
        renderer=_PYBULLET_RENDERERS[config.renderer],
        physicsClientId=client,
    )
    shape = (config.height, config.width)
    return np.reshape(np.asarray(zbuffer, np.float32), shape), np.reshape(np.asarray(seg), shape)


def _render_viewpoint(client, config, elevation_deg, azimuth_deg):
    """The documented recipe: nominal matrices for geometry, shifted projection for the render."""
    viewpoint = camera.make_viewpoint((0.0, 0.0, 0.0), config, elevation_deg, azimuth_deg)
    view, proj = camera.camera_matrices(viewpoint, config)
    render_proj = camera.render_projection_matrix(
        proj, config.width, config.height, config.renderer
    )
    zbuffer, seg = _render(client, view, render_proj, config)
    return view, proj, camera.linearize_depth(zbuffer, config.near, config.far), seg


def _distance_to_box_surface(points):
    local = BOX_ROTATION.inv().apply(points - BOX_POSITION)
    excess = np.abs(local) - BOX_HALF_EXTENTS
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=1)
    inside = np.minimum(excess.max(axis=1), 0.0)
    return np.abs(outside + inside)


def _box_corners():
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return BOX_ROTATION.apply(signs * BOX_HALF_EXTENTS) + BOX_POSITION


VIEWS = [
    pytest.param(0.0, 20.0, 128, 128, id="front"),
    pytest.param(60.0, 200.0, 128, 128, id="elevation60"),
    pytest.param(30.0, 120.0, 160, 120, id="elevation30-wide"),
]


@pytest.mark.parametrize(("elevation_deg", "azimuth_deg", "width", "height"), VIEWS)
def test_backprojected_box_pixels_lie_on_box(box_scene, elevation_deg, azimuth_deg, width, height):
    client, box, renderer = box_scene
    config = CameraConfig(width=width, height=height, renderer=renderer)
    view, proj, depth, seg = _render_viewpoint(client, config, elevation_deg, azimuth_deg)
    mask = camera.segmentation_mask(seg, box)
    assert mask.shape == (height, width, 1) and mask.dtype == np.uint8
    assert mask.sum() > 300  # the box is well in view

    points = camera.backproject_depth(depth, view, proj, mask)
    assert points.shape == (int(mask.sum()), 3)
    distances = _distance_to_box_surface(points)
    assert np.median(distances) < 1e-3
    assert np.percentile(distances, 95) < 3e-3

    # Round trip: the points project back onto their pixel centres, at their depth.
    rows, cols = np.nonzero(mask[:, :, 0])
    uv, point_depth = camera.project_points(points, view, proj, width, height)
    np.testing.assert_allclose(uv, np.stack([cols + 0.5, rows + 0.5], axis=1), atol=0.05)
    np.testing.assert_allclose(point_depth, depth[rows, cols], rtol=1e-5)

    # A convex box's silhouette is the hull of its projected corners, and a pixel is covered
    # when its centre is inside: the corners' bounding box matches the segmentation's
    # pixel-edge bounding box to within a pixel (a corner poking between pixel centres).
    corners_uv, corners_depth = camera.project_points(_box_corners(), view, proj, width, height)
    assert np.all(corners_depth > config.near)
    corner_box = np.concatenate([corners_uv.min(axis=0), corners_uv.max(axis=0)])
    seg_box = np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], np.float64)
    np.testing.assert_array_less(np.abs(corner_box - seg_box), 1.0)
    inside = (corners_uv >= seg_box[:2] - 1.0) & (corners_uv <= seg_box[2:] + 1.0)
    assert inside.all()


def test_backprojected_floor_lies_on_plane(box_scene):
    client, box, renderer = box_scene
    config = CameraConfig(renderer=renderer)
    view, proj, depth, seg = _render_viewpoint(client, config, 45.0, 0.0)
    floor = (seg != box) & (seg >= 0)
    points = camera.backproject_depth(depth, view, proj, floor)
    assert len(points) > 1000
    assert np.median(np.abs(points[:, 2])) < 1e-3
    assert np.percentile(np.abs(points[:, 2]), 95) < 3e-3


def test_nominal_matrix_needs_the_sample_shift():
    """Regression guard: rendering the nominal frustum puts each renderer's samples where
    SAMPLE_OFFSETS says, so TinyRenderer without the shift is off by half a pixel in u and v."""
    config = CameraConfig()
    proj = camera.perspective_projection_matrix(45.0, 1.0, 0.1, 2.5)
    np.testing.assert_array_equal(
        camera.render_projection_matrix(proj, config.width, config.height, "egl"), proj
    )
    shifted = camera.projection_matrix_4x4(camera.render_projection_matrix(proj, 128, 128, "tiny"))
    nominal = camera.projection_matrix_4x4(proj)
    np.testing.assert_allclose(
        shifted - nominal,
        np.array([[0, 0, 1 / 128, 0], [0, 0, 1 / 128, 0], [0, 0, 0, 0], [0, 0, 0, 0]]),
        atol=1e-7,
    )
    with pytest.raises(ValueError, match="renderer"):
        camera.render_projection_matrix(proj, 128, 128, "opengl")


def test_sample_offsets_match_the_renderer(box_scene):
    client, box, renderer = box_scene
    config = CameraConfig(renderer=renderer)
    viewpoint = camera.make_viewpoint((0.0, 0.0, 0.0), config, 45.0, 0.0)
    view, proj = camera.camera_matrices(viewpoint, config)
    zbuffer, _ = _render(client, view, proj, config)  # nominal frustum, no shift
    depth = camera.linearize_depth(zbuffer, config.near, config.far)
    # Back-project the floor at the renderer's own sample positions: exact only with its offset.
    du, dv = camera.SAMPLE_OFFSETS[renderer]
    k = camera.intrinsic_cv(proj, config.width, config.height)
    k[0, 2] -= du - 0.5
    k[1, 2] -= dv - 0.5
    rows = slice(40, 128)  # floor only, below the box's top in this view
    points_cam = camera.depth_to_points_cam(depth, k)[rows]
    pose = camera.cam2world_cv(view)
    floor_z = (points_cam @ pose[:3, :3].T + pose[:3, 3])[..., 2]
    on_floor = np.abs(floor_z) < 0.02
    assert on_floor.mean() > 0.8
    assert np.median(np.abs(floor_z[on_floor])) < 1e-4
