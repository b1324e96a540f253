"""RL run room: `RLConfig`, what one run is (algorithm, reward, design, budget, seeds, overrides).

Pure data and checks; the algorithm's settings come from `agents.rl.algorithms`, the action
designs and observations from `grasp_env.envs.designs`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from agents.rl.algorithms import Algorithm, get_algorithm
from agents.wrappers import REWARD_CRITIC
from grasp_env.envs.clutter_designs import CLUTTER_DESIGN_IDS
from grasp_env.envs.designs import DESIGN_IDS, OBSERVATIONS
from grasp_env.validation import positive_int

__all__ = [
    "CLUTTER_DESIGNS",
    "DESIGNS",
    "FEATURES",
    "MAX_FEATURES_DIM",
    "MAX_N_ENVS",
    "MAX_STEPS",
    "MAX_TORCH_THREADS",
    "OBSERVATIONS",
    "REWARDS",
    "REWARD_CRITIC",
    "SPLITS",
    "VECS",
    "RLConfig",
]

REWARDS: tuple[str, ...] = ("sim", "critic")
CLUTTER_DESIGNS: tuple[str, ...] = tuple(CLUTTER_DESIGN_IDS)
"""The designs that play clutter rounds (`grasp_env.envs.clutter_designs`): the simulated
reward, the height-map observation and the pools ``"train"``, ``"training"`` or ``"test"``."""
DESIGNS: tuple[str, ...] = (*DESIGN_IDS, *CLUTTER_DESIGNS)
"""Every design a run can train in: the single-object ones, then the clutter ones."""
VECS: tuple[str, ...] = ("subproc", "dummy")
SPLITS: tuple[str, ...] = ("train", "test", "all", "training")
"""The objects a run trains on; ``"training"`` (every trainable object: the tableware's train and
``"diverse-train"``) is a clutter pool, for the clutter designs only."""
FEATURES: tuple[str, ...] = ("grasp", "critic-encoder")
"""The features extractors a policy can read its observation through (`RLConfig.features`)."""
# `REWARD_CRITIC` (agents.wrappers) is the critic an RL run uses when it names none
# (`RLConfig.critic`), not `critic.RECOMMENDED`: the recorded RL curves and the shipped
# policies' records were made with it (their config.json name it), so a run with the defaults
# repeats them; a run that wants the recommended critic names it (critic="generalist").
MAX_STEPS = 100_000_000
"""Most environment steps a run may ask for (`RLConfig.steps`, ``checkpoint_every``,
``learning_starts``); the recorded runs took 50 000 to 300 000."""
MAX_N_ENVS = 64
"""Most parallel envs (`RLConfig.n_envs`): each is a process with its own simulator, and SB3's
buffers hold ``n_envs`` slots per step."""
MAX_FEATURES_DIM = 4_096
"""Largest features extractor output (`RLConfig.features_dim`; the runs here use 256)."""
MAX_TORCH_THREADS = 256
"""Most torch threads per process (`RLConfig.torch_threads`)."""
_BOUNDS = (
    ("steps", 1, MAX_STEPS),
    ("n_envs", 1, MAX_N_ENVS),
    ("features_dim", 1, MAX_FEATURES_DIM),
    ("checkpoint_every", 1, MAX_STEPS),
    ("torch_threads", 1, MAX_TORCH_THREADS),
)
_LEGACY_PREFIXES = ("ppo_", "sac_")


@dataclasses.dataclass(frozen=True)
class RLConfig:
    """One RL run: algorithm, reward, budget, seed, and overrides of the algorithm's settings.

    The algorithm's own settings (PPO's ``n_steps``, SAC's ``buffer_size``, the shared
    ``learning_rate`` and ``gamma``, ...) are SB3 keyword arguments kept per algorithm in
    `agents.rl.algorithms`; ``algo_kwargs`` changes some of them and `settings` gives them all.

    Attributes:
        algo (str): A registered algorithm (`agents.rl.algorithm_names`: ``"ppo"``, ``"sac"``,
            ...). Defaults to ``"ppo"``.
        reward (str): ``"sim"`` (the simulated trial, ``VRGrasp-v0``) or ``"critic"`` (the
            critic's probability, ``VRGraspCritic-v0``, no physics). Defaults to ``"sim"``.
        critic (str): The critic for ``reward="critic"`` and ``features="critic-encoder"``:
            ``"geometry-aware"``, ``"baseline"``, another shipped name or a checkpoint path;
            for the reward the training process loads it once and scores all envs' episodes
            in one batched call per step (`agents.rl.make_vec_env`). A run's record names it
            as given; `load_policy` reads a path relative to the run folder, inside it.
            Defaults to `REWARD_CRITIC` (``"geometry-aware"``: the recorded RL figures'
            critic, not `critic.RECOMMENDED`).
        steps (int): Environment steps (= episodes) to train, at most `MAX_STEPS`; on-policy
            algorithms round up to whole rollouts of ``n_steps * n_envs``. Defaults to 50 000.
        n_envs (int): Parallel envs, at most `MAX_N_ENVS`. Defaults to 2.
        vec (str): ``"subproc"`` (one process per env) or ``"dummy"`` (in this process).
            Defaults to ``"subproc"``.
        seed (int): Seeds everything (see `agents.rl`). Defaults to 0.
        split (str): Objects trained on: ``"train"``, ``"test"`` or ``"all"``; for a clutter
            design, ``"train"``, ``"test"`` or ``"training"`` (`SPLITS`). Defaults to
            ``"train"``.
        features (str): What the policy reads its observation through (`FEATURES`):
            ``"grasp"``, `agents.rl.GraspFeatures`, a small CNN trained from scratch, or
            ``"critic-encoder"``, `agents.rl.CriticEncoderFeatures`, the critic's pretrained
            image encoder, frozen, under one trained layer (``observation="full"`` only).
            Ignored by algorithms with their own network (``"qtopt"``). Defaults to
            ``"grasp"``; config files written before this field read as it.
        features_dim (int): The features extractor's output size, at most
            `MAX_FEATURES_DIM`. Defaults to 256.
        checkpoint_every (int): Env steps between checkpoints (at most `MAX_STEPS`).
            Defaults to 5 000.
        torch_threads (int): Torch threads in this process and in every env process, at
            most `MAX_TORCH_THREADS`. Defaults to 1.
        algo_kwargs (Mapping[str, Any]): SB3 keyword arguments overriding the algorithm's
            settings, JSON values only (``{"n_steps": 128, "ent_coef": 0.01}``,
            ``{"policy_kwargs": {"net_arch": [16]}}``); unknown keys raise ValueError listing
            the allowed ones; sizes are bounded (`agents.rl.algorithms.MAX_BUFFER_SIZE`,
            ``MAX_BATCH_SIZE``, ``MAX_UPDATES``, ``MAX_LAYER_WIDTH``). Defaults to none.
        design (str): The action design (`grasp_env.envs.designs`): ``"full"`` (VRGrasp-v0's
            6-DoF box), ``"object-centric"`` or ``"top-down"``; or ``"clutter-object-centric"``
            (`grasp_env.envs.clutter_designs`: clutter rounds, one step per attempt, with
            ``observation="heightmap"`` and ``reward="sim"``). Defaults to ``"full"``.
        observation (str): ``"full"`` (VRGrasp-v0's images and matrices), ``"compact"`` (a
            64 x 64 depth crop around the visible object and the camera) or ``"heightmap"`` (a
            64 x 64 top-down height map in the object frame and the action's scale; the
            object-centric designs only). Defaults to ``"full"``. Config files written before
            these two fields read as the defaults. An algorithm may take only some designs and
            observations (`Algorithm.designs`, `Algorithm.observations`: ``"qtopt"``).
        init (str | None): Start a new run from another policy's weights: a shipped policy's
            name (`agents.rl.SHIPPED`) or a run folder (its ``model.zip``); the spaces and
            settings must fit this config's model; its counters start at 0 (a fine-tune).
            Read as `load_policy` reads (no unpickling). Defaults to None (fresh weights).
    """

    algo: str = "ppo"
    reward: str = "sim"
    critic: str = REWARD_CRITIC
    steps: int = 50_000
    n_envs: int = 2
    vec: str = "subproc"
    seed: int = 0
    split: str = "train"
    features_dim: int = 256
    checkpoint_every: int = 5_000
    torch_threads: int = 1
    algo_kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    design: str = "full"
    observation: str = "full"
    features: str = "grasp"
    init: str | None = None

    def __post_init__(self) -> None:
        get_algorithm(self.algo)  # ValueError naming RLConfig.algo and the registered ones
        choices = (
            ("reward", REWARDS),
            ("vec", VECS),
            ("split", SPLITS),
            ("design", DESIGNS),
            ("observation", OBSERVATIONS),
            ("features", FEATURES),
        )
        for name, allowed in choices:
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"RLConfig.{name} must be one of {allowed}, got {getattr(self, name)!r}"
                )
        algorithm = self.algorithm
        limits = (("design", algorithm.designs), ("observation", algorithm.observations))
        for name, allowed in limits:
            if allowed is not None and getattr(self, name) not in allowed:
                raise ValueError(
                    f"RLConfig.{name}: {self.algo} takes {name} {allowed}, "
                    f"got {getattr(self, name)!r}"
                )
        if self.observation == "heightmap" and self.design == "full":
            raise ValueError(
                "RLConfig.observation 'heightmap' needs design 'top-down' or 'object-centric'"
            )
        if self.design in CLUTTER_DESIGNS:
            _check_clutter(self)
        elif self.split == "training":
            raise ValueError(
                "RLConfig.split 'training' is a clutter pool: it needs a design of "
                f"{CLUTTER_DESIGNS}, got design {self.design!r}"
            )
        if self.init is not None and (not isinstance(self.init, str) or not self.init):
            raise ValueError(
                f"RLConfig.init must be a policy name or run folder, got {self.init!r}"
            )
        if self.features == "critic-encoder" and self.observation != "full":
            raise ValueError(
                "RLConfig.features 'critic-encoder' reads the full observation (the critic's "
                f"images), got observation {self.observation!r}"
            )
        if not isinstance(self.critic, str) or not self.critic:
            raise ValueError(f"RLConfig.critic must be a critic name or path, got {self.critic!r}")
        for name, low, high in _BOUNDS:  # before anything is sized by them
            positive_int(f"RLConfig.{name}", getattr(self, name), low, high)
        positive_int("RLConfig.seed", self.seed, 0)
        object.__setattr__(self, "algo_kwargs", MappingProxyType(_json_dict(self.algo_kwargs)))
        settings = self.settings()  # every override known and valid
        if "learning_starts" in settings:
            positive_int(
                f"{self.algo} setting learning_starts", settings["learning_starts"], 0, MAX_STEPS
            )

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self).from_dict, (self.to_dict(),))  # the mapping proxy does not pickle

    @property
    def algorithm(self) -> Algorithm:
        """The registered `Algorithm` named by ``algo``."""
        return get_algorithm(self.algo)

    @property
    def env_id(self) -> str:
        """The registered env the run's envs are made from.

        The design's id for the simulated reward (``"VRGrasp-v0"`` for ``"full"``,
        ``"VRGraspTopDown-v0"``, ...), ``"VRGraspCritic-v0"`` for the critic's (the design and
        observation wrapped around it: `agents.rl.make_env`).
        """
        if self.design in CLUTTER_DESIGNS:
            return CLUTTER_DESIGN_IDS[self.design]
        return DESIGN_IDS[self.design] if self.reward == "sim" else "VRGraspCritic-v0"

    def settings(self) -> dict[str, Any]:
        """The algorithm's effective SB3 keyword arguments (`Algorithm.settings`)."""
        return self.algorithm.settings(self.algo_kwargs, n_envs=self.n_envs)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (``algo_kwargs`` as a plain dict)."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data["algo_kwargs"] = _json_dict(self.algo_kwargs)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RLConfig:
        """Rebuild from `to_dict`'s output; unknown keys raise ValueError.

        A ``config.json`` written before ``algo_kwargs`` (flat ``learning_rate``, ``gamma``,
        ``ppo_*`` and ``sac_*`` fields) is read too: the run's own algorithm's fields that
        differ from its settings today become ``algo_kwargs``.
        """
        data = dict(data)
        if "algo_kwargs" not in data:
            data["algo_kwargs"] = _legacy_overrides(data)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown RLConfig field(s) {unknown}")
        return cls(**data)


