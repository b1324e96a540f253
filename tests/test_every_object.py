"""Every object can be grasped, missed and settled: one per category by default, all 101 slow."""

import numpy as np
import pytest

from grasp_env.objects import CATEGORIES, get_object, list_objects
from grasp_env.planning import mesh_grasp_candidates
from grasp_env.sim import World

ONE_PER_CATEGORY = [list_objects(category=c)[0] for c in CATEGORIES]
ALL = list_objects()
MAX_TRIES = 25  # collision-free mesh grasps tried (best-ranked first) before giving up


@pytest.fixture(scope="module")
def world():
    w = World()
    yield w
    w.close()


def _check_object(world, name):
    asset = get_object(name)
    yaw = 0.7
    world.load_object(
        str(asset.urdf_path), (0.01, -0.01, 0.0005), (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))
    )
    # Settling: comes to rest upright, on the table, where it was put.
    assert world.settle(), f"{name} did not come to rest"
    state = world.object_state()
    assert abs(state.position[2]) < 2e-3, f"{name} sank or floats: z={state.position[2]:.4f}"
    assert np.linalg.norm(np.asarray(state.position[:2]) - [0.01, -0.01]) < 5e-3
    up = np.asarray(world.client.getMatrixFromQuaternion(state.quaternion)).reshape(3, 3)[:, 2]
    assert up[2] > 0.999, f"{name} tipped over"

    # A grasp computed from the mesh succeeds (among the best-ranked collision-free ones).
    rng = np.random.default_rng(0)
    grasps = mesh_grasp_candidates(
        name, np.asarray(state.position), np.asarray(state.quaternion), rng
    )
    tried, outcomes = 0, []
    success = None
    for pos, quat in zip(grasps.positions, grasps.quaternions, strict=False):
        if world.pregrasp_collides(pos, quat):
            continue
        result = world.run_trial(pos, quat)
        outcomes.append(result.outcome)
        tried += 1
        if result.success:
            success = (pos, quat)
            break
        if tried >= MAX_TRIES:
            break
    assert success is not None, f"{name}: no success in {tried} mesh grasps: {outcomes}"

    # The same grasp 10 cm to the side (away from the object) closes on nothing.
    pos, quat = success
    away = np.asarray(pos[:2]) - np.asarray(state.com[:2])
    away = away / max(np.linalg.norm(away), 1e-9)
    # 10 cm beyond the object's outline, at the same height and orientation.
    shifted = np.array(pos, dtype=float)
    shifted[:2] = np.asarray(state.com[:2]) + (asset.radius + 0.10) * away
    result = world.run_trial(shifted, quat)
    assert result.outcome == "empty", f"{name}: beside the object gave {result.outcome}"


@pytest.mark.parametrize("name", ONE_PER_CATEGORY)
def test_one_object_per_category(world, name):
    _check_object(world, name)


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_every_object(world, name):
    _check_object(world, name)
