"""grasp_env.depth_noise: a RealSense-like depth-noise model, checked on planes and env frames.

Synthetic planes (a depth image ray-cast in closed form) check the numbers: the axial noise's
standard deviation against ``axial_sigma * z**2``, holes at grazing angles and at depth edges,
the optional terms, determinism. Env frames check that the mask-free segmentation still finds
the object in a noisy frame.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers VRGrasp-v0)
from grasp_env.camera import intrinsic_cv, perspective_projection_matrix
from grasp_env.depth_noise import DepthNoise, apply_depth_noise, noisy_observation
from grasp_env.rgbd import observation_from_rgbd, to_opencv

FAR = 2.5
HOLE = FAR * (1 - 1e-4)  # what counts as no reading (the far plane, to float32 rounding)
PROJ = np.asarray(perspective_projection_matrix(45.0, 1.0, 0.1, FAR), np.float32)
OFF = DepthNoise(axial_sigma=0.0, grazing_deg=(90.0, 90.0), edge_probability=0.0)


def _plane(distance: float, tilt_deg: float = 0.0, size: int = 128) -> np.ndarray:
    """Depth of a plane `distance` along the optical axis, tilted about the image's x axis."""
    k = intrinsic_cv(PROJ, size, size)
    v = (np.arange(size) + 0.5 - k[1, 2]) / k[1, 1]  # y / z of each row's ray
    normal_y, normal_z = math.sin(math.radians(tilt_deg)), math.cos(math.radians(tilt_deg))
    # Points z * (x, v, 1) with normal . p = distance * normal_z.
    with np.errstate(divide="ignore"):
        z = distance * normal_z / (normal_y * v + normal_z)
    z = np.where((z > 0.0) & (z < HOLE), z, FAR)  # rays that miss the plane see background
    return np.repeat(z[:, None], size, axis=1).astype(np.float32)[..., None]


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_axial_noise_grows_with_the_square_of_the_distance():
    noise = dataclasses.replace(OFF, axial_sigma=0.004)
    for distance in (0.5, 1.0, 2.0):
        depth = _plane(distance)
        noisy = apply_depth_noise(depth, PROJ, noise, _rng())
        error = (noisy - depth)[..., 0]
        assert abs(error.mean()) < 1e-4 * distance**2 * 10
        assert error.std() == pytest.approx(0.004 * distance**2, rel=0.03)
    assert noisy.dtype == np.float32 and noisy.shape == depth.shape


def test_default_noise_is_a_d435_at_half_a_metre():
    depth = _plane(0.5)
    noisy = apply_depth_noise(depth, PROJ, DepthNoise(), _rng())
    error = (noisy - depth)[noisy < HOLE]
    assert error.std() == pytest.approx(0.001, rel=0.05)  # 1 mm at 0.5 m
    assert (noisy >= HOLE).mean() < 0.001  # a plane facing the camera: no holes


def _true_angle(tilt_deg: float, size: int = 128) -> np.ndarray:
    """(H, W) degrees between `_plane`'s normal and each pixel's viewing ray."""
    k = intrinsic_cv(PROJ, size, size)
    v, u = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5, indexing="ij")
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(k).T
    normal = np.array([0.0, math.sin(math.radians(tilt_deg)), math.cos(math.radians(tilt_deg))])
    cosine = np.abs(rays @ normal) / np.linalg.norm(rays, axis=-1)
    return np.degrees(np.arccos(cosine))


def test_holes_ramp_up_with_the_grazing_angle():
    noise = dataclasses.replace(OFF, grazing_deg=(75.0, 88.0))
    inner = (slice(1, -1), slice(1, -1))  # the border has no normal
    for tilt in (0.0, 60.0, 75.0):
        depth = _plane(0.5, tilt)
        holes = (apply_depth_noise(depth, PROJ, noise, _rng())[..., 0] >= HOLE)[inner]
        angle, seen = _true_angle(tilt)[inner], depth[..., 0][inner] < HOLE
        for low, high in ((0, 74), (77, 80), (80, 83), (83, 86)):
            band = seen & (angle >= low) & (angle < high)
            if band.sum() < 200:
                continue
            expected = np.clip((angle[band] - 75.0) / 13.0, 0.0, 1.0).mean()
            assert holes[band].mean() == pytest.approx(expected, abs=0.05), (tilt, low)


