"""VRGrasp-v0 on headless machines, after rejected calls and after close() (issue 8)."""

import json
import os
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  registers VRGrasp-v0
from grasp_env.envs import VRGraspEnv
from grasp_env.outcomes import OUTCOMES
from grasp_env.sim import DisplayUnavailableError, World, display_problem

linux_only = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="only Linux needs an X display"
)


# -- render_mode="human" without a display ------------------------------------------------------
@linux_only
@pytest.mark.parametrize(
    "environ, expected",
    [
        ({}, "DISPLAY environment variable is empty"),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "only WAYLAND_DISPLAY is set"),
        ({"DISPLAY": ":9731"}, "no X server accepts connections"),  # nobody listens there
        ({"DISPLAY": "not a display"}, "not an X display name"),
    ],
)
def test_display_problem_names_what_is_missing(environ, expected):
    assert expected in display_problem(environ, timeout=1.0)


def test_human_mode_without_display_fails_fast_with_advice(monkeypatch):
    """Checked before pybullet's GUI connect (which would hang here), in the constructor."""
    if sys.platform.startswith("linux"):
        monkeypatch.delenv("DISPLAY", raising=False)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    elif display_problem() is None:
        pytest.skip("this machine has a display")
    for make in (
        lambda: gym.make("VRGrasp-v0", render_mode="human"),
        lambda: VRGraspEnv(render_mode="human"),
        lambda: World(gui=True),
    ):
        with pytest.raises(DisplayUnavailableError, match="xvfb-run") as caught:
            make()
        message = str(caught.value)
        assert "display" in message and ("rgb_array" in message or "gui=False" in message)


CHECK_ENV_SCRIPT = textwrap.dedent(
    """
    import json, time
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    import grasp_env
    from grasp_env.sim import DisplayUnavailableError

    env = gym.make("VRGrasp-v0")
    t0 = time.perf_counter()
    try:
        check_env(env)  # render checks included: it makes the env in every declared mode
        outcome = "passed"
    except DisplayUnavailableError as err:
        outcome = "DisplayUnavailableError: " + str(err)
    env.close()
    print(json.dumps({"outcome": outcome, "seconds": time.perf_counter() - t0}))
    """
)


@linux_only
def test_full_check_env_headless_fails_fast_never_hangs():
    """Gymnasium's check_env with render checks, in a child with the display variables removed.

    A child process with a hard timeout: if the display check ever let pybullet's GUI connect
    through, the child would hang, and the timeout turns that into a failure, not a stuck suite.
    """
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run(
        [sys.executable, "-c", CHECK_ENV_SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["outcome"].startswith("DisplayUnavailableError"), report
    assert "rgb_array" in report["outcome"] and "xvfb-run" in report["outcome"]
    # Everything before the render checks (resets, steps, determinism) ran; the failure is fast.
    assert report["seconds"] < 120


# -- rejected calls ----------------------------------------------------------------------------
def test_env_keeps_working_after_a_rejected_first_reset_through_gym_make():
    """Issue 8: Gymnasium 1.4.0's passive checker broke the first step after a failed reset."""
    env = gym.make("VRGrasp-v0")
    with pytest.raises(KeyError, match="mug_09"):
        env.reset(options={"object": "mug_99"})  # a typo
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker runs on the next reset and step, silently
        obs, info = env.reset(seed=0, options={"object": "mug_00"})
        assert info["object"] == "mug_00"
        with pytest.raises(ValueError, match="finite"):
            env.step(np.full(6, np.nan, dtype=np.float32))  # a rejected first step, too
        _, reward, terminated, truncated, step_info = env.step(env.action_space.sample())
        assert terminated and not truncated and step_info["outcome"] in OUTCOMES
        obs, info = env.reset(seed=1)
        env.step(env.action_space.sample())
    env.close()


def test_checker_still_checks_after_a_rejected_reset():
    """The guard re-arms Gymnasium's checker; it does not switch it off."""
    from gymnasium.wrappers import PassiveEnvChecker

    env = gym.make("VRGrasp-v0")
    checker = env
    while not isinstance(checker, PassiveEnvChecker):
        checker = checker.env
    with pytest.raises(ValueError, match="split"):
        env.reset(options={"split": "validation"})
    assert checker.checked_reset is False
    env.reset(seed=0, options={"object": "cup_00"})
    assert checker.checked_reset is True and checker._previous_data is not None
    env.step(env.action_space.sample())
    assert checker.checked_step is True
    env.close()


def test_disabled_checker_and_spec_round_trip():
    env = gym.make("VRGrasp-v0", disable_env_checker=True)
    with pytest.raises(KeyError):
        env.reset(options={"object": "mug_99"})
    env.reset(seed=0, options={"object": "mug_00"})
    env.step(env.action_space.sample())
    again = gym.make(env.spec)  # the guard is recorded once in the spec, not stacked
    assert str(again).count("CheckerResetGuard") == 1
    for e in (env, again):
        e.close()


# -- after close() -----------------------------------------------------------------------------
@pytest.mark.parametrize("through_make", [True, False], ids=["gym.make", "direct"])
def test_calls_after_close_say_the_env_is_closed(through_make):
    env = gym.make("VRGrasp-v0", render_mode="rgb_array") if through_make else VRGraspEnv()
    env.reset(seed=0, options={"object": "bowl_00"})
    env.close()
    env.close()  # still fine
    assert env.unwrapped.closed
    u = env.unwrapped
    calls = {
        "reset": lambda: env.reset(seed=0),
        "step": lambda: env.step(np.zeros(6, dtype=np.float32)),
        "render": env.render,
        "grasp": lambda: u.grasp(np.array([0.0, 0.0, 0.1]), np.array([1.0, 0.0, 0.0, 0.0])),
    }
    for name, call in calls.items():
        with pytest.raises(RuntimeError, match=rf"{name}\(\) on a closed VRGraspEnv") as caught:
            call()
        assert "gym.make" in str(caught.value) and "Not connected" not in str(caught.value)
