"""Any camera into the critic's: identity at the trained camera, the same view from others."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from critic.views import (
    AUTO_TOLERANCE_M,
    aim_gap,
    aim_offset,
    content_placement,
    to_critic_camera,
    virtual_camera,
)
from grasp_env.camera import CameraConfig

TRAINED = CameraConfig()


def _observe(camera: CameraConfig, seed: int = 3, name: str = "mug_00", elevation: float = 30):
    env = gym.make("VRGrasp-v0", camera=camera)
    obs, info = env.reset(seed=seed, options={"object": name, "elevation": elevation})
    env.close()
    return obs, info


@pytest.fixture(scope="module")
def reference():
    return _observe(TRAINED)


PASSED_THROUGH = ("rgb", "depth", "mask", "view_matrix", "projection_matrix")
"""Every key `to_critic_camera` returns: at the trained camera, the input's values."""


def _assert_passed_through(out: dict, obs: dict) -> None:
    """Every returned key holds the input's values, the mask included (shapes may squeeze)."""
    assert set(out) == set(PASSED_THROUGH)
    assert obs["mask"].sum() > 100  # a blanked mask would differ
    for key in PASSED_THROUGH:
        got = np.asarray(out[key])
        assert got.size == obs[key].size, key
        assert np.array_equal(got.reshape(obs[key].shape), obs[key]), key


def test_the_trained_camera_passes_through_untouched(reference):
    obs, _ = reference
    out = to_critic_camera(obs, TRAINED)
    _assert_passed_through(out, obs)


@pytest.mark.parametrize(
    "camera",
    [
        CameraConfig(width=256, height=256),
        CameraConfig(width=640, height=480),
        CameraConfig(fov_deg=60.0),
        CameraConfig(distance=0.7),
    ],
    ids=["256", "640x480", "fov60", "d0.7"],
)
def test_other_cameras_resample_to_the_trained_view(reference, camera):
    obs, _ = reference
    other, _ = _observe(camera)
    out = to_critic_camera(other, TRAINED)
    assert out["rgb"].shape == (128, 128, 3) and out["depth"].shape == (128, 128, 1)
    a, b = obs["mask"][..., 0] > 0, out["mask"][..., 0] > 0
    iou = (a & b).sum() / (a | b).sum()
    both = a & b
    depth_error = np.median(np.abs(obs["depth"][..., 0][both] - out["depth"][..., 0][both]))
    if camera.distance == TRAINED.distance:  # the same eye: the same picture, resampled
        assert iou > 0.9 and depth_error < 0.003
        assert np.allclose(out["view_matrix"], obs["view_matrix"], atol=1e-5)
    else:  # farther away and zoomed in: the same outline, seen from a little further off
        assert iou > 0.75
        assert not np.allclose(out["view_matrix"], obs["view_matrix"], atol=1e-3)


def test_content_aim_finds_the_object_wherever_the_camera_looks(reference):
    _, info = reference
    obs, info = _observe(CameraConfig(target_height=0.03))  # aimed lower than trained
    out = to_critic_camera(obs, TRAINED, aim="content")
    from critic.grid import placement_from_view

    found = placement_from_view(out["view_matrix"], TRAINED.target_height)
    # the visible points' centroid: within a few cm of the true placement point
    assert np.linalg.norm(found[:2] - np.asarray(info["placement_point"])[:2]) < 0.03
    assert out["mask"].sum() > 100


def test_auto_aim_keeps_the_view_where_it_holds_and_the_content_where_it_does_not(reference):
    from critic.grid import placement_from_view

    obs, info = reference
    out = to_critic_camera(obs, TRAINED, aim="auto")  # the trained camera: untouched
    _assert_passed_through(out, obs)
    for height in (0.03, 0.15):  # aimed off the trained height: the content's point wins
        low, info = _observe(CameraConfig(target_height=height), elevation=15)
        auto = to_critic_camera(low, TRAINED, aim="auto")
        content = to_critic_camera(low, TRAINED, aim="content")
        assert np.array_equal(auto["view_matrix"], content["view_matrix"])
        found = placement_from_view(auto["view_matrix"], TRAINED.target_height)
        truth = np.asarray(info["placement_point"])[:2]
        assert np.linalg.norm(found[:2] - truth) < 0.03
        view = placement_from_view(low["view_matrix"], TRAINED.target_height)
        assert np.linalg.norm(view[:2] - truth) > 0.1  # where the view aim would put it
        assert aim_gap(low, TRAINED) > AUTO_TOLERANCE_M  # what made auto take the content
        offset = aim_offset(low, TRAINED)  # from the view's point to the content's
        np.testing.assert_allclose(offset, (content_placement(low) - view)[:2])
        assert np.linalg.norm(offset) == aim_gap(low, TRAINED)
    assert aim_gap(obs, TRAINED) <= AUTO_TOLERANCE_M