def test_holes_at_depth_edges_not_on_slanted_planes():
    depth = _plane(0.6)
    depth[40:90, 40:90] = 0.45  # a box 15 cm in front of a wall
    noise = dataclasses.replace(OFF, edge_probability=1.0)
    noisy = apply_depth_noise(depth, PROJ, noise, _rng())[..., 0]
    holes = noisy >= HOLE
    ring = np.zeros_like(holes)
    ring[39:91, 39:91] = True
    ring[41:89, 41:89] = False  # one pixel either side of the box's outline ...
    ring[[39, 39, 90, 90], [39, 90, 39, 90]] = False  # ... but its outer corners (4-neighbours)
    assert np.array_equal(holes, ring)
    slanted = apply_depth_noise(_plane(0.5, 60.0), PROJ, noise, _rng())
    assert not (slanted >= HOLE).any()  # a plane seen at up to 82.5 degrees is no edge
    half = apply_depth_noise(depth, PROJ, dataclasses.replace(OFF, edge_probability=0.5), _rng())
    assert 0.4 < (half[..., 0] >= HOLE)[ring].mean() < 0.6


def test_background_stays_background_and_holes_read_far():
    depth = _plane(0.5)
    depth[:, :30] = FAR  # background
    noisy = apply_depth_noise(depth, PROJ, DepthNoise(speck_probability=0.01), _rng())
    assert (noisy[:, :30] == FAR).all()
    assert set(np.unique(noisy[noisy >= HOLE])) == {np.float32(FAR)}
    assert (noisy[noisy < HOLE] > 0.1).all()


def test_same_generator_same_noise_and_a_term_off_keeps_the_others():
    depth = _plane(0.7, 40.0)
    a = apply_depth_noise(depth, PROJ, DepthNoise(), _rng(5))
    b = apply_depth_noise(depth, PROJ, DepthNoise(), _rng(5))
    c = apply_depth_noise(depth, PROJ, DepthNoise(), _rng(6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # Turning the specks on draws nothing new: the axial noise is the same where both read.
    d = apply_depth_noise(depth, PROJ, DepthNoise(speck_probability=0.01), _rng(5))
    both = (a < HOLE) & (d < HOLE)
    assert np.array_equal(a[both], d[both]) and (d >= HOLE).sum() > (a >= HOLE).sum()
    assert np.array_equal(apply_depth_noise(depth, PROJ, OFF, _rng()), depth)  # all off


def test_specks_lateral_jitter_scale_field_and_quantization():
    depth = _plane(0.5)
    specks = apply_depth_noise(
        depth, PROJ, dataclasses.replace(OFF, speck_probability=0.002, speck_radius_px=1), _rng()
    )
    seeds = 0.002 * depth.size
    assert 3 * seeds < (specks >= HOLE).sum() < 5 * seeds  # 3 x 3 plus-shaped discs, 5 pixels
    step = _plane(0.6)
    step[:, 64:] = 0.5
    jitter = apply_depth_noise(step, PROJ, dataclasses.replace(OFF, lateral_sigma_px=1.0), _rng())
    moved = jitter != step
    assert moved.any() and moved[:, 60:68].all(axis=1).sum() == 0  # only near the step
    assert set(np.unique(jitter)) <= {np.float32(0.5), np.float32(0.6)}  # nearest, no blend
    scaled = apply_depth_noise(depth, PROJ, dataclasses.replace(OFF, scale_sigma=0.03), _rng())
    ratio = scaled / depth
    assert np.allclose(ratio, ratio.flat[0]) and ratio.flat[0] != 1.0
    field = apply_depth_noise(depth, PROJ, dataclasses.replace(OFF, correlated_sigma=0.005), _rng())
    offset = (field - depth)[..., 0]
    assert 0.002 < offset.std() < 0.006  # 5 mm at the grid points, less between them
    assert np.abs(np.diff(offset, axis=1)).max() < 0.006  # smooth: no jump between neighbours
    quantized = apply_depth_noise(
        depth, PROJ, dataclasses.replace(DepthNoise(), quantization=0.001), _rng()
    )
    assert np.allclose(quantized * 1000.0, np.rint(quantized * 1000.0), atol=1e-3)


def test_giga_preset_is_dex_nets_noise():
    noise = DepthNoise.giga()
    assert noise.scale_sigma == pytest.approx(0.0316, abs=1e-4)
    assert (noise.correlated_sigma, noise.correlated_scale, noise.axial_sigma) == (0.005, 4, 0.0)
    depth = _plane(0.5, 80.0)
    noisy = apply_depth_noise(depth, PROJ, noise, _rng())
    assert np.array_equal(noisy >= HOLE, depth >= HOLE)  # no holes, even at 80 degrees


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"axial_sigma": -0.001}, "axial_sigma"),
        ({"axial_sigma": float("nan")}, "axial_sigma"),
        ({"edge_probability": 1.5}, "edge_probability"),
        ({"grazing_deg": (80.0, 70.0)}, "start <= full"),
        ({"grazing_deg": 75.0}, "pair"),
        ({"edge_width_px": 0}, "edge_width_px"),
        ({"speck_radius_px": 1.5}, "speck_radius_px"),
        ({"correlated_scale": 0}, "correlated_scale"),
        ({"scale_sigma": True}, "scale_sigma"),
    ],
)
def test_bad_config_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DepthNoise(**kwargs)


