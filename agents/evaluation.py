"""Grasp success in simulation: a seeded episode set, the loop that runs planners, the summary.

The summary gives success with a 95 % Wilson interval, outcome reasons and planning time. An
episode record (`episode_record`: one letter per episode) lets two planners be compared episode
by episode on the same set (`paired_comparison`, an exact sign test), which tells apart
differences that two success rates with overlapping intervals cannot.

Every method in the benchmark (`benchmarks/grasp_success.py`), the demo and ``vrgrasp rl eval``
run through `run_episodes`, so their numbers are comparable::

    episodes = episode_set("test", 252, seed=0)        # 21 novel objects x 4 elevations x 3
    results = run_episodes(env, agents.CEMPlanner(critic), episodes)
    print(summarize(results)["success"])

An episode is (object, elevation, seed): `run_episodes` resets VRGrasp-v0 with that seed and
those options, so the placement, yaw and camera azimuth are the same for every method. Before
each episode a planner with a ``reseed(seed)`` method is reseeded with the episode's seed, so an
episode's result does not depend on which episodes ran before it.

A planner is anything with ``plan(observation) -> (7,) world pose`` (`agents.scoring.Planner`:
the planners of `agents.cem` and `agents.heuristics`, by name from `agents.planners`) or
``act(observation) -> action`` (an RL policy, stepped in the env it acts in: VRGrasp-v0 or an
action design, ``policy.make_env()``).
"""

from __future__ import annotations

import math
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from grasp_env.camera import ELEVATIONS_DEG
from grasp_env.objects import OBJECT_SPLITS, list_objects, resolve_object, split_of
from grasp_env.objects.diverse import KUKA_CATEGORY
from grasp_env.observation import ObjectNotInView
from grasp_env.outcomes import OUTCOMES
from grasp_env.poses import validate_poses
from grasp_env.validation import positive_int

__all__ = [
    "EVALUATION_SETS",
    "OUTCOMES",
    "RECORD_CODES",
    "UNSEEN",
    "Episode",
    "EpisodeResult",
    "episode_record",
    "episode_set",
    "evaluation_objects",
    "paired_comparison",
    "run_episodes",
    "summarize",
    "wilson_interval",
]


EVALUATION_SETS: dict[str, str] = {
    "novel": "the 21 novel tableware objects (split 'test')",
    "train": "the 80 tableware training objects (split 'train')",
    "kuka-test": "KukaDiverseObjectEnv's 100 test objects (kuka_000, kuka_010, ..., kuka_990)",
    "extra": "pybullet_data's duck, teddy and mug (split 'eval-only')",
}
"""The benchmarks' named object sets (`evaluation_objects`). Only "train" is ever trained on."""
UNSEEN = "unseen"
"""The outcome of an episode whose observation showed the planner no object
(`grasp_env.observation.ObjectNotInView`, e.g. a tiny object seen from far away): a failure,
with no trial run; `summarize` lists it beside `OUTCOMES` where it happened."""


RECORD_CODES: dict[str, str] = {
    "success": "s",
    "collision": "c",
    "empty": "e",
    "dropped": "d",
    UNSEEN: "u",
}
"""The letter of each outcome in an episode record (`episode_record`)."""


def evaluation_objects(name: str) -> str | list[str]:
    """What `episode_set` draws a named evaluation set from (`EVALUATION_SETS`).

    Returns:
        A split name (``"test"``, ``"train"``, ``"eval-only"``) or, for ``"kuka-test"``, the
        Kuka objects of the ``"diverse-test"`` split (random_urdfs numbered ...0; 168 is not
        among them, so all 100).

    Raises:
        ValueError: for a name not in `EVALUATION_SETS`.
    """
    if name not in EVALUATION_SETS:
        raise ValueError(f"evaluation set must be one of {list(EVALUATION_SETS)}, got {name!r}")
    if name == "kuka-test":
        return list_objects("diverse-test", category=KUKA_CATEGORY)
    return {"novel": "test", "train": "train", "extra": "eval-only"}[name]


