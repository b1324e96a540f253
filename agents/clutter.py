"""Planning in clutter, and the clutter-removal benchmark's rounds, records and summaries.

A single-object planner (`agents.planners.build`) plans on one observation of one object. In a
`VRGraspClutter-v0` round the observation shows several; this module turns it into what such a
planner expects:

- `ScenePlanner` plans on the whole scene: the mask is every object's (the antipodal heuristic
  then sees the neighbours its fingers may hit, as "the antipodal heuristic on the scene's
  points" asks).
- `TargetedPlanner` picks one visible object and plans on it alone: the mask is that object's
  segment, so a critic's grid is placed on it (`critic.views`'s content aim finds it from its
  points). The target is the visible object whose points' centroid lies nearest the workspace
  centre (`TARGETS`): one plan per attempt, at the single-object planner's cost. The neighbours
  are unseen by such a planner; they show up as collisions.

`run_rounds` plays seeded rounds and keeps each one's record (one letter per attempt, as
`agents.evaluation.RECORD_CODES`, plus ``m`` for a `"multiple"` pick), so two methods pair
round by round (`paired_rounds`). `summarize_rounds` gives GSR and DR pooled over rounds (as
VGN reports them) with 95 % intervals by resampling rounds, and their per-round means.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from agents.evaluation import RECORD_CODES, UNSEEN
from agents.geometry import depth_points
from agents.scoring import NoGraspFound
from grasp_env.envs.clutter_designs import TARGET_MIN_PIXELS, target_observation
from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES, ratio
from grasp_env.observation import ObjectNotInView
from grasp_env.poses import validate_poses

__all__ = [
    "CLUTTER_RECORD_CODES",
    "MIN_SEGMENT_PIXELS",
    "NO_GRASP",
    "Round",
    "RoundResult",
    "ScenePlanner",
    "STOP_THRESHOLDS",
    "TargetedPlanner",
    "checked_stop",
    "choose_stop",
    "object_observation",
    "paired_rounds",
    "pooled_interval",
    "round_set",
    "run_rounds",
    "scene_observation",
    "segment_centroids",
    "stop_if_below",
    "stop_sweep",
    "summarize_rounds",
    "visible_objects",
]

MIN_SEGMENT_PIXELS = TARGET_MIN_PIXELS
"""A segment smaller than this many pixels is not planned on (a sliver behind a neighbour): 20,
the clutter RL design's (`grasp_env.envs.clutter_designs.TARGET_MIN_PIXELS`)."""
NO_GRASP = "no grasp"
"""`RoundResult.ended` of a round its planner stopped (`agents.scoring.NoGraspFound`)."""
CLUTTER_RECORD_CODES: dict[str, str] = {**RECORD_CODES, "multiple": "m"}
"""One letter per clutter attempt outcome (`CLUTTER_OUTCOMES` and ``"unseen"``)."""


def visible_objects(observation: Mapping, min_pixels: int = MIN_SEGMENT_PIXELS) -> list[int]:
    """The scene ids with at least `min_pixels` pixels in the segmentation, ascending.

    Args:
        observation: A `VRGraspClutter-v0` observation (``segmentation`` (H, W, 1) int).
        min_pixels: Smallest segment planned on.

    Returns:
        The ids.
    """
    if "segmentation" not in observation:
        raise ValueError(
            "a clutter observation needs 'segmentation' (VRGraspClutter-v0's, or "
            "observation_from_rgbd(..., mode='scene') for a real frame)"
        )
    ids, counts = np.unique(np.asarray(observation["segmentation"]), return_counts=True)
    return [int(i) for i, c in zip(ids, counts, strict=True) if i > 0 and c >= min_pixels]


def object_observation(observation: Mapping, scene_id: int) -> dict[str, np.ndarray]:
    """The observation of one object of a clutter scene: its segment becomes the mask.

    Args:
        observation: A `VRGraspClutter-v0` observation.
        scene_id: The object's id in ``segmentation``.

    Returns:
        A new dict with VRGrasp-v0's keys (rgb, depth, mask, matrices); the depth and colour
        image still show the whole scene.
    """
    out = target_observation(observation, scene_id)
    del out["segmentation"]
    return out


