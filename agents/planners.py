"""The planner registry: every planner's name, label and factory, in one place.

The grasp-success benchmark, the demo, the CLI and the tests build planners by name here::

    from agents import planners
    planner = planners.build("cem-generalist", seed=0)               # CEM over a shipped critic
    planner = planners.build("cem-antipodal")                        # CEM over any scorer
    planners.names()                                                 # what can be named

Names:

- a registered planner (`names`): ``"random"``, ``"antipodal"``, the clutter planners
  ``"cem-clutter"`` (`agents.clutter_cem.SceneCEMPlanner`: CEM over every visible object of a
  clutter scene, with its stop), ``"vgn"`` (the VGN peer, `agents.vgn`) and ``"ppo-clutter"``
  (the shipped PPO policy of clutter rounds, `agents.rl.clutter.ClutterPolicyPlanner`), and
  whatever a user adds with `register_planner`;
- ``"cem-<scorer>"``: CEM (`agents.cem.CEMPlanner`, default knobs) over a registered scorer
  (`scorer_names`): the shipped critics (`critic.SHIPPED`: ``"generalist"``, the recommended
  one, ``"geometry-aware-refined"``, ``"geometry-aware"``, ``"baseline"``), ``"antipodal"``,
  or a user's own (`register_scorer`); ``"cem-generalist"`` is the planner to use;
- ``"cem:<path>"``: CEM over a critic file (`critic.load`); ``"cem:<a>+<b>"``: over the mean of
  several scorers or critic files (`build_scorer`, `agents.scoring.MeanScorer`);
- ``"rl:<run folder>"``: a policy `agents.rl.train` saved (it acts rather than plans).

A factory is called as ``factory(seed=..., device=...)``. Torch, a critic or stable-baselines3
are imported only when a planner that needs them is built.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from agents.scoring import Planner, Scorer

__all__ = [
    "BENCHMARK",
    "CEM_CLUTTER_STOP",
    "GENERALIST_PROPOSALS",
    "PlannerSpec",
    "build",
    "build_scorer",
    "describe",
    "names",
    "register_planner",
    "register_scorer",
    "scorer_names",
]


@dataclass(frozen=True)
class PlannerSpec:
    """A named way to make a planner or a scorer.

    Attributes:
        name: What it is called (``"antipodal"``).
        label: Its row in the benchmark's table.
        short: Its label in plots.
        factory: ``factory(seed=..., device=...)`` -> the planner or scorer.
        budget: What a plan costs, for the table (e.g. poses scored per plan).
    """

    name: str
    label: str
    short: str
    factory: Callable[..., Any]
    budget: dict = field(default_factory=dict)


_PLANNERS: dict[str, PlannerSpec] = {}
_SCORERS: dict[str, PlannerSpec] = {}


def _add(table: dict[str, PlannerSpec], spec: PlannerSpec, replace: bool) -> None:
    if not isinstance(spec.name, str) or not spec.name or any(c in spec.name for c in ":/"):
        raise ValueError(f"a name must be a non-empty string without ':' or '/', got {spec.name!r}")
    if not callable(spec.factory):
        raise TypeError(f"factory for {spec.name!r} must be callable, got {spec.factory!r}")
    if spec.name in table and not replace:
        raise ValueError(f"{spec.name!r} is already registered; pass replace=True to replace it")
    table[spec.name] = spec


def register_planner(
    name: str,
    factory: Callable[..., Planner],
    label: str | None = None,
    short: str | None = None,
    replace: bool = False,
) -> None:
    """Make a planner buildable by name (the benchmark, the demo, the CLI).

    Args:
        name: Its name (no ``:`` or ``/``).
        factory: ``factory(seed=0, device="cpu")`` -> an object with ``plan(observation)``
            (and ideally ``reseed(seed)``, `agents.scoring.Planner`).
        label: Its row in the benchmark's table. Defaults to `name`.
        short: Its label in plots. Defaults to `name`.
        replace: Replace a planner registered under the same name.

    Raises:
        ValueError: For a bad or taken name.
    """
    _add(_PLANNERS, PlannerSpec(name, label or name, short or name, factory), replace)


def register_scorer(
    name: str,
    factory: Callable[..., Scorer],
    label: str | None = None,
    short: str | None = None,
    replace: bool = False,
) -> None:
    """Make a scorer usable by CEM by name: ``build("cem-<name>")``.

    Args:
        name: Its name (no ``:`` or ``/``).
        factory: ``factory(device="cpu")`` -> an object with ``score(observation, poses)``.
        label: How the table names CEM over it. Defaults to ``"CEM, <name>"``.
        short: Its label in plots. Defaults to ``"CEM <name>"``.
        replace: Replace a scorer registered under the same name.

    Raises:
        ValueError: For a bad or taken name.
    """
    spec = PlannerSpec(name, label or f"CEM, {name}", short or f"CEM {name}", factory)
    _add(_SCORERS, spec, replace)


def names() -> tuple[str, ...]:
    """Every planner name `build` accepts without a path.

    The registered planners, then CEM over each registered scorer (``cem-<scorer>``).
    """
    return (*_PLANNERS, *(f"cem-{s}" for s in _SCORERS))


def scorer_names() -> tuple[str, ...]:
    """The registered scorers' names (``cem-<name>`` plans with each)."""
    return tuple(_SCORERS)


