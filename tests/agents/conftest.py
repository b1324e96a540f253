"""Fixtures for the agents' tests: one VRGrasp-v0 observation and a fresh (untrained) critic."""

import pathlib
import sys

import gymnasium as gym
import pytest

# pytest puts tests/ on sys.path, where the folders tests/agents and tests/critic would pass for
# namespace packages named `agents` and `critic` (without their __init__, so `agents` would
# not register VRGraspCritic-v0). With the repository root on the path the real packages win.
_ROOT = str(pathlib.Path(__file__).resolve().parents[2])
if _ROOT not in sys.path:
    sys.path.append(_ROOT)
for _name in ("agents", "critic"):
    if _name in sys.modules and getattr(sys.modules[_name], "__file__", None) is None:
        del sys.modules[_name]

import agents  # noqa: E402, F401 - registers VRGraspCritic-v0
import grasp_env  # noqa: E402, F401 - registers VRGrasp-v0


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
