"""Fixtures for the agents' tests: one VRGrasp-v0 observation and a fresh (untrained) critic."""

import gymnasium as gym
import pytest

import agents  # noqa: F401 - registers VRGraspCritic-v0
import grasp_env  # noqa: F401 - registers VRGrasp-v0


@pytest.fixture(scope="module")
def env():
    env = gym.make("VRGrasp-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def bottle_obs(env):
    obs, _ = env.reset(seed=0, options={"object": "bottle_00", "elevation": 30})
    return obs, env.unwrapped.placement_point


@pytest.fixture(scope="module")
def fresh_critic():
    """A freshly initialized baseline critic (the shipped weights may not exist yet)."""
    torch = pytest.importorskip("torch")
    from critic.api import GraspCritic
    from critic.models import OutcomeConfig, build_outcome

    torch.manual_seed(0)
    return GraspCritic(build_outcome(OutcomeConfig(kind="baseline")), {"kind": "baseline"})