def _unknown(name: str) -> ValueError:
    return ValueError(
        f"unknown planner {name!r}; expected one of {list(names())}, 'cem-<scorer>' with a "
        f"scorer in {list(scorer_names())}, 'cem:<critic file>', 'cem:<a>+<b>' (an ensemble) "
        "or 'rl:<run folder>'"
    )


def build_scorer(name: str, device: str = "cpu") -> Scorer:
    """A registered scorer by name, a critic file by path (``critic.load``), or an ensemble.

    ``"a+b"`` (two or more names or paths joined by ``+``) is the mean of their probabilities
    (`agents.scoring.MeanScorer`), e.g. ``"generalist+runs/generalist-union/best.pt"``.
    """
    if "+" in name:
        from agents.scoring import MeanScorer

        parts = name.split("+")
        if not all(parts):
            raise ValueError(f"an ensemble is names or .pt paths joined by '+', got {name!r}")
        return MeanScorer([build_scorer(part, device=device) for part in parts])
    if name in _SCORERS:
        return _SCORERS[name].factory(device=device)
    if pathlib.Path(name).suffix == ".pt":
        import critic

        return critic.load(name, device=device)
    raise ValueError(
        f"unknown scorer {name!r}; expected one of {list(scorer_names())}, a .pt path, or "
        "several joined by '+'"
    )


def build(
    name: str, seed: int = 0, device: str = "cpu", cem: Mapping[str, Any] | None = None
) -> Any:
    """A planner by name (see the module docstring).

    Args:
        name: A registered planner, ``"cem-<scorer>"``, ``"cem:<critic file>"`` or
            ``"rl:<run folder>"``.
        seed: The planner's seed (the benchmark reseeds per episode).
        device: Where a critic or policy runs.
        cem: `agents.cem.CEMConfig` fields to change in a CEM planner's configuration
            (`agents.cem.reconfigured`), e.g. ``{"robust_spacing": (0.01, 0.25)}``.

    Returns:
        An object with ``plan(observation)`` (or ``act(observation)`` for an RL policy).

    Raises:
        ValueError: For an unknown name, listing the known ones; for ``cem`` with a planner
            that is not CEM, or a field `CEMConfig` lacks or refuses.
    """
    planner = _build(name, seed, device)
    if cem:
        from agents.cem import CEMPlanner, reconfigured

        if not isinstance(planner, CEMPlanner):
            raise ValueError(f"cem= changes a CEM planner's knobs; {name!r} is not one")
        planner = reconfigured(planner, cem, seed=seed)
    return planner


