"""Load pybullet's own `KukaDiverseObjectEnv` without the old `gym` package.

The pybullet wheel ships `pybullet_envs.bullet.kuka_diverse_object_gym_env`, a grasping
environment written against the pre-Gymnasium `gym` API. Its import chain needs modules this
project does not (and must not) install:

* `gym`, `gym.spaces`, `gym.utils.seeding` (the env subclasses `gym.Env`, builds
  `spaces.Box`, calls `seeding.np_random(seed)` and compares `gym.__version__`);
* `pkg_resources.parse_version` (gone from setuptools >= 81);
* `distutils.dir_util` (imported, never used; gone from Python >= 3.12);
* the `pybullet_envs` and `pybullet_envs.bullet` package initialisers, which `import gym`,
  register every env with gym's registry and import a dozen unrelated environments.

`load_kuka_class()` puts minimal stand-ins for those into `sys.modules` (only for the ones that
are missing), imports the two env files from the wheel's directory, then removes every module it
added, so nothing leaks into the rest of the process. The class it returns keeps working: its
module holds its own references to the stand-ins.

The env talks to pybullet through the module-level client (no `physicsClientId`), that is the
default client 0. It must therefore own connection 0: create it before any other pybullet
connection in the process (`make_kuka_env` checks this).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.machinery
import importlib.util
import io
import os
import random
import sys
import time
import types

import numpy as np

__all__ = [
    "load_kuka_class",
    "make_kuka_env",
    "run_kuka_episodes",
    "kuka_data_available",
    "set_num_objects",
]

_KUKA_CLASS = None


def _module(name: str, package_path: str | None = None) -> types.ModuleType:
    mod = types.ModuleType(name)
    if package_path is not None:
        mod.__path__ = [package_path]
        mod.__spec__ = importlib.machinery.ModuleSpec(name, None, is_package=True)
        mod.__spec__.submodule_search_locations = [package_path]
    else:
        mod.__spec__ = importlib.machinery.ModuleSpec(name, None)
    return mod


def _fake_gym() -> dict[str, types.ModuleType]:
    """The parts of old gym the Kuka envs use: Env, spaces, utils.seeding, __version__."""
    from gymnasium import spaces as gymnasium_spaces

    gym = _module("gym", package_path="")

    class Env:
        """Stand-in for the old `gym.Env`: a plain base class."""

        metadata: dict = {}
        reward_range = (-float("inf"), float("inf"))
        spec = None

        def close(self) -> None:
            """Nothing to release by default."""

    gym.Env = Env
    # Above 0.9.6 the Kuka env skips its `_reset = reset` aliases for even older gym.
    gym.__version__ = "0.21.0"
    gym.spaces = gymnasium_spaces

    seeding = _module("gym.utils.seeding")

    def np_random(seed=None):
        """Old gym's seeding.np_random: a RandomState and the seed actually used."""
        if seed is None:
            seed = int.from_bytes(os.urandom(4), "little")
        seed = int(seed) % (2**32)
        return np.random.RandomState(seed), seed

    seeding.np_random = np_random
    utils = _module("gym.utils", package_path="")
    utils.seeding = seeding
    gym.utils = utils
    return {
        "gym": gym,
        "gym.spaces": gymnasium_spaces,
        "gym.utils": utils,
        "gym.utils.seeding": seeding,
    }


def _parse_version(text: str):
    try:
        from packaging.version import Version

        return Version(text)
    except ImportError:  # pragma: no cover - packaging ships with pip/setuptools
        return tuple(int(part) if part.isdigit() else 0 for part in str(text).split("."))


def _stubs(bullet_dir: str, envs_dir: str) -> dict[str, types.ModuleType]:
    stubs: dict[str, types.ModuleType] = {}
    if "gym" not in sys.modules:
        stubs.update(_fake_gym())
    try:
        import pkg_resources  # noqa: F401
    except ImportError:
        pkg = _module("pkg_resources")
        pkg.parse_version = _parse_version
        stubs["pkg_resources"] = pkg
    try:
        import distutils.dir_util  # noqa: F401
    except ImportError:
        distutils = _module("distutils", package_path="")
        dir_util = _module("distutils.dir_util")
        distutils.dir_util = dir_util
        stubs["distutils"] = distutils
        stubs["distutils.dir_util"] = dir_util
    # Bare packages, so importing a submodule does not run their gym-registering __init__.
    stubs["pybullet_envs"] = _module("pybullet_envs", package_path=envs_dir)
    stubs["pybullet_envs.bullet"] = _module("pybullet_envs.bullet", package_path=bullet_dir)
    return stubs