def test_bad_input_is_refused(reference):
    obs, _ = reference
    with pytest.raises(ValueError, match="aim must be one of"):
        to_critic_camera(obs, TRAINED, aim="centre")
    empty = dict(obs, mask=np.zeros_like(obs["mask"]))
    with pytest.raises(ValueError, match="shows no object"):
        to_critic_camera(empty, TRAINED, aim="content")
    with pytest.raises(ValueError, match="is at the point"):
        eye_at_target = np.array([0.0, 0.0, TRAINED.target_height])
        from grasp_env.camera import look_at_view_matrix

        view = look_at_view_matrix(eye_at_target, eye_at_target + [0.1, 0, -0.1])
        virtual_camera(view, np.zeros(3), TRAINED)


def test_a_dataset_under_camera_ranges_packs_into_the_critics_camera(tmp_path):
    import json

    from critic.data import pack_scenes
    from grasp_env.camera import CameraRanges
    from grasp_env.dataset.runner import generate_dataset

    preset = {
        "name": "ranges-tiny",
        "objects": ["bottle_00", "mug_00"],
        "styles": ["top_down"],
        "demos_per_unit": 1,
        "grasps_per_demo": 4,
        "views_per_elevation": 1,
        "candidate_samples": 800,
        "camera_ranges": CameraRanges(
            distance=(0.4, 0.8), fov_deg=(35.0, 70.0), target_height=(0.05, 0.13)
        ).to_dict(),
    }
    (tmp_path / "p.json").write_text(json.dumps(preset))
    generate_dataset(tmp_path / "p.json", tmp_path / "ds", workers=1, progress=False)
    scenes = pack_scenes(tmp_path / "ds", "train", progress=False, aim="content")
    assert scenes.rgb.shape[1:] == (3, 64, 64) and scenes.meta["aim"] == "content"
    assert (scenes.width, scenes.height) == (128, 128)
    fovs = []
    for proj in scenes.projection_matrix.numpy():
        fovs.append(np.degrees(2 * np.arctan(1.0 / proj[5])))
    # every view is the trained 45-degree camera zoomed to the trained distance
    assert all(20.0 < f < 60.0 for f in fovs) and np.ptp(fovs) > 1.0
    assert (scenes.mask.flatten(1).sum(1) > 10).all()  # every view still shows the object
    with pytest.raises(ValueError, match="aim must be one of"):
        pack_scenes(tmp_path / "ds", "train", progress=False, aim="centre")


def test_a_reshoot_packs_with_its_labels_and_the_views_resampled(critic_dataset, tmp_path):
    from critic.data import _resampled, pack_scenes
    from grasp_env.camera import CameraConfig, CameraRanges
    from grasp_env.dataset.runner import reshoot_dataset

    ranges = CameraRanges(distance=(0.35, 0.9), fov_deg=(35.0, 75.0))
    reshoot_dataset(critic_dataset, tmp_path / "cams", ranges, progress=False)
    source = pack_scenes(critic_dataset, "train", cache=False, progress=False)
    cams = pack_scenes(tmp_path / "cams", "train", cache=False, progress=False)
    for key in ("grasp_pose", "grasp_success", "grasp_scene", "scene_pose", "view_scene"):
        assert torch.equal(getattr(cams, key), getattr(source, key)), key
    assert cams.rgb.shape == source.rgb.shape  # resampled into the critic's own camera
    assert not torch.equal(cams.depth, source.depth)
    assert (cams.mask.flatten(1).sum(1) > 10).all()
    # A unit without views (no demonstration found) resamples to nothing, not to an error.
    empty = {"view_matrix": np.zeros((0, 16), np.float32)}
    none = _resampled(empty, np.zeros(0, bool), CameraConfig(), "view")
    assert none["rgb"].shape == (0, 128, 128, 3) and none["view"].shape == (0, 16)