def test_bad_input_is_refused():
    depth = _plane(0.5)
    with pytest.raises(TypeError, match="Generator"):
        apply_depth_noise(depth, PROJ, DepthNoise(), 0)
    with pytest.raises(TypeError, match="DepthNoise"):
        apply_depth_noise(depth, PROJ, {"axial_sigma": 0.0}, _rng())
    with pytest.raises(ValueError, match="float metres"):
        apply_depth_noise((depth * 1000).astype(np.uint16), PROJ, DepthNoise(), _rng())
    with pytest.raises(ValueError, match="finite"):
        apply_depth_noise(np.full_like(depth, np.nan), PROJ, DepthNoise(), _rng())
    with pytest.raises(ValueError, match="shape"):
        apply_depth_noise(depth[None], PROJ, DepthNoise(), _rng())
    with pytest.raises(ValueError, match="mask must be one of"):
        noisy_observation({"depth": depth, "projection_matrix": PROJ}, DepthNoise(), _rng(), "x")


@pytest.fixture(scope="module")
def env():
    env = gym.make("VRGrasp-v0")
    yield env
    env.close()


def test_noisy_observation_leaves_the_input_and_keeps_or_clears_the_mask(env):
    obs, _ = env.reset(seed=3, options={"object": "mug_01", "elevation": 30})
    before = {k: v.copy() for k, v in obs.items()}
    kept = noisy_observation(obs, DepthNoise(), _rng())
    for key in obs:
        assert np.array_equal(obs[key], before[key])  # the input is not modified
        assert kept[key].dtype == obs[key].dtype and kept[key].shape == obs[key].shape
    for key in ("rgb", "mask", "view_matrix", "projection_matrix"):
        assert np.array_equal(kept[key], obs[key])
    mask = obs["mask"][..., 0] > 0
    holes = mask & (kept["depth"][..., 0] >= HOLE)
    assert 0.02 < holes.sum() / mask.sum() < 0.3  # the mug's rim, handle and outline
    valid = noisy_observation(obs, DepthNoise(), _rng(), mask="valid")
    assert np.array_equal(valid["depth"], kept["depth"])
    assert np.array_equal(valid["mask"][..., 0] > 0, mask & ~holes)


@pytest.mark.parametrize("name", ["mug_01", "bottle_06", "plate_02", "bowl_03"])
@pytest.mark.parametrize("elevation", [15, 45])
def test_mask_free_segmentation_finds_the_object_in_a_noisy_frame(env, name, elevation):
    obs, _ = env.reset(seed=3, options={"object": name, "elevation": elevation})
    noisy = noisy_observation(obs, DepthNoise(), _rng(1))
    rgb, depth, K, pose = to_opencv(noisy)  # noisy depth as a driver's uint16 millimetres
    found = observation_from_rgbd(rgb, depth, K, pose)["mask"][..., 0] > 0
    truth = obs["mask"][..., 0] > 0
    seen = truth & (noisy["depth"][..., 0] < HOLE)  # the object where the sensor reads it
    # Measured 0.86-0.99 against the true silhouette (holes are no object to the segmentation).
    assert (found & truth).sum() / (found | truth).sum() > 0.8
    assert (found & seen).sum() / seen.sum() > 0.9


def test_named_models_are_the_command_lines_choices():
    import argparse

    from grasp_env.depth_noise import NAMED_MODELS, named_depth_noise
    from vrgrasp import critic_cli

    assert named_depth_noise("none") is None
    assert named_depth_noise("default") == DepthNoise()
    assert named_depth_noise("giga") == DepthNoise.giga()
    with pytest.raises(ValueError, match="depth noise must be one of"):
        named_depth_noise("kinect")
    parser = argparse.ArgumentParser()
    critic_cli._common(parser, "runs/x")
    (action,) = [a for a in parser._actions if a.dest == "depth_noise"]
    assert tuple(action.choices) == NAMED_MODELS  # the CLI spells them out to import lazily