def segment_centroids(observation: Mapping, ids: Sequence[int]) -> dict[int, np.ndarray]:
    """{scene id: (3,) centroid of its segment's back-projected points, world, metres}.

    The points are `agents.geometry.ObjectCloud`'s for the segment (`depth_points`: depth in
    front of the far plane under it), back-projected once for all segments. A segment without
    such a point maps to NaNs.
    """
    depth = np.asarray(observation["depth"], dtype=np.float64)[..., 0]
    segmentation = np.asarray(observation["segmentation"])[..., 0]
    grid, valid = depth_points(depth, observation["view_matrix"], observation["projection_matrix"])
    centroids = {}
    for sid in ids:
        points = grid[valid & (segmentation == sid)]
        centroids[int(sid)] = points.mean(axis=0) if len(points) else np.full(3, np.nan)
    return centroids


def scene_observation(observation: Mapping) -> dict[str, np.ndarray]:
    """The observation with every object under the mask (VRGrasp-v0's keys)."""
    segmentation = np.asarray(observation["segmentation"])
    out = {k: np.asarray(v) for k, v in observation.items() if k != "segmentation"}
    out["mask"] = (segmentation > 0).astype(np.uint8).reshape(segmentation.shape)
    return out


def checked_stop(stop_below: float | None) -> float | None:
    """A clutter planner's stop threshold, validated: a float in [0, 1], or None (never stop).

    Raises:
        ValueError: a threshold outside [0, 1].
    """
    if stop_below is None:
        return None
    if not 0.0 <= float(stop_below) <= 1.0:
        raise ValueError(f"stop_below must be in [0, 1] or None, got {stop_below}")
    return float(stop_below)


def stop_if_below(pose: np.ndarray, score: float | None, stop_below: float | None) -> np.ndarray:
    """The pose, unless its score is under the stop (or unknown while one is set).

    Raises:
        NoGraspFound: the score is under `stop_below` (VGN's "no grasp found").
    """
    if stop_below is not None and (score is None or score < stop_below):
        shown = "none" if score is None else f"{score:.3f}"
        raise NoGraspFound(f"the best pose scores {shown}, under {stop_below:g}")
    return pose


class ScenePlanner:
    """A single-object planner run on the whole scene (every object under the mask).

    Args:
        planner: ``plan(observation) -> (7,) pose``, e.g. `agents.planners.build("antipodal")`.
        stop_below: A round's stop (VGN's "no grasp found"): when the planner's score of its
            pose (``last_score``, e.g. a critic's probability) is under this, `plan` raises
            `agents.scoring.NoGraspFound` instead of returning the pose. None never stops.

    Raises:
        ValueError: a `stop_below` outside [0, 1], or one given for a planner that keeps no
            ``last_score``.
    """

    def __init__(self, planner: Any, stop_below: float | None = None) -> None:
        self.stop_below = checked_stop(stop_below)
        if self.stop_below is not None and not hasattr(planner, "last_score"):
            raise ValueError(
                f"stop_below needs a planner that keeps its last_score; "
                f"{type(planner).__name__} has none"
            )
        self.planner = planner
        self.last_target: int | None = None

    def reseed(self, seed: int) -> None:
        """Reseed the wrapped planner, if it can be."""
        if callable(getattr(self.planner, "reseed", None)):
            self.planner.reseed(seed)

    @property
    def last_score(self) -> float | None:
        """The wrapped planner's score of its last pose, if it keeps one."""
        return getattr(self.planner, "last_score", None)

    def plan(self, observation: Mapping) -> np.ndarray:
        """The pose the planner picks on the whole scene, (7,) world xyz + quaternion xyzw.

        Raises:
            ObjectNotInView: no object segment large enough to plan on.
            NoGraspFound: the pose's score is under `stop_below`.
        """
        if not visible_objects(observation):
            raise ObjectNotInView("no object segment is large enough to plan on")
        return self._stop(self.planner.plan(scene_observation(observation)))

    def _stop(self, pose: np.ndarray) -> np.ndarray:
        return stop_if_below(pose, self.last_score, self.stop_below)


TARGETS = ("centre",)