def _build(name: str, seed: int, device: str) -> Any:
    from agents.cem import CEMPlanner

    if name in _PLANNERS:
        return _PLANNERS[name].factory(seed=seed, device=device)
    if name.startswith("cem-") and name[4:] in _SCORERS:
        return CEMPlanner(build_scorer(name[4:], device=device), seed=seed)
    if name.startswith("cem:"):
        return CEMPlanner(build_scorer(name[4:], device=device), seed=seed)
    if name.startswith("rl:"):
        from agents.rl.policy import load_policy

        return load_policy(name[3:])
    raise _unknown(name)


def describe(name: str) -> dict[str, Any]:
    """A planner's label, short label and budget, as the benchmark's table prints them.

    Raises:
        ValueError: For an unknown name.
    """
    if name.startswith("rl:"):
        return _describe_run(pathlib.Path(name[3:]))
    if name in _PLANNERS:
        spec = _PLANNERS[name]
        return {"label": spec.label, "short": spec.short, "budget": dict(spec.budget)}
    if name.startswith(("cem-", "cem:")):
        from agents.cem import CEMConfig

        scorer = _SCORERS.get(name[4:])
        label = scorer.label if scorer else f"CEM, critic file {name[4:]}"
        short = scorer.short if scorer else "CEM file"
        return {
            "label": label,
            "short": short,
            "budget": {"poses_scored_per_plan": CEMConfig().total_samples},
        }
    raise _unknown(name)


_ALGO_LABELS = {"ppo": "PPO", "sac": "SAC", "qtopt": "QT-Opt"}


def _describe_run(folder: pathlib.Path) -> dict[str, Any]:
    """An RL run's label and budget from its ``config.json`` (a shipped policy's name too)."""
    if not folder.exists():
        from agents.rl.shipped import SHIPPED, shipped_path

        if str(folder) in SHIPPED:
            folder = shipped_path(str(folder))
    run = json.loads((folder / "config.json").read_text())
    config = run.get("config", {})
    algo = _ALGO_LABELS.get(str(config.get("algo")), str(config.get("algo", "?")).upper())
    reward = config.get("reward", "?")
    design = config.get("design", "full")
    where = "" if design == "full" else f", {design} {config.get('observation', 'full')}"
    if config.get("features", "grasp") != "grasp":
        where += f", {config['features']} features"
    steps, wall_s = config.get("steps"), run.get("wall_s")
    card = folder / "card.json"
    if card.is_file():  # a shipped policy: its card says which model and budget it is
        budget = json.loads(card.read_text()).get("budget", {})
        steps, wall_s = budget.get("episodes", steps), budget.get("train_wall_s", wall_s)
    return {
        "label": f"{algo}, {reward} reward{where}",
        "short": f"{algo} {reward}",
        "budget": {
            "steps": steps,
            "seed": config.get("seed"),
            "train_minutes": round((wall_s or float("nan")) / 60.0, 1),
            "episodes_per_s": run.get("episodes_per_s"),
        },
    }


# -- what ships ------------------------------------------------------------------------------


def _random(seed: int = 0, device: str = "cpu") -> Planner:
    from agents.heuristics import RandomPlanner

    return RandomPlanner(seed=seed)


def _antipodal(seed: int = 0, device: str = "cpu") -> Planner:
    from agents.heuristics import AntipodalPlanner

    return AntipodalPlanner(seed=seed)


GENERALIST_PROPOSALS = {"prior_fraction": 0.6, "antipodal_fraction": 0.2}
"""CEM's first-round mix for ``"cem-generalist-antipodal"``: 60 % from the grasp prior, 20 % the
antipodal heuristic's picks from the depth cloud, 20 % geometric (`agents.cem.CEMConfig`),
against the default 80 / 0 / 20. The heuristic adds proposals where the depth shows two
parallel faces the prior has no grasp for (objects unlike the training tableware), at the
cost of ranking a pool of geometric proposals per plan. On the validation objects the
antipodal share made no difference beyond noise, so ``"cem-generalist"`` (the default mix,
faster) stays the recommended planner; the measurements and their commands are in the
experiments index (``experiments/README.md``, the proposal ablation)."""


