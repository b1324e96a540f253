"""grasp_env.envs.heightmap and the design envs' heightmap observation."""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401 - registers the envs
from grasp_env.envs.designs import wrap
from grasp_env.envs.heightmap import HEIGHTMAP_SIZE, HEIGHTMAP_WINDOW_M, cell_of


@pytest.fixture(scope="module")
def top_down():
    env = gym.make("VRGraspTopDown-v0", split="test", observation="heightmap")
    yield env
    env.close()


def test_the_grid_is_centred_on_the_visible_centroid():
    np.testing.assert_allclose(cell_of([0.0, 0.0]), [HEIGHTMAP_SIZE / 2] * 2)
    np.testing.assert_allclose(cell_of([-HEIGHTMAP_WINDOW_M / 2, 0.0]), [0.0, 32.0])
    assert HEIGHTMAP_WINDOW_M / HEIGHTMAP_SIZE == pytest.approx(0.005)


@pytest.mark.parametrize("name", ["mug_01", "bottle_06", "plate_00"])
def test_the_map_shows_the_object_on_the_table_and_what_it_hides(top_down, name):
    obs, _ = top_down.reset(seed=4, options={"object": name})
    assert top_down.observation_space.contains(obs)
    heights, on_object, seen = np.moveaxis(obs["heightmap"], -1, 0)
    design = top_down.env
    while not hasattr(design, "visible"):
        design = design.env
    # The object's highest cell is its highest visible point (the top of the visible box).
    assert heights[on_object > 0].max() == pytest.approx(design.visible.top, abs=1e-5)
    table = (seen > 0) & (on_object == 0) & (heights < 0.01)
    assert table.sum() > 0.5 * HEIGHTMAP_SIZE**2  # most of the window is bare table
    assert np.abs(heights[table]).max() < 0.002
    assert (seen == 0).sum() > 0  # the object's shadow: occluded table behind it
    reach, low, high, opening, finger = obs["scale"]
    assert low == pytest.approx(0.028) and high >= low
    assert (opening, finger) == pytest.approx((0.11, 0.05))
    assert reach == pytest.approx(design.visible.reach)


def test_the_heightmap_needs_an_object_centric_design():
    with pytest.raises(ValueError, match="needs design 'top-down' or 'object-centric'"):
        wrap(gym.make("VRGrasp-v0"), "full", "heightmap")
    env = gym.make("VRGraspObjectCentric-v0", observation="heightmap")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs["heightmap"].shape == (64, 64, 3)
    env.close()