@dataclass(frozen=True)
class Episode:
    """One benchmark episode.

    Attributes:
        object: An object name (``"mug_03"``) or a path to a URDF or mesh file.
        elevation_deg: Camera elevation, degrees.
        seed: The env's reset seed (placement, yaw, camera azimuth) and the planner's seed.
    """

    object: str
    elevation_deg: float
    seed: int


@dataclass(frozen=True)
class EpisodeResult:
    """What happened in one episode.

    Attributes:
        episode: The episode.
        category: The object's category (``"custom"`` for a user's file).
        success: Whether the grasp held the object.
        outcome: ``"success"``, ``"collision"``, ``"empty"`` or ``"dropped"``; or
            ``"unseen"`` (`UNSEEN`) where the planner saw no object and no trial ran.
        plan_s: Wall time of the planner's call, seconds.
        score: The planner's own score of its pose (``last_score``), NaN if it has none.
        pose: (7,) the pose tried, world, xyz metres + quaternion xyzw.
    """

    episode: Episode
    category: str
    success: bool
    outcome: str
    plan_s: float
    score: float
    pose: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        row = asdict(self.episode)
        row.update(
            category=self.category,
            success=self.success,
            outcome=self.outcome,
            plan_s=self.plan_s,
            score=None if math.isnan(self.score) else self.score,
            pose=None if np.isnan(self.pose).any() else [float(v) for v in self.pose],
        )
        return row


def _objects(split_or_objects: str | Sequence[str]) -> list[str]:
    if isinstance(split_or_objects, str):
        if split_or_objects not in (*OBJECT_SPLITS, "all"):
            raise ValueError(
                f"split must be one of {[*OBJECT_SPLITS, 'all']} (or a list of objects), "
                f"got {split_or_objects!r}"
            )
        return list_objects(None if split_or_objects == "all" else split_or_objects)
    objects = [str(name) for name in split_or_objects]
    if not objects:
        raise ValueError("the object list is empty")
    for name in objects:
        try:
            split_of(name)  # a catalogued name (tableware, diverse): known without building it
        except ValueError:
            resolve_object(name)  # an unknown name or a missing file fails here, before any episode
    return objects


def episode_set(
    objects: str | Sequence[str],
    episodes: int,
    seed: int = 0,
    elevations_deg: Sequence[float] = ELEVATIONS_DEG,
) -> tuple[Episode, ...]:
    """A fixed, seeded set of episodes over objects and elevations.

    The (object, elevation) pairs are enumerated object-major. If ``episodes`` is at least the
    number of pairs, every pair appears ``episodes // pairs`` times and the remainder is a
    seeded draw of distinct pairs; otherwise a seeded draw of distinct pairs. Episode ``i``
    has reset seed ``seed * 100_000 + i``, so the sets of two seeds never share an episode.

    Args:
        objects: ``"train"`` (80 objects), ``"test"`` (the 21 novel ones), ``"all"``, or a list
            of object names or URDF/mesh paths.
        episodes: Number of episodes, >= 1.
        seed: Which set.
        elevations_deg: Camera elevations to cover, degrees.

    Returns:
        The episodes, sorted by object, then elevation, then seed.
    """
    positive_int("episodes", episodes)
    positive_int("seed", seed, minimum=0)
    elevations = [float(e) for e in elevations_deg]
    if not elevations or not all(-89.0 <= e <= 89.9 for e in elevations):
        raise ValueError(f"elevations_deg must be degrees in [-89, 89.9], got {elevations_deg!r}")
    pairs = [(name, e) for name in _objects(objects) for e in elevations]
    rng = np.random.default_rng(seed)
    repeats, remainder = divmod(int(episodes), len(pairs))
    chosen = list(range(len(pairs))) * repeats
    chosen += sorted(rng.choice(len(pairs), size=remainder, replace=False).tolist())
    chosen.sort()
    return tuple(
        Episode(pairs[k][0], pairs[k][1], int(seed) * 100_000 + i) for i, k in enumerate(chosen)
    )