class TargetedPlanner(ScenePlanner):
    """A single-object planner run on one visible object, the one nearest the workspace centre.

    Args:
        planner: ``plan(observation) -> (7,) pose`` of a single object (its mask).
        target: How the object is chosen: ``"centre"``, the visible object whose points'
            centroid lies nearest the workspace centre (the world z axis), horizontally.
        stop_below: As `ScenePlanner`'s.
    """

    def __init__(
        self, planner: Any, target: str = "centre", stop_below: float | None = None
    ) -> None:
        if target not in TARGETS:
            raise ValueError(f"target must be one of {TARGETS}, got {target!r}")
        super().__init__(planner, stop_below)
        self.target = target

    def choose(self, observation: Mapping) -> int:
        """The scene id planned on (see the class docstring)."""
        ids = visible_objects(observation)
        if not ids:
            raise ObjectNotInView("no object segment is large enough to plan on")
        centroids = segment_centroids(observation, ids)
        distances = [float(np.hypot(*centroids[sid][:2])) for sid in ids]
        return ids[int(np.argmin(distances))]

    def plan(self, observation: Mapping) -> np.ndarray:
        """The pose the planner picks on the chosen object, (7,) world xyz + quaternion xyzw."""
        self.last_target = self.choose(observation)
        return self._stop(self.planner.plan(object_observation(observation, self.last_target)))


@dataclass(frozen=True)
class Round:
    """One benchmark round.

    Attributes:
        scene: ``"packed"`` or ``"pile"``.
        split: The object pool (`grasp_env.envs.clutter_rounds.CLUTTER_SPLITS`).
        num_objects: Objects asked for.
        seed: The env's reset seed (scene, camera, noise) and the planner's seed.
    """

    scene: str
    split: str
    num_objects: int
    seed: int


