"""VRGraspClutterObjectCentric-v0: the target rule, the spaces, the pose map and determinism."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import grasp_env
from grasp_env.camera import backproject_depth
from grasp_env.envs.clutter_designs import (
    TARGET_ORDER,
    ClutterObjectCentricAction,
    TargetPicker,
    make_clutter_design_env,
    target_observation,
)
from grasp_env.envs.clutter_v0 import VRGraspClutterEnv
from grasp_env.envs.designs import object_centric_pose

KUKA = "kuka-test"  # few convex hulls per object: scenes settle fast


def _make(**kwargs):
    kwargs.setdefault("split", KUKA)
    kwargs.setdefault("num_objects", 3)
    return gym.make("VRGraspClutterObjectCentric-v0", **kwargs)


def _frame(segments: np.ndarray, depth: float = 0.5) -> dict:
    """A flat frame whose segment pixels all lie at the same depth straight below the camera."""
    from grasp_env.camera import CameraConfig, camera_matrices, make_viewpoint

    camera = CameraConfig(width=segments.shape[1], height=segments.shape[0])
    view, projection = camera_matrices(make_viewpoint(np.zeros(3), camera, 89.0, 0.0), camera)
    return {
        "depth": np.full(segments.shape + (1,), depth, dtype=np.float32),
        "mask": (segments > 0).astype(np.uint8)[:, :, None],
        "segmentation": segments.astype(np.int32)[:, :, None],
        "view_matrix": np.asarray(view, dtype=np.float32),
        "projection_matrix": np.asarray(projection, dtype=np.float32),
    }


def _three_segments() -> dict:
    """Segments 1 (left), 2 (centre), 3 (right) in a 64 x 64 top view; 4 is a sliver."""
    segments = np.zeros((64, 64), dtype=np.int32)
    segments[28:36, 4:12] = 1
    segments[28:36, 28:36] = 2
    segments[28:36, 50:60] = 3
    segments[0, 0:5] = 4  # 5 pixels: under TARGET_MIN_PIXELS
    return _frame(segments)


def test_registered_and_the_spaces_are_the_single_object_designs():
    assert "VRGraspClutterObjectCentric-v0" in grasp_env.ENV_IDS
    env = _make()
    single = gym.make("VRGraspObjectCentric-v0", observation="heightmap")
    assert env.action_space == single.action_space
    assert env.observation_space == single.observation_space
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["target"] in info["objects"]
    env.close()
    single.close()


def test_picker_goes_nearest_centre_first_and_skips_what_it_tried():
    frame = _three_segments()
    picker = TargetPicker("centre")
    centres = {
        sid: backproject_depth(
            frame["depth"],
            frame["view_matrix"],
            frame["projection_matrix"],
            frame["segmentation"][..., 0] == sid,
        )[:, :2].mean(axis=0)
        for sid in (1, 2, 3)
    }
    order = sorted(centres, key=lambda sid: np.hypot(*centres[sid]))
    assert order[0] == 2  # the centre segment
    assert picker.candidates(frame) == order  # the sliver (4) is no candidate
    # The same frame again (a failed attempt that moved nothing): the next candidate each time,
    # then the order starts again.
    assert [picker.choose(frame) for _ in range(4)] == [*order, order[0]]
    # An object left: the visible set changed, so the nearest is the first choice again.
    frame["segmentation"][frame["segmentation"] == order[0]] = 0
    assert picker.choose(frame) == order[1]
    picker.reset()
    assert picker.choose(_three_segments()) == order[0]
    assert TargetPicker().order == TARGET_ORDER == "highest"


def test_the_other_orders_take_the_top_of_a_pile_or_the_largest_segment():
    frame = _three_segments()
    frame["depth"][28:36, 50:60] = 0.45  # segment 3 is 5 cm nearer the camera above: higher
    frame["segmentation"][20:28, 4:12] = 1  # segment 1 is the largest
    assert TargetPicker("highest").choose(frame) == 3
    assert TargetPicker("largest").choose(frame) == 1
    with pytest.raises(ValueError, match="order must be one of"):
        TargetPicker("random")


def test_no_visible_object_is_target_zero_with_an_empty_mask():
    frame = _frame(np.zeros((32, 32), dtype=np.int32))
    assert TargetPicker().choose(frame) == 0
    assert not target_observation(frame, 0)["mask"].any()


def test_target_observation_masks_only_the_target():
    frame = _three_segments()
    out = target_observation(frame, 3)
    assert out["mask"].shape == frame["mask"].shape and out["mask"].dtype == np.uint8
    np.testing.assert_array_equal(out["mask"][..., 0], frame["segmentation"][..., 0] == 3)
    np.testing.assert_array_equal(out["depth"], frame["depth"])
    assert frame["mask"].sum() > out["mask"].sum()  # the input is untouched


def test_a_frame_without_segmentation_is_refused():
    frame = _three_segments()
    del frame["segmentation"]
    with pytest.raises(ValueError, match="segmentation"):
        TargetPicker().candidates(frame)


def test_the_step_tries_the_action_around_the_target():
    env = _make()
    _, info = env.reset(seed=3)
    design = env
    while not isinstance(design, ClutterObjectCentricAction):
        design = design.env
    action = np.array([0.1, -0.2, 0.8, 0.3, 0.0, 0.2], dtype=np.float32)  # 45 degrees down
    position, quaternion = object_centric_pose(action, design.visible)
    target = design.target
    _, _, _, _, step_info = env.step(action)
    np.testing.assert_allclose(step_info["position"], position, atol=1e-5)
    # The same approach (the gripper's z); the jaw's symmetry may flip the roll by pi.
    approach = Rotation.from_quat(quaternion).as_matrix()[:, 2]
    tried = Rotation.from_quat(step_info["quaternion"]).as_matrix()[:, 2]
    np.testing.assert_allclose(tried, approach, atol=1e-5)
    assert step_info["acted_on"] == target == info["target"]
    env.close()


def test_same_seed_same_round_and_scene_types_are_drawn():
    def play(seed):
        env = _make()
        obs, info = env.reset(seed=seed)
        records = [(info["scene"], info["target"], obs["heightmap"].tobytes())]
        done = False
        rng = np.random.default_rng(0)
        while not done:
            obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype("f4"))
            records.append((info["outcome"], info["target"], obs["heightmap"].tobytes()))
            done = terminated or truncated
        env.close()
        return records

    assert play(7) == play(7)
    env = _make(num_objects=1)
    drawn = {env.reset(seed=seed)[1]["scene"] for seed in range(8)}
    assert drawn == {"packed", "pile"}
    assert {env.reset(seed=s, options={"scene": "pile"})[1]["scene"] for s in range(3)} == {"pile"}
    env.close()


def test_bad_arguments_are_refused_clearly():
    with pytest.raises(ValueError, match="design must be one of"):
        make_clutter_design_env(design="clutter-top-down")
    with pytest.raises(ValueError, match="observation must be"):
        make_clutter_design_env(observation="compact")
    base = VRGraspClutterEnv(split=KUKA, num_objects=1)
    with pytest.raises(ValueError, match="scenes must be"):
        ClutterObjectCentricAction(base, scenes=("heap",))
    base.close()


def _spill_everything(env):
    """Every placed object 'left the workspace' at reset: the round placed none."""
    bodies = list(env._ids)
    env.world.remove_objects(bodies)
    return sorted(env._ids.pop(body) for body in bodies)


def test_a_round_that_placed_nothing_is_over_at_reset(monkeypatch):
    env = VRGraspClutterEnv(split=KUKA, num_objects=2)
    monkeypatch.setattr(env, "_remove_strays", lambda: _spill_everything(env))
    _, info = env.reset(seed=0)
    assert info["placed"] == info["remaining"] == 0
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(env.action_space.sample())
    env.close()


def test_the_design_draws_an_empty_round_again(monkeypatch):
    env = make_clutter_design_env(split=KUKA, num_objects=2)
    base = env.unwrapped
    real, seeds = base.reset, []

    def first_one_empty(*, seed=None, options=None):
        seeds.append(seed)
        if len(seeds) == 1:
            with monkeypatch.context() as patch:
                patch.setattr(base, "_remove_strays", lambda: _spill_everything(base))
                return real(seed=seed, options=options)
        return real(seed=seed, options=options)

    monkeypatch.setattr(base, "reset", first_one_empty)
    obs, info = env.reset(seed=4)
    assert seeds == [4, None] and info["remaining"] > 0 and info["target"] > 0
    env.step(env.action_space.sample())  # a round to play
    env.close()
