"""VRGrasp-v0's memory stays flat over long runs (issue 8: it grew ~50 kB per episode).

pybullet keeps a per-body copy of every object's compound collision shape until
`resetSimulation` (`grasp_env.sim.bodies`); the world rebuilds its scene before that memory
passes a budget (`grasp_env.sim.World.rebuild`). Resident memory is measured with psutil after
a warm-up long enough to fill the allocator's pools and reach the first rebuild.
"""

import gymnasium as gym
import numpy as np
import psutil
import pytest

import grasp_env

# The objects with the most convex hulls (teapots 200-300, sugarbowls ~150): before the fix each
# of their episodes left 60-130 kB behind.
HEAVY_OBJECTS = ("teapot_00", "teapot_01", "teapot_02", "teapot_03", "sugarbowl_00", "sugarbowl_01")


def _cycles(env, names, start: int, n: int) -> None:
    for k in range(start, start + n):
        env.reset(seed=k, options={"object": names[k % len(names)]})
        env.step(env.action_space.sample())


def _growth_per_cycle(names, warmup: int, measured: int) -> tuple[float, int]:
    env = gym.make("VRGrasp-v0")
    env.action_space.seed(0)
    process = psutil.Process()
    _cycles(env, names, 0, warmup)
    world = env.unwrapped.world
    rebuilds_before = getattr(world, "rebuilds", 0)
    before = process.memory_info().rss
    _cycles(env, names, warmup, measured)
    growth = process.memory_info().rss - before
    rebuilds = getattr(world, "rebuilds", 0) - rebuilds_before
    env.close()
    return growth / measured, rebuilds


def test_memory_per_episode_is_flat():
    """After warm-up, under 4 kB per reset/step cycle (the old code grew by ~100 kB here)."""
    per_cycle, rebuilds = _growth_per_cycle(HEAVY_OBJECTS, warmup=120, measured=300)
    assert per_cycle < 4096, f"resident memory grew {per_cycle / 1024:.1f} kB per episode"
    assert rebuilds >= 2  # the scene was rebuilt while measuring, so the budget was hit


@pytest.mark.slow
def test_memory_flat_over_5000_episodes_of_all_objects():
    """The issue's figure: after two passes over all 101 objects, < 5 MB over 5,000 cycles."""
    names = grasp_env.list_objects(None)
    assert len(names) == 101
    per_cycle, rebuilds = _growth_per_cycle(names, warmup=2 * len(names), measured=5000)
    growth_mb = per_cycle * 5000 / 2**20
    assert growth_mb < 5.0, f"resident memory grew {growth_mb:.1f} MB over 5,000 episodes"
    assert rebuilds > 30


def test_rebuilds_do_not_change_results():
    """An env rebuilding its scene before every object gives bit-identical episodes."""
    names = ("teapot_03", "mug_01", "plate_02", "bowl_04", "cup_00")
    fresh, rebuilding = gym.make("VRGrasp-v0"), gym.make("VRGrasp-v0")
    rebuilding.unwrapped.world.rebuild_budget_bytes = 0  # rebuild at every load
    rng = np.random.default_rng(5)
    for k, name in enumerate(names):
        (obs_a, info_a), (obs_b, info_b) = (
            e.reset(seed=k, options={"object": name}) for e in (fresh, rebuilding)
        )
        assert all(np.array_equal(obs_a[key], obs_b[key]) for key in obs_a)
        assert info_a["yaw_deg"] == info_b["yaw_deg"]
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        step_a, step_b = fresh.step(action), rebuilding.step(action)
        for key in ("outcome", "lift", "steps", "object_position"):
            assert step_a[4][key] == step_b[4][key]
    assert fresh.unwrapped.world.rebuilds == 0
    assert rebuilding.unwrapped.world.rebuilds == len(names) - 1
    fresh.close()
    rebuilding.close()