def _cem_generalist_antipodal(seed: int = 0, device: str = "cpu") -> Planner:
    import critic
    from agents.cem import CEMConfig, CEMPlanner

    return CEMPlanner(
        critic.load("generalist", device=device), CEMConfig(**GENERALIST_PROPOSALS), seed=seed
    )


CEM_CLUTTER_STOP: float | None = 0.65
"""``"cem-clutter"``'s stop: a plan whose robust score is under this ends the clutter round
("no grasp found"). Chosen on validation scenes by a rule fixed before the run (the largest
pooled GSR + DR; ``experiments/clutter_stop.py``, its record
``experiments/records/clutter_stop_cem-clutter.json``)."""


def _cem_clutter(seed: int = 0, device: str = "cpu") -> Planner:
    import critic
    from agents.clutter_cem import SceneCEMPlanner

    scorer = critic.load(critic.RECOMMENDED, device=device, aim="view")
    return SceneCEMPlanner(scorer, seed=seed, stop_below=CEM_CLUTTER_STOP)


def _antipodal_scorer(device: str = "cpu") -> Scorer:
    from agents.heuristics import AntipodalScorer

    return AntipodalScorer()


def _shipped_critic(name: str) -> Callable[..., Scorer]:
    def factory(device: str = "cpu") -> Scorer:
        import critic

        return critic.load(name, device=device)

    return factory


register_planner("random", _random, "random poses near the object", "random")
register_planner(
    "antipodal", _antipodal, "antipodal heuristic (1,000 proposals ranked)", "antipodal"
)
register_scorer("baseline", _shipped_critic("baseline"), "CEM, baseline critic", "CEM baseline")
register_scorer(
    "geometry-aware",
    _shipped_critic("geometry-aware"),
    "CEM, geometry-aware critic",
    "CEM GA",
)
register_scorer(
    "geometry-aware-refined",
    _shipped_critic("geometry-aware-refined"),
    "CEM, geometry-aware critic refined on mined failures",
    "CEM GA refined",
)
register_scorer(
    "generalist",
    _shipped_critic("generalist"),
    "CEM, generalist critic (tableware + diverse objects)",
    "CEM generalist",
)
register_scorer("antipodal", _antipodal_scorer, "CEM, antipodal heuristic's score", "CEM antipodal")
register_planner(
    "cem-generalist-antipodal",
    _cem_generalist_antipodal,
    "CEM, generalist critic, a fifth of the first round from the antipodal heuristic",
    "CEM generalist + antipodal",
)


def _vgn(seed: int = 0, device: str = "cpu") -> Planner:
    from agents.vgn.planner import shipped_vgn

    return shipped_vgn()


register_planner(
    "vgn",
    _vgn,
    "VGN (Breyer et al. 2020), trained here on the clutter dataset",
    "VGN",
)


def _ppo_clutter(seed: int = 0, device: str = "cpu") -> Planner:
    from agents.rl import load_policy
    from agents.rl.clutter import ClutterPolicyPlanner

    return ClutterPolicyPlanner(load_policy("ppo-clutter"))


register_planner(
    "ppo-clutter",
    _ppo_clutter,
    "PPO in clutter rounds (the shipped ppo-clutter policy, one visible object per attempt)",
    "PPO clutter",
)
register_planner(
    "cem-clutter",
    _cem_clutter,
    "CEM over the whole clutter scene, the recommended critic aimed at the workspace, its stop",
    "CEM clutter",
)

BENCHMARK: tuple[str, ...] = (
    "random",
    "antipodal",
    "cem-baseline",
    "cem-geometry-aware",
    "cem-geometry-aware-refined",
    "cem-generalist",
    "cem-generalist-antipodal",
)
"""The grasp-success benchmark's planners that need no training run, in table order."""
