import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp_env.sim import FAST, REFERENCE, GripperConfig, TrialProtocol, World, get_protocol

TOP_DOWN = Rotation.from_euler("x", math.pi).as_quat()  # approach -Z, closing along world -Y
SIDE = Rotation.from_euler("ZYZ", [0.0, math.pi / 2, 0.0]).as_quat()  # approach +X


@pytest.fixture()
def world(box_urdf):
    w = World(FAST)
    w.load_object(str(box_urdf), (0.0, 0.0, 0.0005))
    assert w.settle()
    yield w
    w.close()


def test_settled_box_rests_on_the_table(world):
    state = world.object_state()
    assert abs(state.position[2]) < 5e-4  # hull + margin rests on z = 0
    assert abs(state.com[2] - 0.05) < 5e-4
    np.testing.assert_allclose(state.quaternion, [0, 0, 0, 1], atol=1e-4)


@pytest.mark.parametrize("protocol", [FAST, REFERENCE], ids=["fast", "reference"])
def test_top_grasp_succeeds_and_lifts(world, protocol):
    result = world.run_trial(np.array([0.0, 0.0, 0.085]), TOP_DOWN, protocol)
    assert result.outcome == "success", result
    assert result.lift > 0.12
    assert abs(result.opening_closed - 0.05) < 1e-3  # pads close on the 5 cm box
    assert result.contacts_left > 0 and result.contacts_right > 0


def test_grasp_beside_the_object_is_empty(world):
    result = world.run_trial(np.array([0.0, 0.10, 0.05]), TOP_DOWN)
    assert result.outcome == "empty"
    assert result.opening_closed < 0.002
    assert result.lift == pytest.approx(0.0, abs=1e-4)


def test_gripper_inside_the_object_is_a_collision(world):
    result = world.run_trial(np.array([0.02, 0.0, 0.05]), SIDE)  # palm inside the box
    assert result.outcome == "collision"
    assert result.min_distance < -0.005
    assert result.steps == 0
    below = world.run_trial(np.array([0.0, 0.0, 0.005]), TOP_DOWN)  # fingers in the table
    assert below.outcome == "collision"


def test_fingers_close_symmetrically(world):
    world.restore()
    gripper = world.gripper
    gripper.teleport(np.array([0.3, 0.3, 0.2]), TOP_DOWN, gripper.config.max_opening)
    gripper.drive_fingers(0.2)
    for _ in range(30):
        world._step()
    left, right = gripper.finger_positions()
    assert left > 0.01
    assert abs(left - right) < 2e-4


def test_trials_are_independent_of_history(world):
    pose = (np.array([0.0, 0.004, 0.08]), Rotation.from_euler("xz", [math.pi, 0.3]).as_quat())
    first = world.run_trial(*pose)
    for k in range(20):  # unrelated trials in between, some moving the object
        world.run_trial(np.array([0.0, 0.002 * k, 0.085]), TOP_DOWN)
    again = world.run_trial(*pose)
    assert again == first  # bit-identical measurements, not just the label


def test_two_worlds_give_identical_results(box_urdf):
    pose = (np.array([0.003, -0.002, 0.07]), Rotation.from_euler("xz", [math.pi, 0.5]).as_quat())
    results = []
    for _ in range(2):
        w = World(REFERENCE)
        w.load_object(str(box_urdf), (0.01, 0.0, 0.0005), (0, 0, math.sin(0.2), math.cos(0.2)))
        w.settle()
        results.append((w.object_state(), w.run_trial(*pose)))
        w.close()
    assert results[0] == results[1]


def test_close_twice_is_fine(box_urdf):
    w = World()
    w.close()
    w.close()


def test_restore_needs_settle(box_urdf):
    w = World()
    w.load_object(str(box_urdf), (0, 0, 0.0005))
    with pytest.raises(RuntimeError, match="settle"):
        w.restore()
    w.close()


def test_protocol_validation():
    with pytest.raises(ValueError, match="time_step"):
        TrialProtocol(time_step=0)
    with pytest.raises(ValueError, match="success_lift"):
        TrialProtocol(success_lift=0.2, lift_height=0.15)
    with pytest.raises(ValueError, match="unknown protocol"):
        get_protocol("careful")
    assert get_protocol("fast") is FAST
    with pytest.raises(ValueError, match=r"solver_iterations must be an int >= 1, got 0"):
        TrialProtocol(solver_iterations=0)
    with pytest.raises(ValueError, match=r"check_every must be an int >= 1, got 2.5"):
        TrialProtocol(check_every=2.5)
    with pytest.raises(ValueError, match="max_opening"):
        GripperConfig(max_opening=0.05)
    with pytest.raises(ValueError, match="grip_force"):
        GripperConfig(grip_force=float("nan"))


def test_world_after_close_says_closed(box_urdf):
    world = World()
    world.close()
    world.close()
    assert world.closed
    with pytest.raises(RuntimeError, match="closed"):
        world.load_object(str(box_urdf), (0.0, 0.0, 0.0))


def test_rebuild_frees_bodies_and_keeps_results(box_urdf):
    """Past its budget the world rebuilds its scene; trials come out bit-identical."""
    pose = (np.array([0.0, 0.0, 0.085]), TOP_DOWN)
    fresh = World(FAST)
    fresh.load_object(str(box_urdf), (0.0, 0.0, 0.0005))
    fresh.settle()
    expected = fresh.run_trial(*pose)
    per_body = fresh.unfreed_bytes
    assert 2000 < per_body < 10_000  # one body of a one-hull box
    fresh.close()

    world = World(FAST, rebuild_budget_bytes=3 * per_body)
    for k in range(7):
        world.load_object(str(box_urdf), (0.0, 0.0, 0.0005))
        assert world.unfreed_bytes <= 3 * per_body
        world.settle()
        assert world.run_trial(*pose) == expected, k
    assert world.rebuilds == 2  # loads 4 and 7 went past the budget
    assert world.object_id == 2  # ids start again after a rebuild: table 0, gripper 1
    world.close()
    with pytest.raises(ValueError, match="rebuild_budget_bytes"):
        World(rebuild_budget_bytes=-1)