def load_kuka_class():
    """Import and return `KukaDiverseObjectEnv` from the pybullet wheel, via the stand-ins."""
    global _KUKA_CLASS
    if _KUKA_CLASS is not None:
        return _KUKA_CLASS
    spec = importlib.util.find_spec("pybullet_envs")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("pybullet_envs is not installed (it ships in the pybullet wheel)")
    envs_dir = list(spec.submodule_search_locations)[0]
    bullet_dir = os.path.join(envs_dir, "bullet")
    target = "pybullet_envs.bullet.kuka_diverse_object_gym_env"

    before_modules = set(sys.modules)
    before_path = list(sys.path)
    stubs = _stubs(bullet_dir, envs_dir)
    sys.modules.update(stubs)
    try:
        # kukaGymEnv prints its directory on import; keep stdout clean for the JSON report.
        with contextlib.redirect_stdout(io.StringIO()):
            module = importlib.import_module(target)
        cls = module.KukaDiverseObjectEnv
    finally:
        # Forget everything this import added: the stand-ins and the pybullet_envs modules
        # loaded under them (real stdlib modules such as pdb may stay). kuka.py and
        # kukaGymEnv.py also prepend their directories to sys.path; undo that.
        for name in set(sys.modules) - before_modules:
            if name in stubs or name.split(".")[0] in ("pybullet_envs", "gym"):
                del sys.modules[name]
        sys.path[:] = before_path

    class KukaDiverseObjectEnvShim(cls):
        """`KukaDiverseObjectEnv` that disconnects its own client, not client 0, on close."""

        def close(self) -> None:
            """Disconnect this env's pybullet connection (safe to call twice)."""
            import pybullet

            cid = getattr(self, "cid", None)
            if cid is not None and pybullet.isConnected(cid):
                pybullet.disconnect(cid)
            self.cid = None

        def __del__(self) -> None:  # the original disconnects the default client blindly
            with contextlib.suppress(Exception):
                self.close()

    KukaDiverseObjectEnvShim.__name__ = "KukaDiverseObjectEnv"
    _KUKA_CLASS = KukaDiverseObjectEnvShim
    return _KUKA_CLASS


def kuka_data_available() -> bool:
    """Whether the wheel's pybullet_data holds the 1000 random_urdfs objects the env draws."""
    import pybullet_data

    root = os.path.join(pybullet_data.getDataPath(), "random_urdfs")
    return os.path.isdir(root) and len(os.listdir(root)) > 0


# KukaDiverseObjectEnv's own defaults, spelled out so the benchmark can report them.
KUKA_CONFIG = {
    "renders": False,
    "isDiscrete": False,
    "removeHeightHack": False,
    "maxSteps": 8,
    "width": 48,
    "height": 48,
    "isTest": False,
    "numObjects": 5,
}


def set_num_objects(env, n: int) -> None:
    """Make the env drop `n` objects into the tray from its next `reset()` on.

    `KukaDiverseObjectEnv.reset` rebuilds its world (`resetSimulation`) and draws
    `self._numObjects` objects every time, so one env (it must own pybullet client 0, so a
    process has only one) can be measured in both configurations by switching this between
    episodes.
    """
    if int(n) < 1:
        raise ValueError(f"numObjects must be >= 1, got {n!r}")
    env._numObjects = int(n)


def make_kuka_env(seed: int = 0, **kwargs):
    """A headless `KukaDiverseObjectEnv` with its default settings (48x48 RGB, 8 steps).

    The env draws its objects and placements from the global `random` and `numpy.random`
    generators; both are seeded here. It must be the process's pybullet client 0.

    Args:
        seed: Seed for `random`, `numpy.random` and the env's own `seed()`.
        **kwargs: Overrides of the constructor's defaults.

    Returns:
        The env (call `close()` when done).
    """
    if not kuka_data_available():
        raise FileNotFoundError("pybullet_data/random_urdfs is missing from this pybullet wheel")
    cls = load_kuka_class()
    config = {**KUKA_CONFIG, **kwargs}
    random.seed(seed)
    np.random.seed(seed)
    env = cls(**config)
    if env.cid != 0:
        env.close()
        raise RuntimeError(
            "KukaDiverseObjectEnv calls pybullet without a client id, so it must own "
            f"connection 0, but it got {env.cid}: create it before any other pybullet client"
        )
    env.seed(seed)
    return env


def run_kuka_episodes(n: int, seed: int = 0, env=None, progress=None) -> dict:
    """Run `n` complete grasp episodes with uniform random actions and time them.

    An episode is `reset()` (`numObjects` random objects, five by default, see
    `set_num_objects`, dropped into the tray, 500 physics steps each, one 48x48 render) and
    then `step()` calls until `done`: the arm descends each step (the env's height hack) and,
    once low enough, closes and lifts (1000 physics steps), which ends the episode; otherwise
    it ends after `maxSteps` actions.

    Args:
        n: Number of episodes.
        seed: Seed for the env and the actions.
        env: An env from `make_kuka_env` to reuse (created, and closed, here if None).
        progress: Optional callable invoked once per finished episode.

    Returns:
        A dict with `episodes`, `seconds`, `episodes_per_s`, `steps_per_episode` (env steps),
        `grasp_success_rate`, `reset_ms` (mean time of `reset()`), and per episode
        `episode_seconds` and `episode_success` (lists).
    """
    own = env is None
    if own:
        env = make_kuka_env(seed)
    random.seed(seed)
    np.random.seed(seed)
    actions = np.random.RandomState(seed + 1)
    steps = 0
    successes = 0
    reset_seconds = 0.0
    episode_seconds: list[float] = []
    episode_success: list[bool] = []
    try:
        start = time.perf_counter()
        for _ in range(n):
            t0 = time.perf_counter()
            env.reset()
            reset_seconds += time.perf_counter() - t0
            done = False
            info: dict = {}
            while not done:
                action = actions.uniform(-1.0, 1.0, size=3)
                _, _, done, info = env.step(action)
                steps += 1
            successes += int(info.get("grasp_success", 0) > 0)
            episode_seconds.append(time.perf_counter() - t0)
            episode_success.append(bool(info.get("grasp_success", 0) > 0))
            if progress is not None:
                progress()
        seconds = time.perf_counter() - start
    finally:
        if own:
            env.close()
    return {
        "episodes": int(n),
        "seconds": seconds,
        "episodes_per_s": n / seconds if seconds > 0 else float("nan"),
        "steps_per_episode": steps / max(n, 1),
        "grasp_success_rate": successes / max(n, 1),
        "reset_ms": 1000.0 * reset_seconds / max(n, 1),
        "episode_seconds": episode_seconds,
        "episode_success": episode_success,
    }
