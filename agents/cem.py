"""The cross-entropy-method grasp planner: search 6-DoF grasp poses for the one a scorer rates best.

Works with any `agents.scoring.Scorer` (a trained critic, a heuristic, a user's own). Sees the
object only through the observation (its back-projected depth points, `agents.geometry`).

The search:

1. ``initial_samples`` proposals around the object's visible points, scored; the best
   ``elite_fraction`` of them are the elites. A ``prior_fraction`` of them comes from the
   grasp prior (`agents.prior`: successful training grasps carried over to visible points
   with a similar place on the object), the rest from geometry (`agents.sampling`: straight
   down or from the side).
2. A Gaussian is fitted to the elites over a 6-vector per pose: the position (metres) and the
   rotation vector of the pose relative to the elites' mean rotation (radians, in the gripper's
   own frame: ``R = R_mean * exp(delta)``). Before fitting, each elite is rolled by 180 degrees
   about its approach axis if that brings it closer to the best elite (the same grasp with the
   fingers swapped), so the two halves of a symmetric mode do not average to a bad pose. A
   covariance floor (``position_std_floor``, ``rotation_std_floor``) keeps the search from
   collapsing before it has converged.
3. ``iterations`` times: ``samples_per_iteration`` poses drawn from the Gaussian (positions
   clipped to the box around the object and above the table), scored, elites refitted.
   Poses approaching more steeply from below than ``proposals.max_polar`` score 0 whatever
   the scorer says (`agents.sampling.feasible`): the training data holds almost no grasps from
   there, so a critic's opinion of them is a guess.
4. Robust selection (``robust_candidates`` > 0): the best ``robust_candidates`` poses of the
   whole search are each scored again at ``robust_samples`` small perturbations (Gaussian,
   ``robust_position_std`` metres, ``robust_rotation_std`` radians; the first is the pose
   itself), and the pose whose neighbourhood scores best on average wins. A critic's
   single-pose maximum is often a narrow spike where it is wrong (a planner exploits its
   scorer's errors); a grasp whose neighbours also score well is one the critic is sure of,
   and it tolerates the few millimetres a real arm misses by. (Two variants stay as knobs for
   the studies that measured them, ``robust_quantile`` and ``robust_spacing``; neither is
   used by a shipped planner.)

The returned pose is the best one scored in any round (or the robust pick). Every draw comes
from the planner's `numpy.random.Generator` (seeded), so two planners with one seed plan alike.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from agents.geometry import CloudCache
from agents.heuristics import AntipodalScorer
from agents.prior import GraspPrior, shipped_prior
from agents.sampling import (
    ProposalConfig,
    clip_positions,
    feasible,
    position_bounds,
    sample_proposals,
)
from agents.scoring import Scorer, score_poses
from grasp_env.observation import CheckedObservation
from grasp_env.poses import nearest_finger_swap
from grasp_env.validation import positive_int

__all__ = [
    "CEMConfig",
    "CEMIteration",
    "CEMPlanner",
    "CEMResult",
    "RobustPick",
    "reconfigured",
    "spread_out",
]


@dataclass(frozen=True)
class CEMConfig:
    """The CEM planner's knobs.

    The number of poses scored per plan is ``initial_samples + iterations *
    samples_per_iteration + robust_candidates * robust_samples`` (`total_samples`; what a plan
    costs is measured by ``python benchmarks/grasp_success.py``).

    Attributes:
        initial_samples: Proposals scored in the first round. Defaults to 600.
        samples_per_iteration: Poses drawn from the Gaussian in each later round.
            Defaults to 300.
        iterations: Rounds after the first (0: rank the proposals only). Defaults to 3.
        elite_fraction: Share of a round's poses the Gaussian is refitted on, in (0, 1]; at
            least `min_elites` are kept. Defaults to 0.1.
        min_elites: Fewest elites per round, >= 2. Defaults to 8.
        position_std_floor: Smallest standard deviation of the position, metres, added to
            the fitted covariance's diagonal. Defaults to 0.003.
        rotation_std_floor: Smallest standard deviation of each rotation-vector component,
            radians. Defaults to 0.04.
        prior_fraction: Share of the first round's proposals drawn from the grasp prior,
            in [0, 1]. Defaults to 0.8.
        antipodal_fraction: Share of the first round's proposals that are the antipodal
            heuristic's picks: the best `antipodal_fraction * initial_samples` of
            `antipodal_pool` times as many geometric proposals, ranked by
            `agents.heuristics.AntipodalScorer` on the depth cloud, so the scorer also ranks
            what geometry finds. ``prior_fraction + antipodal_fraction`` is at most 1; the rest
            are geometric proposals. Defaults to 0.
        antipodal_pool: How many geometric proposals the heuristic ranks per pick, >= 1.
            Defaults to 4.
        robust_candidates: Best poses of the search re-scored at perturbations (0: return the
            single best pose). Defaults to 16.
        robust_samples: Perturbations per candidate, the candidate itself included.
            Defaults to 16.
        robust_position_std: Standard deviation of the perturbations' positions, metres.
            Defaults to 0.005.
        robust_rotation_std: Of their rotation-vector components, radians. Defaults to 0.05.
        robust_spacing: ``(metres, radians)``: two robust candidates are at least this far
            apart in position or in angle (up to the finger swap); the candidates are then the
            best poses picked greedily by score, each skipping poses within both distances of
            one already picked (filled up with the best of the rest if too few are apart).
            None (the default): the best ``robust_candidates`` poses outright, which after CEM
            has converged are near-copies of one pose. Measured and not adopted: every setting
            tried held no more grasps than the default (the experiments index,
            ``experiments/README.md``, has the figures and commands); kept so those studies
            can be rerun (``make -C experiments critic-select CEM='{"robust_spacing": ...}'``).
        robust_quantile: None (the default): a candidate's neighbourhood scores its mean over
            the perturbations; a number q in [0, 1]: their q-quantile instead (0.25: the
            fourth-worst of 16), a pessimistic pick that shuns poses a few millimetres from
            failing. Measured and not adopted, like `robust_spacing`: every setting tried lost
            to the mean by the paired rule (``experiments/README.md``); kept so the study can
            be rerun.
        proposals: Where the first round's proposals come from and the box every pose is
            kept in (near the object, above the table, not from below).
    """

    initial_samples: int = 600
    samples_per_iteration: int = 300
    iterations: int = 3
    elite_fraction: float = 0.1
    min_elites: int = 8
    position_std_floor: float = 0.003
    rotation_std_floor: float = 0.04
    prior_fraction: float = 0.8
    antipodal_fraction: float = 0.0
    antipodal_pool: int = 4
    robust_candidates: int = 16
    robust_samples: int = 16
    robust_position_std: float = 0.005
    robust_rotation_std: float = 0.05
    robust_spacing: tuple[float, float] | None = None
    robust_quantile: float | None = None
    proposals: ProposalConfig = field(default_factory=ProposalConfig)

    def __post_init__(self) -> None:
        positive_int("CEMConfig.initial_samples", self.initial_samples)
        positive_int("CEMConfig.samples_per_iteration", self.samples_per_iteration)
        positive_int("CEMConfig.iterations", self.iterations, minimum=0)
        positive_int("CEMConfig.min_elites", self.min_elites, minimum=2)
        positive_int("CEMConfig.robust_candidates", self.robust_candidates, minimum=0)
        positive_int("CEMConfig.robust_samples", self.robust_samples)
        if not (isinstance(self.prior_fraction, (int, float)) and 0.0 <= self.prior_fraction <= 1):
            raise ValueError(
                f"CEMConfig.prior_fraction must be in [0, 1], got {self.prior_fraction!r}"
            )
        if not (
            isinstance(self.antipodal_fraction, (int, float))
            and 0.0 <= self.antipodal_fraction <= 1.0 - self.prior_fraction + 1e-12
        ):
            raise ValueError(
                "CEMConfig.antipodal_fraction must be in [0, 1 - prior_fraction] = "
                f"[0, {1.0 - self.prior_fraction:g}], got {self.antipodal_fraction!r}"
            )
        positive_int("CEMConfig.antipodal_pool", self.antipodal_pool)
        if not (isinstance(self.elite_fraction, (int, float)) and 0.0 < self.elite_fraction <= 1.0):
            raise ValueError(
                f"CEMConfig.elite_fraction must be in (0, 1], got {self.elite_fraction!r}"
            )
        for name in (
            "position_std_floor",
            "rotation_std_floor",
            "robust_position_std",
            "robust_rotation_std",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"CEMConfig.{name} must be a number > 0, got {value!r}")
        if self.robust_spacing is not None and not (
            isinstance(self.robust_spacing, tuple)
            and len(self.robust_spacing) == 2
            and all(
                isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0
                for v in self.robust_spacing
            )
        ):
            raise ValueError(
                "CEMConfig.robust_spacing must be None or a (metres, radians) tuple of two "
                f"numbers >= 0, got {self.robust_spacing!r}"
            )
        if self.robust_quantile is not None and not (
            isinstance(self.robust_quantile, (int, float)) and 0.0 <= self.robust_quantile <= 1.0
        ):
            raise ValueError(
                "CEMConfig.robust_quantile must be None or a number in [0, 1], got "
                f"{self.robust_quantile!r}"
            )
        if not isinstance(self.proposals, ProposalConfig):
            raise TypeError(
                f"CEMConfig.proposals must be a ProposalConfig, got {type(self.proposals).__name__}"
            )

    @property
    def total_samples(self) -> int:
        """Poses scored per plan."""
        search = self.initial_samples + self.iterations * self.samples_per_iteration
        return search + self.robust_candidates * self.robust_samples

    def elite_count(self, n: int) -> int:
        """Elites kept from a round of ``n`` poses."""
        return min(n, max(self.min_elites, math.ceil(self.elite_fraction * n)))


@dataclass(frozen=True)
class CEMIteration:
    """One round of the search (round 0 scores the proposals).

    Attributes:
        samples: (N, 7) poses scored, world, xyz metres + quaternion xyzw.
        scores: (N,) their scores.
        elite_indices: (K,) indices into `samples` of the elites, best first.
        elite_mean: (7,) the fitted Gaussian's mean pose (position, mean rotation).
        elite_cov: (6, 6) its covariance over (position metres, rotation vector radians).
        best_pose: (7,) the best pose scored so far (this round included).
        best_score: Its score.
    """

    samples: np.ndarray
    scores: np.ndarray
    elite_indices: np.ndarray
    elite_mean: np.ndarray
    elite_cov: np.ndarray
    best_pose: np.ndarray
    best_score: float


@dataclass(frozen=True)
class RobustPick:
    """The robust selection of a plan (`CEMConfig.robust_candidates`).

    Attributes:
        candidates: (K, 7) the search's best poses (`CEMConfig.robust_spacing`: the best ones
            apart), best single score first.
        scores: (K, M) their scores at the perturbations (column 0: the pose itself).
        values: (K,) each row's mean, or its quantile (`CEMConfig.robust_quantile`).
        chosen: Index of the candidate returned (the best value).
    """

    candidates: np.ndarray
    scores: np.ndarray
    values: np.ndarray
    chosen: int


@dataclass(frozen=True)
class CEMResult:
    """What one plan found.

    Attributes:
        pose: (7,) the best pose scored, world, xyz metres + quaternion xyzw.
        score: Its score.
        history: One `CEMIteration` per round.
        robust: The robust selection's candidates and scores (None when it is off).
        elapsed_s: Wall time of the plan, seconds.
        scorer_s: Of which inside the scorer, seconds.
    """

    pose: np.ndarray
    score: float
    history: tuple[CEMIteration, ...]
    robust: RobustPick | None
    elapsed_s: float
    scorer_s: float

    @property
    def scored(self) -> int:
        """Poses scored."""
        robust = 0 if self.robust is None else self.robust.scores.size
        return sum(len(it.samples) for it in self.history) + robust

    @property
    def overhead_s(self) -> float:
        """Time spent in the planner itself (sampling, fitting, checks), seconds."""
        return self.elapsed_s - self.scorer_s


def spread_out(
    poses: np.ndarray, order: np.ndarray, k: int, spacing_m: float, spacing_rad: float
) -> np.ndarray:
    """Up to ``k`` poses in ranked order, pairwise apart in position or angle.

    Greedy, as non-maximum suppression: keep the best pose left, drop every pose within
    ``spacing_m`` metres AND ``spacing_rad`` radians of it (up to the finger swap,
    `grasp_env.poses.FINGER_SWAP`), repeat. If fewer than ``k`` poses are apart, the best of
    the dropped ones fill up the list.

    Args:
        poses: (N, 7) world poses, xyz metres + quaternion xyzw.
        order: (N,) indices into ``poses``, best first.
        k: How many to return.
        spacing_m: Position distance, metres.
        spacing_rad: Angle, radians.

    Returns:
        (min(k, N),) indices into ``poses``: the kept ones in ranked order, then the fill.
    """
    matrices = Rotation.from_quat(poses[:, 3:]).as_matrix()
    # cos of the angle between R_a and R_b is (trace(R_a^T R_b) - 1) / 2; the finger swap
    # (a half turn about the approach axis z) flips the sign of the x and y columns' terms.
    min_trace = 1.0 + 2.0 * math.cos(min(spacing_rad, math.pi))
    remaining = np.asarray(order)
    kept: list[int] = []
    while remaining.size and len(kept) < k:
        best, rest = remaining[0], remaining[1:]
        kept.append(int(best))
        columns = np.einsum("nij,ij->nj", matrices[rest], matrices[best])
        trace = np.maximum(columns.sum(axis=1), columns[:, 2] - columns[:, 0] - columns[:, 1])
        gap = np.linalg.norm(poses[rest, :3] - poses[best, :3], axis=1)
        remaining = rest[~((gap <= spacing_m) & (trace >= min_trace))]
    chosen = np.asarray(kept, dtype=np.int64)
    if len(chosen) < k:
        fill = np.asarray(order)[~np.isin(order, chosen)]
        chosen = np.concatenate([chosen, fill[: k - len(chosen)]])
    return chosen


def _fit(elites: np.ndarray, floor: np.ndarray) -> tuple[np.ndarray, Rotation, np.ndarray]:
    """Gaussian over (position, rotation vector about the mean rotation) of (K, 7) elites."""
    best = Rotation.from_quat(elites[0, 3:])
    rotations, _ = nearest_finger_swap(Rotation.from_quat(elites[:, 3:]), best)
    mean_rotation = best * Rotation.from_rotvec((best.inv() * rotations).as_rotvec().mean(axis=0))
    x = np.concatenate([elites[:, :3], (mean_rotation.inv() * rotations).as_rotvec()], axis=1)
    mean = x.mean(axis=0)
    cov = (x - mean).T @ (x - mean) / len(x) + np.diag(floor**2)
    return mean, mean_rotation, cov


class CEMPlanner:
    """Cross-entropy-method search over 6-DoF grasp poses, ranked by a scorer.

    Args:
        scorer: Anything with ``score(observation, poses) -> (N,) probabilities``.
        config: The knobs; defaults to `CEMConfig()`.
        seed: Seeds the planner's generator; successive plans continue its stream.
        prior: The grasp prior the first round draws from; defaults to the shipped one
            (`agents.prior.load_prior`, read once per process) when `prior_fraction` > 0.

    Attributes:
        last_result: The `CEMResult` of the latest plan (None before the first).
    """

    def __init__(
        self,
        scorer: Scorer,
        config: CEMConfig | None = None,
        seed: int = 0,
        prior: GraspPrior | None = None,
    ) -> None:
        if not callable(getattr(scorer, "score", None)):
            raise TypeError(
                f"scorer must have a score(observation, poses) method, got {type(scorer).__name__}"
            )
        config = CEMConfig() if config is None else config
        if not isinstance(config, CEMConfig):
            raise TypeError(f"config must be a CEMConfig, got {type(config).__name__}")
        self.scorer = scorer
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.last_result: CEMResult | None = None
        if prior is None and config.prior_fraction > 0.0:
            prior = shipped_prior()
        self.prior = prior
        self._clouds = CloudCache()
        self._antipodal = AntipodalScorer()
        c = config
        self._floor = np.array([c.position_std_floor] * 3 + [c.rotation_std_floor] * 3)

    def __repr__(self) -> str:
        return f"CEMPlanner(scorer={type(self.scorer).__name__}, config={self.config})"

    def with_config(self, config: CEMConfig, seed: int = 0) -> CEMPlanner:
        """A new planner like this one (its scorer, prior, kind) with another config and seed."""
        return type(self)(self.scorer, config, seed=seed, prior=self.prior)

    def reseed(self, seed: int) -> None:
        """Restart the planner's generator from a seed (the benchmark does, per episode)."""
        self.rng = np.random.default_rng(seed)

    @property
    def last_history(self) -> tuple[CEMIteration, ...]:
        """The rounds of the latest plan (empty before the first)."""
        return () if self.last_result is None else self.last_result.history

    @property
    def last_score(self) -> float | None:
        """The score of the latest plan's pose (None before the first)."""
        return None if self.last_result is None else self.last_result.score

    def plan(self, observation: Mapping) -> np.ndarray:
        """The best grasp pose found for an observation.

        Args:
            observation: VRGrasp-v0's observation dict (or a
                `grasp_env.observation.CheckedObservation` of one).

        Returns:
            (7,) float64 world pose, xyz metres + quaternion xyzw.

        Raises:
            ValueError: For a malformed observation, one whose mask is empty, or a scorer
                whose output is malformed.
        """
        return self.search(observation).pose

    def search(self, observation: Mapping) -> CEMResult:
        """Run the search; returns the best pose, its score and the history (`CEMResult`).

        The observation is checked once (`grasp_env.observation.CheckedObservation`) and the
        checked one is what the cloud, the proposals and the scorer get in every round, so
        none of them checks or hashes it again.
        """
        start = time.perf_counter()
        config = self.config
        observation = CheckedObservation.of(observation)
        cloud = self._clouds.get(observation)
        bounds = position_bounds(cloud, config.proposals)
        samples = self._proposals(observation, cloud, bounds)
        history: list[CEMIteration] = []
        best_pose, best_score, scorer_s = samples[0], -math.inf, 0.0
        gaussian: tuple[np.ndarray, Rotation, np.ndarray] | None = None
        for _ in range(config.iterations + 1):
            if gaussian is not None:
                samples = self._draw(*gaussian, config.samples_per_iteration, bounds)
            tick = time.perf_counter()
            scores = self._score(observation, samples)
            scorer_s += time.perf_counter() - tick
            elites = self._elites(samples, scores)
            if scores[elites[0]] > best_score:
                best_pose, best_score = samples[elites[0]].copy(), float(scores[elites[0]])
            gaussian = mean, rotation, cov = _fit(samples[elites], self._floor)
            history.append(
                CEMIteration(
                    samples=samples,
                    scores=scores,
                    elite_indices=elites,
                    elite_mean=np.concatenate([mean[:3], rotation.as_quat()]),
                    elite_cov=cov,
                    best_pose=best_pose,
                    best_score=best_score,
                )
            )
        robust = None
        if config.robust_candidates:
            tick = time.perf_counter()
            robust = self._robust_pick(observation, history, bounds)
            scorer_s += time.perf_counter() - tick
            best_pose = robust.candidates[robust.chosen]
            best_score = float(robust.values[robust.chosen])
        self.last_result = CEMResult(
            pose=best_pose,
            score=best_score,
            history=tuple(history),
            robust=robust,
            elapsed_s=time.perf_counter() - start,
            scorer_s=scorer_s,
        )
        return self.last_result

    def _elites(self, samples: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """Indices of a round's elites into its (N, 7) samples, best first."""
        order = np.argsort(-scores, kind="stable")
        return order[: self.config.elite_count(len(samples))]

    def _proposals(
        self, observation: Mapping, cloud, bounds: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """The first round's (initial_samples, 7) poses: geometric, the prior's, antipodal."""
        return self._proposals_on(observation, cloud, bounds, self.config.initial_samples)

    def _proposals_on(
        self, observation: Mapping, cloud, bounds: tuple[np.ndarray, np.ndarray], n: int
    ) -> np.ndarray:
        """(n, 7) proposals around a cloud's points, mixed as `CEMConfig` says.

        The antipodal heuristic ranks its pool on ``observation``'s cloud (which may hold more
        than ``cloud``: a clutter scene's every object).
        """
        c = self.config
        n_prior = round(n * c.prior_fraction) if self.prior is not None else 0
        n_antipodal = min(round(n * c.antipodal_fraction), n - n_prior)
        n_geometric = n - n_prior - n_antipodal
        parts = []
        if n_geometric > 0:
            parts.append(sample_proposals(cloud, n_geometric, self.rng, c.proposals))
        if n_prior:
            drawn = self.prior.sample(cloud, n_prior, self.rng)
            drawn[:, :3] = clip_positions(drawn[:, :3], bounds)
            parts.append(drawn)
        if n_antipodal:
            pool = sample_proposals(cloud, n_antipodal * c.antipodal_pool, self.rng, c.proposals)
            ranked = np.argsort(-self._antipodal.score(observation, pool), kind="stable")
            parts.append(pool[ranked[:n_antipodal]])
        return np.concatenate(parts)

    def _score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """The scorer's (N,) scores, 0 for infeasible poses (`agents.sampling.feasible`)."""
        scores = score_poses(self.scorer, observation, poses)
        return np.where(feasible(poses, self.config.proposals), scores, 0.0)

    def _robust_pick(
        self,
        observation: Mapping,
        history: list[CEMIteration],
        bounds: tuple[np.ndarray, np.ndarray],
    ) -> RobustPick:
        """Re-score the search's best poses at perturbations; the best neighbourhood wins."""
        c = self.config
        samples = np.concatenate([it.samples for it in history])
        scores = np.concatenate([it.scores for it in history])
        order = np.argsort(-scores, kind="stable")
        if c.robust_spacing is None:
            top = order[: c.robust_candidates]
        else:
            top = spread_out(samples, order, c.robust_candidates, *c.robust_spacing)
        candidates = samples[top]
        k, m = len(candidates), c.robust_samples
        noise = self.rng.standard_normal((k, m, 6))
        noise[:, 0] = 0.0
        positions = candidates[:, None, :3] + c.robust_position_std * noise[..., :3]
        rotations = Rotation.from_quat(np.repeat(candidates[:, 3:], m, axis=0)) * (
            Rotation.from_rotvec(c.robust_rotation_std * noise[..., 3:].reshape(-1, 3))
        )
        poses = np.concatenate(
            [clip_positions(positions.reshape(-1, 3), bounds), rotations.as_quat()], axis=1
        )
        poses[::m] = candidates  # the candidates themselves, exactly
        robust = self._score(observation, poses).reshape(k, m)
        if c.robust_quantile is None:
            values = robust.mean(axis=1)
        else:
            values = np.quantile(robust, c.robust_quantile, axis=1)
        return RobustPick(candidates, robust, values, int(np.argmax(values)))

    def _draw(
        self,
        mean: np.ndarray,
        rotation: Rotation,
        cov: np.ndarray,
        n: int,
        bounds: tuple[np.ndarray, np.ndarray],
    ) -> np.ndarray:
        """(n, 7) poses from the Gaussian, positions clipped into the bounds."""
        # The covariance holds the floor on its diagonal, so it is positive definite.
        x = mean + self.rng.standard_normal((n, 6)) @ np.linalg.cholesky(cov).T
        rotations = rotation * Rotation.from_rotvec(x[:, 3:])
        return np.concatenate([clip_positions(x[:, :3], bounds), rotations.as_quat()], axis=1)


def reconfigured(planner: CEMPlanner, changes: Mapping[str, Any], seed: int = 0) -> CEMPlanner:
    """A new CEM planner of the same kind, scorer and prior, some `CEMConfig` fields changed.

    Args:
        planner: The planner to copy.
        changes: Field names to new values; lists become tuples (as JSON gives them, e.g.
            ``{"robust_spacing": [0.01, 0.25]}``).
        seed: The new planner's seed.

    Raises:
        ValueError: for a name that is not a `CEMConfig` field, or a value it refuses.
    """
    fields = {f.name for f in dataclasses.fields(CEMConfig)}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ValueError(f"not CEMConfig fields: {unknown}; expected some of {sorted(fields)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in changes.items()}
    config = dataclasses.replace(planner.config, **values)
    return planner.with_config(config, seed=seed)