def _check_clutter(config: RLConfig) -> None:
    """ValueError unless a clutter design's run has what its env takes (`CLUTTER_DESIGNS`)."""
    wanted = (
        ("reward", ("sim",)),
        ("observation", ("heightmap",)),
        ("split", ("train", "training", "test")),
    )
    for name, allowed in wanted:
        if getattr(config, name) not in allowed:
            raise ValueError(
                f"RLConfig.{name}: design {config.design!r} takes {name} {allowed}, "
                f"got {getattr(config, name)!r}"
            )


def _json_dict(value: Any) -> dict[str, Any]:
    """A JSON round trip of ``value`` (tuples become lists), so a saved config reads back equal."""
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"RLConfig.algo_kwargs must be a dict with str keys, got {value!r}")
    try:
        return json.loads(json.dumps(dict(value), allow_nan=False))
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"RLConfig.algo_kwargs must hold JSON values (numbers, strings, lists, dicts): {err}"
        ) from err


def _legacy_overrides(data: dict[str, Any]) -> dict[str, Any]:
    """Pop the flat fields of a config.json from before ``algo_kwargs``; their overrides."""
    flat = {
        k: data.pop(k)
        for k in list(data)
        if k in ("learning_rate", "gamma") or k.startswith(_LEGACY_PREFIXES)
    }
    algo = data.get("algo", "ppo")
    own = {
        k.removeprefix(f"{algo}_"): v
        for k, v in flat.items()
        if not k.startswith(_LEGACY_PREFIXES) or k.startswith(f"{algo}_")
    }
    defaults = get_algorithm(algo).settings()
    return {k: v for k, v in own.items() if defaults.get(k) != v}