@dataclass(frozen=True)
class RoundResult:
    """What happened in one round.

    Attributes:
        round: The round.
        placed: Objects the scene started with.
        cleared: Objects carried out by held grasps.
        attempts: Grasp attempts.
        successes: Attempts that carried exactly one object out.
        record: One letter per attempt (`CLUTTER_RECORD_CODES`).
        ended: ``"clear"``, ``"failures"`` (too many in a row), ``"cap"`` (the attempt cap),
            ``"unseen"`` (no object left in view to plan on) or ``"no grasp"`` (the planner
            found none worth trying, `NO_GRASP`).
        plan_s: Wall time of each plan, seconds.
        scores: The planner's score of each pose it tried (its ``last_score``; NaN for a
            planner that keeps none): what a stop threshold is chosen on (`stop_sweep`).
        carried: Objects each attempt carried out (0, 1, or more for a `"multiple"` pick).
    """

    round: Round
    placed: int
    cleared: int
    attempts: int
    successes: int
    record: str
    ended: str
    plan_s: tuple[float, ...]
    scores: tuple[float, ...] = ()
    carried: tuple[int, ...] = ()

    @property
    def gsr(self) -> float:
        """Successes / attempts (0 without an attempt)."""
        return ratio(self.successes, self.attempts)

    @property
    def dr(self) -> float:
        """Cleared / placed."""
        return ratio(self.cleared, self.placed)

    @classmethod
    def from_dict(cls, row: Mapping[str, Any]) -> RoundResult:
        """The result `to_dict` wrote (plan times back in seconds)."""
        spec = Round(row["scene"], row["split"], row["num_objects"], row["seed"])
        return cls(
            round=spec,
            placed=row["placed"],
            cleared=row["cleared"],
            attempts=row["attempts"],
            successes=row["successes"],
            record=row["record"],
            ended=row["ended"],
            plan_s=tuple(ms / 1000.0 for ms in row["plan_ms"]),
            scores=tuple(math.nan if v is None else float(v) for v in row.get("scores", ())),
            carried=tuple(int(v) for v in row.get("carried", ())),
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        row = asdict(self.round)
        row.update(
            placed=self.placed,
            cleared=self.cleared,
            attempts=self.attempts,
            successes=self.successes,
            record=self.record,
            ended=self.ended,
            plan_ms=[round(1000 * s, 2) for s in self.plan_s],
        )
        if self.scores:
            row["scores"] = [None if math.isnan(v) else round(v, 6) for v in self.scores]
        if self.carried:
            row["carried"] = list(self.carried)
        return row

    def stopped_below(self, threshold: float) -> RoundResult:
        """The round as a planner that stops below `threshold` would have played it.

        A stop only ends a round early: up to the first attempt whose score is under the
        threshold, a stopping planner (reseeded alike) plans and tries the same poses, so the
        round is this one's prefix, ended ``"no grasp"`` (`NO_GRASP`). Exact for a round played
        without a stop; NaN scores never stop.

        Raises:
            ValueError: a round without its per-attempt scores and carried counts.
        """
        if len(self.scores) != self.attempts or len(self.carried) != self.attempts:
            raise ValueError(
                "stopped_below needs the round's per-attempt scores and carried counts "
                f"(run_rounds records them); this one has {len(self.scores)} and "
                f"{len(self.carried)} for {self.attempts} attempts"
            )
        under = [i for i, v in enumerate(self.scores) if v < threshold]
        if not under:
            return self
        k = under[0]
        return replace(
            self,
            cleared=sum(self.carried[:k]),
            attempts=k,
            successes=self.record[:k].count(CLUTTER_RECORD_CODES["success"]),
            record=self.record[:k],
            ended=NO_GRASP,
            plan_s=self.plan_s[:k],
            scores=self.scores[:k],
            carried=self.carried[:k],
        )


def round_set(
    scenes: Sequence[str], split: str, rounds: int, num_objects: int = 5, seed: int = 0
) -> list[Round]:
    """The benchmark's seeded rounds: `rounds` per scene type, seeds ``seed + k``.

    Every method gets these same rounds, so their records pair round by round.
    """
    return [
        Round(scene=scene, split=split, num_objects=num_objects, seed=seed + k)
        for scene in scenes
        for k in range(rounds)
    ]


def run_rounds(
    env: Any,
    planner: Any,
    rounds: Iterable[Round],
    progress: bool = True,
    desc: str = "rounds",
    observe: Callable[[Round, int, Mapping, np.ndarray, Mapping], None] | None = None,
) -> list[RoundResult]:
    """Play a planner through clutter-removal rounds in simulation.

    Args:
        env: A ``gym.make("VRGraspClutter-v0")`` env (its depth noise, camera and gripper are
            the measurement's).
        planner: ``plan(observation) -> (7,) world pose`` on a clutter observation
            (`ScenePlanner`, `TargetedPlanner`), reseeded per round with the round's seed if it
            has ``reseed(seed)``. A plan that raises `ObjectNotInView` ends the round
            (``"unseen"``): nothing left to plan on; one that raises
            `agents.scoring.NoGraspFound` ends it too (``"no grasp"``: the planner's stop). A
            pose beyond the env's action box is tried at the nearest position inside it.
        rounds: From `round_set`.
        progress: Show a progress bar with the running GSR and DR.
        desc: The progress bar's label.
        observe: Called after every attempt with (the round, the attempt's index, the
            observation planned on, the (7,) pose tried, the step's info): to look at what a
            planner saw and did (the results page's pictures of failed attempts).

    Returns:
        One `RoundResult` per round, in order.
    """
    from tqdm import tqdm

    results: list[RoundResult] = []
    rounds = list(rounds)
    bar = tqdm(rounds, desc=desc, disable=not progress, leave=False, dynamic_ncols=True)
    for spec in bar:
        obs, info = env.reset(
            seed=spec.seed,
            options={"scene": spec.scene, "split": spec.split, "num_objects": spec.num_objects},
        )
        if callable(getattr(planner, "reseed", None)):
            planner.reseed(spec.seed)
        letters, plan_s, scores, carried, ended = [], [], [], [], "clear"
        terminated = truncated = info["remaining"] == 0
        while not (terminated or truncated):
            start = time.perf_counter()
            try:
                pose = validate_poses(np.asarray(planner.plan(obs), dtype=np.float64))[0]
            except ObjectNotInView:
                ended = UNSEEN
                break
            except NoGraspFound:
                ended = NO_GRASP
                break
            plan_s.append(time.perf_counter() - start)
            score = getattr(planner, "last_score", None)
            scores.append(math.nan if score is None else float(score))
            cleared_before = int(info["cleared"])
            tried = np.concatenate([_reachable(env, pose[:3]), pose[3:]])
            seen = obs
            obs, _, terminated, truncated, info = env.step(
                env.unwrapped.pose_to_action(tried[:3], tried[3:])
            )
            if observe is not None:
                observe(spec, len(letters), seen, tried, info)
            letters.append(CLUTTER_RECORD_CODES[str(info["outcome"])])
            carried.append(int(info["cleared"]) - cleared_before)
        if truncated:
            in_a_row = info["failures_in_a_row"] >= env.unwrapped.max_consecutive_failures
            ended = "failures" if in_a_row else "cap"
        results.append(
            RoundResult(
                round=spec,
                placed=int(info["placed"]),
                cleared=int(info["cleared"]),
                attempts=int(info["attempts"]),
                successes=int(info["successes"]),
                record="".join(letters),
                ended=ended,
                plan_s=tuple(plan_s),
                scores=tuple(scores),
                carried=tuple(carried),
            )
        )
        pooled = summarize_rounds(results)
        bar.set_postfix(gsr=f"{pooled['gsr']:.0%}", dr=f"{pooled['dr']:.0%}")
    return results


STOP_THRESHOLDS: tuple[float, ...] = tuple(round(0.05 * k, 2) for k in range(20))
"""The stop thresholds `stop_sweep` tries by default: 0, 0.05, ..., 0.95."""


def stop_sweep(
    results: Sequence[RoundResult], thresholds: Sequence[float] = STOP_THRESHOLDS
) -> list[dict[str, Any]]:
    """What each stop threshold would have given on rounds played without a stop.

    Each round is cut where its planner would have stopped (`RoundResult.stopped_below`).

    Args:
        results: Rounds played by a planner that never stops, its scores recorded.
        thresholds: The thresholds to try, each in [0, 1].

    Returns:
        One row per threshold: ``threshold``, pooled ``gsr`` and ``dr``, ``attempts``, and
        ``stopped`` (rounds the threshold ends with ``"no grasp"``).

    Raises:
        ValueError: no rounds, a threshold outside [0, 1], or a round without its scores.
    """
    if not results:
        raise ValueError("stop_sweep needs at least one round")
    rows = []
    for threshold in thresholds:
        if not 0.0 <= float(threshold) <= 1.0:
            raise ValueError(f"a stop threshold must be in [0, 1], got {threshold}")
        cut = [r.stopped_below(float(threshold)) for r in results]
        attempts = sum(r.attempts for r in cut)
        rows.append(
            {
                "threshold": float(threshold),
                "gsr": ratio(sum(r.successes for r in cut), attempts),
                "dr": ratio(sum(r.cleared for r in cut), sum(r.placed for r in cut)),
                "attempts": attempts,
                "stopped": sum(
                    r.ended == NO_GRASP and o.ended != NO_GRASP
                    for r, o in zip(cut, results, strict=True)
                ),
            }
        )
    return rows


def choose_stop(sweep: Sequence[Mapping[str, Any]]) -> float:
    """The threshold of a `stop_sweep` with the largest GSR + DR (the lowest among equals).

    GSR alone rises as a planner tries fewer, surer grasps; DR alone rewards trying every
    grasp; their sum weighs a failed attempt avoided against an object left on the table.
    """
    if not sweep:
        raise ValueError("choose_stop needs a non-empty stop_sweep")
    best = max(sweep, key=lambda row: (round(row["gsr"] + row["dr"], 12), -row["threshold"]))
    return float(best["threshold"])


def _reachable(env: Any, position: np.ndarray) -> np.ndarray:
    """The position clipped into the env's action box (a robot's reach stops at its limits)."""
    low, high = env.unwrapped.workspace.bounds(env.unwrapped.placement_point)
    return np.clip(position, low, high)


BOOTSTRAP_RESAMPLES = 2000


def pooled_interval(
    numerators: Sequence[int], denominators: Sequence[int], seed: int = 0
) -> list[float]:
    """95 % interval of a pooled ratio (sum of numerators / sum of denominators) over rounds.

    The rounds are resampled with replacement (`BOOTSTRAP_RESAMPLES` times, a generator seeded
    with `seed`, so the interval is reproducible) and the 2.5th and 97.5th percentiles of the
    resampled ratios are returned: rounds, not attempts, are the independent units, since the
    attempts of one round depend on one another.

    Args:
        numerators: (R,) per round, e.g. successes or objects cleared.
        denominators: (R,) per round, e.g. attempts or objects placed.
        seed: Seeds the resampling.

    Returns:
        [low, high] in [0, 1].
    """
    num = np.asarray(numerators, dtype=np.float64)
    den = np.asarray(denominators, dtype=np.float64)
    picks = np.random.default_rng(seed).integers(num.size, size=(BOOTSTRAP_RESAMPLES, num.size))
    totals = den[picks].sum(axis=1)
    ratios = np.divide(num[picks].sum(axis=1), totals, out=np.zeros(len(picks)), where=totals > 0)
    return [float(np.percentile(ratios, 2.5)), float(np.percentile(ratios, 97.5))]


def _mean_interval(values: Sequence[float]) -> dict[str, Any]:
    """Mean and its 95 % normal interval over rounds (the mean itself with one round)."""
    values = np.asarray(values, dtype=np.float64)
    mean = float(values.mean())
    half = 0.0
    if values.size > 1:
        half = 1.959964 * float(values.std(ddof=1)) / math.sqrt(values.size)
    return {"mean": mean, "ci95": [max(0.0, mean - half), min(1.0, mean + half)]}


def summarize_rounds(results: Sequence[RoundResult]) -> dict[str, Any]:
    """GSR and DR pooled and per round, outcome counts, how rounds ended, plan times.

    Returns:
        A JSON-ready dict: ``rounds``; ``gsr`` (pooled successes / attempts, as VGN reports it)
        and ``dr`` (pooled cleared / placed), each with a 95 % interval by resampling rounds
        (``gsr_ci95``, ``dr_ci95``: `pooled_interval`); ``per_round``, the mean of each
        round's GSR and DR with a 95 % normal interval; ``attempts``, ``placed``,
        ``cleared``; ``outcomes`` (count per `CLUTTER_OUTCOMES`); ``ended``; ``plan_ms``
        (median, mean, p95 of the plans that returned a pose; None without one).
    """
    if not results:
        raise ValueError("no round results to summarize")
    attempts = sum(r.attempts for r in results)
    placed = sum(r.placed for r in results)
    letters = Counter("".join(r.record for r in results))
    plan_ms = 1000.0 * np.array([s for r in results for s in r.plan_s])
    return {
        "rounds": len(results),
        "gsr": ratio(sum(r.successes for r in results), attempts),
        "gsr_ci95": pooled_interval([r.successes for r in results], [r.attempts for r in results]),
        "dr": ratio(sum(r.cleared for r in results), placed),
        "dr_ci95": pooled_interval([r.cleared for r in results], [r.placed for r in results]),
        "per_round": {
            "gsr": _mean_interval([r.gsr for r in results]),
            "dr": _mean_interval([r.dr for r in results]),
        },
        "attempts": attempts,
        "placed": placed,
        "cleared": sum(r.cleared for r in results),
        "outcomes": {name: letters[CLUTTER_RECORD_CODES[name]] for name in CLUTTER_OUTCOMES},
        "ended": dict(Counter(r.ended for r in results)),
        "plan_ms": {  # None where no plan returned a pose
            "median": float(np.median(plan_ms)) if len(plan_ms) else None,
            "mean": float(np.mean(plan_ms)) if len(plan_ms) else None,
            "p95": float(np.percentile(plan_ms, 95)) if len(plan_ms) else None,
        },
    }


def paired_rounds(
    results: Sequence[Mapping[str, Any]], baseline: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """Two methods on the same rounds, round by round: does the first clear more?

    An exact one-sided sign test over the rounds where the two methods' DR differ (ties say
    nothing about which is better), and the same on GSR.

    Args:
        results: The candidate's rounds (`RoundResult.to_dict` rows).
        baseline: The baseline's, of the same rounds in the same order.

    Returns:
        For ``dr`` and ``gsr``: ``wins``, ``losses``, ``ties`` and ``p_one_sided``.

    Raises:
        ValueError: If the rounds differ (scene, split, objects or seed).
    """
    keys = ("scene", "split", "num_objects", "seed")
    if len(results) != len(baseline) or any(
        tuple(a[k] for k in keys) != tuple(b[k] for k in keys)
        for a, b in zip(results, baseline, strict=False)
    ):
        raise ValueError("paired rounds must be the same rounds in the same order")
    out = {}
    for rate in ("dr", "gsr"):
        a = np.array([_round_rate(r, rate) for r in results])
        b = np.array([_round_rate(r, rate) for r in baseline])
        wins, losses = int(np.sum(a > b)), int(np.sum(a < b))
        n = wins + losses
        tail = sum(math.comb(n, k) for k in range(wins, n + 1))
        out[rate] = {
            "wins": wins,
            "losses": losses,
            "ties": int(len(a) - n),
            "p_one_sided": float(tail / 2**n),
        }
    return out


def _round_rate(row: Mapping[str, Any], rate: str) -> float:
    if rate == "dr":
        return ratio(row["cleared"], row["placed"])
    return ratio(row["successes"], row["attempts"])
