"""RL algorithms room: the registry of SB3 algorithms and the settings each is built with (SB3).

An `Algorithm` is a name, an SB3 class and the keyword arguments that class is built with here
(one named set per algorithm, as rl-baselines3-zoo keeps its hyperparameter files), on top of
`COMMON_KWARGS`. `RLConfig.algo` picks an entry, `RLConfig.algo_kwargs` overrides its keywords,
and `Algorithm.settings` merges and checks them: those effective settings are what a run is
built with and what its ``config.json`` records. Adding an algorithm is one call::

    from sb3_contrib import TQC
    from agents.rl import OneStepReplayBuffer, register_algorithm

    register_algorithm("tqc", TQC, {"buffer_size": 20_000, "learning_starts": 1_000,
                                    "batch_size": 64, "replay_buffer_class": OneStepReplayBuffer})

after which ``RLConfig(algo="tqc")``, `train` and `load_policy` know it (in the process that
made the call; ``vrgrasp rl`` knows the entries registered here).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
from stable_baselines3.common.noise import ActionNoise

from agents.rl.buffers import OneStepReplayBuffer
from agents.rl.qtopt import ACTION_SIZES, QTOpt
from grasp_env.envs.clutter_designs import CLUTTER_DESIGN_IDS
from grasp_env.validation import positive_int

__all__ = [
    "COMMON_KWARGS",
    "MAX_BATCH_SIZE",
    "MAX_BUFFER_SIZE",
    "MAX_LAYER_WIDTH",
    "MAX_UPDATES",
    "RESERVED_KWARGS",
    "Algorithm",
    "algorithm_names",
    "get_algorithm",
    "register_algorithm",
]

COMMON_KWARGS: Mapping[str, Any] = MappingProxyType({"learning_rate": 3e-4, "gamma": 0.0})
"""Settings every algorithm starts from (where its class takes them). ``gamma = 0``: the return
of a one-step episode is its one reward (SB3 accepts it)."""
RESERVED_KWARGS: frozenset[str] = frozenset(
    {"policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model"}
)
"""Constructor arguments a run sets itself (from `RLConfig`'s run-level fields)."""
POLICY_KWARGS_RESERVED: frozenset[str] = frozenset(
    {"features_extractor_class", "features_extractor_kwargs", "normalize_images"}
)
"""``policy_kwargs`` keys the run sets itself (`GraspFeatures` with ``RLConfig.features_dim``)."""

MAX_BUFFER_SIZE = 1_000_000
"""Most transitions a buffer may hold: an off-policy ``buffer_size``, and PPO's rollout
``n_steps * n_envs``. SB3's own default; at VRGrasp-v0's 128 x 128 observation a transition
takes about 131 kB, so a full buffer would need 131 GB: the bound stops a typo or a crafted
``config.json`` before it allocates, it does not promise that what it lets through fits."""
MAX_BATCH_SIZE = 65_536
"""Largest ``batch_size`` (the runs here use 64)."""
MAX_UPDATES = 10_000
"""Largest ``n_epochs`` and ``gradient_steps`` (updates per rollout or per step)."""
MAX_LAYER_WIDTH = 4_096
"""Widest layer ``policy_kwargs`` may ask for (``net_arch`` entries, QT-Opt's ``hidden``), and
most ``cem_samples``; at most `MAX_LAYERS` layers per network."""
MAX_LAYERS = 16
"""Most layers per network in ``policy_kwargs["net_arch"]``."""

Check = Callable[[Mapping[str, Any], int], None]
"""An algorithm's own check of its effective settings and ``n_envs``; raises ValueError."""


def _number(name: str, value: Any, low: float, high: float, low_open: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and (low < value if low_open else low <= value) and value <= high):
        interval = f"{'(' if low_open else '['}{low}, {high}]"
        raise ValueError(f"{name} must be a number in {interval}, got {value!r}")


def _train_freq(name: str, value: Any) -> None:
    if isinstance(value, (list, tuple)):  # SB3's (frequency, unit)
        if len(value) != 2 or value[1] not in ("step", "episode"):
            raise ValueError(f"{name} must be an int or [int, 'step' | 'episode'], got {value!r}")
        value = value[0]
    positive_int(name, value)


def _ent_coef(name: str, value: Any) -> None:
    if isinstance(value, str) and value.startswith("auto"):  # SAC's learned coefficient
        return
    _number(name, value, 0.0, math.inf)


def _widths(name: str, value: Any) -> None:
    """A ``net_arch``: a list of layer widths, or a dict of such lists (``pi``, ``vf``, ``qf``)."""
    nets = value.items() if isinstance(value, Mapping) else [("", value)]
    for key, widths in nets:
        where = f"{name}[{key!r}]" if key else name
        if not isinstance(widths, (list, tuple)) or len(widths) > MAX_LAYERS:
            raise ValueError(
                f"{where} must be a list of at most {MAX_LAYERS} layer widths, got {widths!r}"
            )
        for width in widths:
            positive_int(f"{where} layer width", width, 1, MAX_LAYER_WIDTH)


def _policy_kwargs(name: str, value: Any) -> None:
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict, got {value!r}")
    taken = sorted(POLICY_KWARGS_RESERVED & set(value))
    if taken:
        raise ValueError(f"{name} may not set {taken}: the run sets them (RLConfig.features_dim)")
    if "net_arch" in value:
        _widths(f"{name} net_arch", value["net_arch"])
    for key in ("hidden", "cem_samples"):  # QT-Opt's network width and CEM's samples
        if key in value:
            positive_int(f"{name} {key}", value[key], 1, MAX_LAYER_WIDTH)


def _subclass(base: type) -> Callable[[str, Any], None]:
    """A check that a setting is None (SB3's default) or a class deriving from ``base``."""

    def check(name: str, value: Any) -> None:
        if value is not None and not (isinstance(value, type) and issubclass(value, base)):
            raise ValueError(
                f"{name} must be None or a subclass of SB3's {base.__name__} (a class given in "
                f"Python: a config.json cannot name one), got {value!r}"
            )

    return check


def _action_noise(name: str, value: Any) -> None:
    if value is not None and not isinstance(value, ActionNoise):
        raise ValueError(f"{name} must be None or an SB3 ActionNoise, got {value!r}")


def _mapping(name: str, value: Any) -> None:
    if value is not None and not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict, got {value!r}")


_CHECKS: Mapping[str, Callable[[str, Any], None]] = MappingProxyType(
    {
        "learning_rate": lambda n, v: _number(n, v, 0.0, 1.0, low_open=True),
        "gamma": lambda n, v: _number(n, v, 0.0, 1.0),
        "gae_lambda": lambda n, v: _number(n, v, 0.0, 1.0),
        "tau": lambda n, v: _number(n, v, 0.0, 1.0),
        "clip_range": lambda n, v: _number(n, v, 0.0, math.inf, low_open=True),
        "ent_coef": _ent_coef,
        "n_steps": lambda n, v: positive_int(n, v, 1, MAX_BUFFER_SIZE),
        "batch_size": lambda n, v: positive_int(n, v, 1, MAX_BATCH_SIZE),
        "n_epochs": lambda n, v: positive_int(n, v, 1, MAX_UPDATES),
        "buffer_size": lambda n, v: positive_int(n, v, 1, MAX_BUFFER_SIZE),
        "gradient_steps": lambda n, v: positive_int(n, v, 1, MAX_UPDATES),
        "learning_starts": lambda n, v: positive_int(n, v, 0),
        "train_freq": _train_freq,
        "policy_kwargs": _policy_kwargs,
        "replay_buffer_class": _subclass(ReplayBuffer),
        "rollout_buffer_class": _subclass(RolloutBuffer),
        "replay_buffer_kwargs": _mapping,
        "rollout_buffer_kwargs": _mapping,
        "action_noise": _action_noise,
    }
)
"""Checks of the settings SB3 algorithms share, applied wherever the key is set."""


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """One registered algorithm: its SB3 class and the settings it is built with.

    Attributes:
        name (str): Its name in `RLConfig.algo`, run folders and TensorBoard: lower case
            letters, digits, ``_`` or ``-``.
        cls (type): The SB3 algorithm class (a `BaseAlgorithm` subclass).
        kwargs (Mapping[str, Any]): Constructor keywords on top of `COMMON_KWARGS`; any of
            ``cls``'s parameters except `RESERVED_KWARGS`. Defaults to none.
        check (Check | None): Extra checks of the effective settings and ``n_envs`` (raising
            ValueError). Defaults to None.
        features (bool): Whether the policy reads observations through a features extractor
            (SB3's ``features_extractor_class``): a run then gives it `GraspFeatures`. False for
            a policy with its own network (`QTOpt`). Defaults to True.
        designs (tuple[str, ...] | None): The action designs it acts in; None: any.
        observations (tuple[str, ...] | None): The observations it reads; None: any.
    """

    name: str
    cls: type[BaseAlgorithm]
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    check: Check | None = None
    features: bool = True
    designs: tuple[str, ...] | None = None
    observations: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not re.fullmatch(r"[a-z][a-z0-9_-]*", self.name):
            raise ValueError(f"an algorithm name must be lower case [a-z0-9_-], got {self.name!r}")
        if not (isinstance(self.cls, type) and issubclass(self.cls, BaseAlgorithm)):
            raise TypeError(f"Algorithm.cls must be an SB3 algorithm class, got {self.cls!r}")
        object.__setattr__(self, "kwargs", MappingProxyType(dict(self.kwargs)))
        self._known(self.kwargs, "Algorithm.kwargs")

    @property
    def allowed_keys(self) -> tuple[str, ...]:
        """The settings ``cls`` takes: its constructor's parameters less `RESERVED_KWARGS`."""
        params = inspect.signature(self.cls.__init__).parameters.values()
        named = (p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
        return tuple(sorted(set(named) - RESERVED_KWARGS - {"self"}))

    def _known(self, kwargs: Mapping[str, Any], where: str) -> None:
        allowed = self.allowed_keys
        for key in kwargs:
            if key not in allowed:
                raise ValueError(
                    f"{where}: {self.name} has no setting {key!r}; allowed: {', '.join(allowed)}"
                )

    def settings(self, overrides: Mapping[str, Any] | None = None, n_envs: int = 1) -> dict:
        """The effective SB3 keyword arguments: `COMMON_KWARGS`, then ``kwargs``, then overrides.

        ``policy_kwargs`` dicts merge key by key rather than replace each other.

        Args:
            overrides: Settings to change (`RLConfig.algo_kwargs`). Defaults to none.
            n_envs: The run's number of envs, for checks that need it. Defaults to 1.

        Returns:
            A new dict of constructor keywords (no `RESERVED_KWARGS`).

        Raises:
            ValueError: Naming the setting, for an unknown key or a bad value.
        """
        overrides = dict(overrides or {})
        self._known(overrides, "RLConfig.algo_kwargs")
        allowed = self.allowed_keys
        merged = {k: v for k, v in COMMON_KWARGS.items() if k in allowed}
        merged.update(self.kwargs)
        policy_kwargs = {**merged.get("policy_kwargs", {}), **overrides.get("policy_kwargs", {})}
        merged.update(overrides)
        if policy_kwargs:
            merged["policy_kwargs"] = policy_kwargs
        for key, value in merged.items():
            if key in _CHECKS:
                _CHECKS[key](f"{self.name} setting {key}", value)
        if self.check is not None:
            self.check(merged, n_envs)
        return merged


def _check_ppo(settings: Mapping[str, Any], n_envs: int) -> None:
    # SB3 normalizes the advantages over each minibatch: one sample has no spread.
    positive_int("ppo setting batch_size", settings.get("batch_size", 64), 2)
    n_steps = settings.get("n_steps", 2048)
    if n_steps * n_envs < 2:
        raise ValueError(f"ppo needs n_steps * n_envs > 1, got {n_steps} * {n_envs}")
    if n_steps * n_envs > MAX_BUFFER_SIZE:
        raise ValueError(
            f"ppo's rollout n_steps * n_envs must be at most MAX_BUFFER_SIZE = "
            f"{MAX_BUFFER_SIZE:_} transitions, got {n_steps} * {n_envs}"
        )


def _check_qtopt(settings: Mapping[str, Any], n_envs: int) -> None:
    if settings.get("gamma", 0.0) != 0.0:
        raise ValueError(
            "qtopt setting gamma must be 0: it learns each attempt as its own decision (the "
            f"target is the reward), got {settings['gamma']!r}"
        )


_REGISTRY: dict[str, Algorithm] = {}


def register_algorithm(
    name: str,
    cls: type[BaseAlgorithm],
    kwargs: Mapping[str, Any] | None = None,
    check: Check | None = None,
    *,
    replace: bool = False,
    features: bool = True,
    designs: tuple[str, ...] | None = None,
    observations: tuple[str, ...] | None = None,
) -> Algorithm:
    """Make an SB3 algorithm available to `RLConfig`, `train` and `load_policy` by name.

    Args:
        name: The name (`Algorithm.name`).
        cls: The SB3 algorithm class.
        kwargs: Its settings on top of `COMMON_KWARGS`. Defaults to SB3's own defaults.
        check: Extra checks of the effective settings (`Algorithm.check`). Defaults to None.
        replace: Replace an entry of the same name. Defaults to False.
        features: Whether its policy takes a features extractor (`Algorithm.features`).
            Defaults to True.
        designs: The action designs it acts in (`Algorithm.designs`). Defaults to any.
        observations: The observations it reads (`Algorithm.observations`). Defaults to any.

    Returns:
        The registered entry.

    Raises:
        ValueError: If ``name`` is taken (and ``replace`` is false), or the settings are bad.
        TypeError: If ``cls`` is not an SB3 algorithm class.
    """
    algorithm = Algorithm(name, cls, kwargs or {}, check, features, designs, observations)
    if name in _REGISTRY and not replace:
        raise ValueError(f"algorithm {name!r} is registered already; pass replace=True")
    algorithm.settings()  # its own defaults must pass the checks
    _REGISTRY[name] = algorithm
    return algorithm


def get_algorithm(name: str) -> Algorithm:
    """The registered algorithm called ``name``.

    Raises:
        ValueError: If there is none, listing the registered names.
    """
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(f"RLConfig.algo must be one of {algorithm_names()}, got {name!r}")
    return _REGISTRY[name]


def algorithm_names() -> tuple[str, ...]:
    """The registered algorithms' names, in registration order."""
    return tuple(_REGISTRY)


# Short PPO rollouts (an episode is one grasp); a small SAC buffer (memory: OneStepReplayBuffer).
register_algorithm(
    "ppo", PPO, {"n_steps": 64, "batch_size": 64, "n_epochs": 4, "ent_coef": 0.0}, _check_ppo
)
register_algorithm(
    "sac",
    SAC,
    {
        "buffer_size": 20_000,  # about 131 kB per transition (OneStepReplayBuffer)
        "learning_starts": 1_000,
        "batch_size": 64,
        "train_freq": 1,
        "gradient_steps": 1,
        "replay_buffer_class": OneStepReplayBuffer,
    },
)
register_algorithm(
    "qtopt",
    QTOpt,
    {
        "learning_rate": 1e-3,
        "buffer_size": 30_000,  # about 50 kB per transition (the heightmap observation)
        "learning_starts": 1_000,
        "batch_size": 64,
        "train_freq": 1,
        "gradient_steps": 1,
        "replay_buffer_class": OneStepReplayBuffer,
    },
    _check_qtopt,
    features=False,
    designs=(*ACTION_SIZES, *CLUTTER_DESIGN_IDS),
    observations=("heightmap",),
)
"""QT-Opt (`agents.rl.qtopt`): a Q-network over the height map, CEM; each attempt its own
decision (gamma 0), in the single-object designs and in clutter rounds."""