def _action_of(
    planner: Any, env: Any, observation: Mapping
) -> tuple[np.ndarray, np.ndarray | None]:
    """The env action of a planner's choice, and its world pose if the planner said it."""
    if callable(getattr(planner, "plan", None)):
        pose = validate_poses(np.asarray(planner.plan(observation), dtype=np.float64))[0]
        return env.unwrapped.pose_to_action(pose[:3], pose[3:]), pose
    return np.asarray(planner.act(observation)), None


def run_episodes(
    env: Any,
    planner: Any,
    episodes: Iterable[Episode],
    progress: bool = True,
    desc: str = "episodes",
    after_step: Callable[[EpisodeResult, dict], None] | None = None,
) -> list[EpisodeResult]:
    """Run a planner on every episode in simulation.

    Args:
        env: A VRGrasp-v0 env (``gym.make("VRGrasp-v0")``), or for an ``act`` policy the env
            it acts in (an action design, `grasp_env.envs.designs`, ``policy.make_env()``);
            its reward is the simulated trial.
        planner: ``plan(observation) -> (7,) world pose`` (tried through
            ``env.unwrapped.pose_to_action``) or ``act(observation) -> action`` (stepped as it
            is; the pose recorded is the one the trial tried, from the step's ``info``);
            reseeded per episode if it has ``reseed(seed)``. A plan that raises
            `grasp_env.observation.ObjectNotInView` fails its episode with outcome `UNSEEN`
            (NaN pose, no trial); any other error propagates.
        episodes: From `episode_set`.
        progress: Show a progress bar with the running success rate.
        desc: The progress bar's label.
        after_step: Called with each episode's result and observation right after its trial,
            while the env still shows the scene after the lift (the demo draws it).

    Returns:
        One `EpisodeResult` per episode, in order.
    """
    if not (callable(getattr(planner, "plan", None)) or callable(getattr(planner, "act", None))):
        raise TypeError(
            f"planner must have plan(observation) or act(observation), got {type(planner).__name__}"
        )
    from tqdm import tqdm

    from agents.wrappers import check_rig

    check_rig(getattr(planner, "scorer", None), env)
    episodes = list(episodes)
    results: list[EpisodeResult] = []
    bar = tqdm(episodes, desc=desc, disable=not progress, leave=False, dynamic_ncols=True)
    for episode in bar:
        obs, info = env.reset(
            seed=episode.seed,
            options={"object": episode.object, "elevation": episode.elevation_deg},
        )
        if callable(getattr(planner, "reseed", None)):
            planner.reseed(episode.seed)
        start = time.perf_counter()
        try:
            action, pose = _action_of(planner, env, obs)
        except ObjectNotInView:  # nothing to plan on (a tiny object far away): a failure
            action = None
        plan_s = time.perf_counter() - start
        score = getattr(planner, "last_score", None)
        if action is None:
            reward, outcome, score, pose = 0.0, UNSEEN, None, np.full(7, np.nan)
        else:
            _, reward, _, _, step_info = env.step(action)
            outcome = str(step_info["outcome"])
            if pose is None:
                pose = np.concatenate([step_info["position"], step_info["quaternion"]])
        result = EpisodeResult(
            episode=episode,
            category=str(info.get("category", "custom")),
            success=bool(reward > 0.5),
            outcome=outcome,
            plan_s=plan_s,
            score=float("nan") if score is None else float(score),
            pose=pose,
        )
        results.append(result)
        if after_step is not None:
            after_step(result, obs)
        bar.set_postfix(success=f"{np.mean([r.success for r in results]):.0%}")
    return results


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Args:
        successes: Number of successes, 0 <= successes <= n.
        n: Number of trials, >= 1.
        z: Normal quantile of the interval.

    Returns:
        (low, high) in [0, 1].
    """
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _rate(results: Sequence[EpisodeResult]) -> dict[str, float | int]:
    wins = sum(r.success for r in results)
    low, high = wilson_interval(wins, len(results))
    return {"episodes": len(results), "success": wins / len(results), "ci95": [low, high]}


def episode_record(results: Sequence[EpisodeResult]) -> str:
    """The outcomes of episodes as one letter each, in order (`RECORD_CODES`): ``"ssdsc..."``.

    Two records of the same episode set, in the same order, compare episode by episode
    (`paired_comparison`); a benchmark's JSON keeps the record beside the success rate.
    """
    return "".join(RECORD_CODES[r.outcome] for r in results)


def paired_comparison(record: str, baseline: str) -> dict[str, Any]:
    """Two planners on the same episodes, episode by episode: does the first hold more?

    An exact one-sided sign test over the discordant episodes (held by one planner only):
    under "neither is better" each is a fair coin, so the chance of at least ``wins`` of
    ``wins + losses`` is the p-value. Episodes both hold or both fail say nothing about which
    is better and are left out, which is why this tells apart planners that two success rates
    with overlapping intervals cannot.

    Args:
        record: The candidate's `episode_record`.
        baseline: The baseline's, of the same episodes in the same order.

    Returns:
        ``episodes``, ``held`` and ``baseline_held``, ``wins`` (held by the candidate only),
        ``losses`` (by the baseline only) and ``p_one_sided`` (1.0 with no discordant episode).

    Raises:
        ValueError: If the records differ in length or hold letters not in `RECORD_CODES`.
    """
    if len(record) != len(baseline):
        raise ValueError(
            f"records of the same episodes have the same length; got {len(record)} and "
            f"{len(baseline)}"
        )
    letters = set(RECORD_CODES.values())
    for name, text in (("record", record), ("baseline", baseline)):
        unknown = sorted(set(text) - letters)
        if unknown:
            raise ValueError(f"{name} holds {unknown}; expected letters of {sorted(letters)}")
    success = RECORD_CODES["success"]
    held = np.frombuffer(record.encode(), dtype=np.uint8) == ord(success)
    held_baseline = np.frombuffer(baseline.encode(), dtype=np.uint8) == ord(success)
    wins = int(np.sum(held & ~held_baseline))
    losses = int(np.sum(~held & held_baseline))
    n = wins + losses
    tail = sum(math.comb(n, k) for k in range(wins, n + 1))
    return {
        "episodes": len(record),
        "held": int(held.sum()),
        "baseline_held": int(held_baseline.sum()),
        "wins": wins,
        "losses": losses,
        "p_one_sided": float(tail / 2**n),
    }


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Success rate with its 95 % Wilson interval, outcome counts, planning time, breakdowns.

    Returns:
        A JSON-ready dict: ``episodes``, ``success``, ``ci95`` ([low, high]), ``outcomes``
        (count per `OUTCOMES`), ``plan_ms`` (median, mean, p95, max), ``by_category`` and
        ``by_elevation`` (each a success rate, interval and count).
    """
    if not results:
        raise ValueError("no episode results to summarize")
    outcomes = Counter(r.outcome for r in results)
    plan_ms = 1000.0 * np.array([r.plan_s for r in results])
    groups: dict[str, dict[str, list[EpisodeResult]]] = {
        "by_category": defaultdict(list),
        "by_elevation": defaultdict(list),
    }
    for r in results:
        groups["by_category"][r.category].append(r)
        groups["by_elevation"][f"{r.episode.elevation_deg:g}"].append(r)
    counts = {name: outcomes.get(name, 0) for name in OUTCOMES}
    if outcomes.get(UNSEEN):  # listed only where it happened
        counts[UNSEEN] = outcomes[UNSEEN]
    return {
        **_rate(results),
        "outcomes": counts,
        "plan_ms": {
            "median": float(np.median(plan_ms)),
            "mean": float(plan_ms.mean()),
            "p95": float(np.percentile(plan_ms, 95)),
            "max": float(plan_ms.max()),
        },
        **{
            key: {name: _rate(rows) for name, rows in sorted(group.items())}
            for key, group in groups.items()
        },
    }
