"""The two protocols of the agents, `Scorer` and `Planner`, and the check of what a scorer returns.

Anything with ``score(observation, poses) -> probabilities`` is a `Scorer`: the trained critics
(`critic.GraspCritic`), the heuristics in `agents.heuristics`, a user's own. Anything with
``plan(observation) -> pose`` and ``reseed(seed)`` is a `Planner`: `agents.cem.CEMPlanner`, the
heuristics, a user's own (`agents.planners.register_planner` makes it buildable by name).
`ProductScorer` and `MeanScorer` combine scorers (a critic tempered by geometry; an ensemble).
Planners never trust a scorer's output: `score_poses` calls it and checks the result (shape,
finite, in [0, 1]), naming the scorer in the error. `PoseBumpScorer` is a toy scorer with a
known optimum, for tests and for timing a planner's own overhead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_env.poses import nearest_finger_swap, validate_poses

__all__ = [
    "MeanScorer",
    "NoGraspFound",
    "Planner",
    "PoseBumpScorer",
    "ProductScorer",
    "Scorer",
    "check_poses",
    "check_scores",
    "score_poses",
    "symmetric_angle",
]


class NoGraspFound(Exception):
    """A planner looked and found no grasp worth trying (VGN's "no grasp found").

    A clutter round ends there (`agents.clutter.run_rounds`: ``ended="no grasp"``), with no
    attempt made: what a planner should raise when its best score is under its threshold,
    rather than try a grasp it expects to fail.
    """


@runtime_checkable
class Scorer(Protocol):
    """Ranks grasp poses on one observation.

    What callers rely on:

    - scores are probabilities: (N,) finite numbers in [0, 1], one per pose, in the poses'
      order (`score_poses` checks this and names the scorer when it is broken);
    - a planner asks about the same observation many times (CEM: 5 batches per plan), so a
      scorer with per-observation work (a critic's image encoding) should do it once and
      cache it, keyed by the observation's content (`grasp_env.observation.observation_key`);
    - a score depends on the observation and the pose only, not on what was asked before.
    """

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """Success probabilities of grasp poses.

        Args:
            observation: VRGrasp-v0's observation dict.
            poses: (N, 7) world-frame gripper poses, xyz metres + quaternion xyzw.

        Returns:
            (N,) probabilities in [0, 1].
        """
        ...


@runtime_checkable
class Planner(Protocol):
    """Chooses one grasp pose for an observation.

    What callers rely on: `plan` sees only the observation (no simulator state); every random
    draw comes from the planner's own generator, so after ``reseed(s)`` the same observation
    gives the same pose (the benchmark reseeds per episode, so a result does not depend on the
    order of the episodes).
    """

    def plan(self, observation: Mapping) -> np.ndarray:
        """The chosen grasp: (7,) world pose, xyz metres + quaternion xyzw."""
        ...

    def reseed(self, seed: int) -> None:
        """Restart the planner's random generator from `seed`."""
        ...


def _name(scorer: object) -> str:
    return type(scorer).__name__ if not isinstance(scorer, type) else scorer.__name__


def check_poses(poses: np.ndarray) -> np.ndarray:
    """Check poses and normalize their quaternions (`grasp_env.poses.validate_poses`).

    Args:
        poses: (N, 7) or (7,) xyz metres + quaternion xyzw.

    Returns:
        (N, 7) float64, quaternions normalized.

    Raises:
        ValueError: If `poses` is not numeric, for the wrong shape, non-finite values or a zero
            quaternion.
    """
    return validate_poses(poses)


def check_scores(scores: object, n_poses: int, scorer: object) -> np.ndarray:
    """Check what a scorer returned for ``n_poses`` poses.

    Args:
        scores: The scorer's return value; must be (n_poses,) finite numbers in [0, 1].
        n_poses: How many poses it was asked about.
        scorer: The scorer (named in the error message).

    Returns:
        (n_poses,) float64 probabilities.

    Raises:
        ValueError: Naming the scorer, for the wrong shape, NaN/inf or values outside [0, 1].
    """
    name = _name(scorer)
    try:
        arr = np.asarray(scores, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"scorer {name}.score returned {type(scores).__name__}, not (N,) numbers"
        ) from err
    if arr.shape != (n_poses,):
        raise ValueError(
            f"scorer {name}.score returned shape {arr.shape} for {n_poses} poses; "
            f"expected ({n_poses},), one probability per pose"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(
            f"scorer {name}.score returned {int(bad.sum())} non-finite value(s) (NaN or inf), "
            f"first at index {int(np.flatnonzero(bad)[0])}; expected probabilities in [0, 1]"
        )
    outside = (arr < 0.0) | (arr > 1.0)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(
            f"scorer {name}.score returned {int(outside.sum())} value(s) outside [0, 1], e.g. "
            f"{arr[i]!r} at index {i}; expected probabilities"
        )
    return arr


def score_poses(scorer: Scorer, observation: Mapping, poses: np.ndarray) -> np.ndarray:
    """Ask a scorer about poses and check its answer (`check_scores`).

    Args:
        scorer: Anything with ``score(observation, poses)``.
        observation: VRGrasp-v0's observation dict.
        poses: (N, 7) world-frame poses, xyz metres + quaternion xyzw.

    Returns:
        (N,) float64 probabilities in [0, 1].

    Raises:
        TypeError: If ``scorer`` has no callable ``score``.
        ValueError: If its output is malformed (see `check_scores`).
    """
    if not callable(getattr(scorer, "score", None)):
        raise TypeError(
            f"a scorer needs a score(observation, poses) method; {_name(scorer)} has none"
        )
    return check_scores(scorer.score(observation, poses), len(poses), scorer)


def symmetric_angle(quaternions: np.ndarray, reference: Rotation) -> np.ndarray:
    """Angle from each rotation to a reference, up to the gripper's 180-degree roll symmetry.

    Args:
        quaternions: (N, 4) xyzw.
        reference: One rotation.

    Returns:
        (N,) radians in [0, pi].
    """
    return nearest_finger_swap(Rotation.from_quat(quaternions), reference)[1]


class PoseBumpScorer:
    """A toy scorer: a Gaussian bump around one known pose (for tests and timing).

    ``score = peak * exp(-|p - p*|^2 / (2 s_p^2) - angle(R, R*)^2 / (2 s_r^2))`` with the angle
    taken up to the gripper's roll symmetry.

    Args:
        pose: (7,) the optimum, xyz metres + quaternion xyzw.
        position_scale: s_p, metres. Defaults to 0.02.
        angle_scale: s_r, radians. Defaults to 0.4.
        peak: The score at the optimum, in (0, 1]. Defaults to 1.
    """

    def __init__(
        self,
        pose: np.ndarray,
        position_scale: float = 0.02,
        angle_scale: float = 0.4,
        peak: float = 1.0,
    ) -> None:
        self.pose = check_poses(pose)[0]
        if not (position_scale > 0 and angle_scale > 0):
            raise ValueError(
                f"position_scale and angle_scale must be > 0, got {position_scale}, {angle_scale}"
            )
        if not 0.0 < peak <= 1.0:
            raise ValueError(f"peak must be in (0, 1], got {peak}")
        self.position_scale = float(position_scale)
        self.angle_scale = float(angle_scale)
        self.peak = float(peak)
        self._rotation = Rotation.from_quat(self.pose[3:])
        self.calls = 0

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """Bump values of (N, 7) poses; the observation is ignored. Returns (N,) in [0, peak]."""
        arr = check_poses(poses)
        self.calls += 1
        d2 = np.sum((arr[:, :3] - self.pose[:3]) ** 2, axis=1) / self.position_scale**2
        a2 = (symmetric_angle(arr[:, 3:], self._rotation) / self.angle_scale) ** 2
        return self.peak * np.exp(-0.5 * (d2 + a2))


class ProductScorer:
    """Two scorers combined: ``a ** weights[0] * b ** weights[1]`` per pose.

    A critic's opinion tempered by geometry: with an antipodal heuristic as ``b`` and a weight
    below 1 on it, a pose the critic likes but whose jaws would close on nothing scores low,
    while the critic still ranks the poses geometry allows.

    Args:
        a: The first scorer (e.g. a critic).
        b: The second (e.g. `agents.AntipodalScorer`).
        weights: Exponents of the two, >= 0 each. Defaults to (1, 0.5).
    """

    def __init__(self, a: Scorer, b: Scorer, weights: tuple[float, float] = (1.0, 0.5)) -> None:
        for name, scorer in (("a", a), ("b", b)):
            if not callable(getattr(scorer, "score", None)):
                raise TypeError(f"{name} must have a score(observation, poses) method")
        w = tuple(float(x) for x in weights)
        if len(w) != 2 or not all(np.isfinite(x) and x >= 0.0 for x in w):
            raise ValueError(f"weights must be two numbers >= 0, got {weights!r}")
        self.a, self.b, self.weights = a, b, w

    def __repr__(self) -> str:
        return f"ProductScorer({_name(self.a)}, {_name(self.b)}, weights={self.weights})"

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """(N,) ``a ** w0 * b ** w1`` of (N, 7) poses, in [0, 1]."""
        first = score_poses(self.a, observation, poses)
        second = score_poses(self.b, observation, poses)
        return first ** self.weights[0] * second ** self.weights[1]

    def check_env(self, env: object, strict: bool = False) -> list[str]:
        """What either scorer says of an env's gripper and camera (`critic.GraspCritic`)."""
        return _check_envs((self.a, self.b), env, strict)


def _check_envs(scorers: Sequence[object], env: object, strict: bool) -> list[str]:
    """What the scorers that know a rig (`critic.GraspCritic.check_env`) say of an env."""
    found: list[str] = []
    for scorer in scorers:
        check = getattr(scorer, "check_env", None)
        if callable(check):
            found += check(env, strict=strict)
    return found


class MeanScorer:
    """An ensemble: the weighted mean of several scorers' probabilities per pose.

    Critics trained alike but apart (another seed, other batches) err on different poses, and a
    planner exploits whichever error it finds; the mean keeps a pose only as good as the
    members agree it is. Each member encodes the observation once (its own cache), so an
    ensemble of k critics costs about k times one critic per plan.

    Args:
        scorers: Two or more scorers.
        weights: One weight >= 0 per scorer, not all 0; normalized to sum to 1. Defaults to
            equal weights.

    Attributes:
        scorers: The members, in order.
        weights: (k,) the normalized weights.
    """

    def __init__(self, scorers: Sequence[Scorer], weights: Sequence[float] | None = None) -> None:
        scorers = list(scorers)
        if len(scorers) < 2:
            raise ValueError(f"a MeanScorer needs at least 2 scorers, got {len(scorers)}")
        for i, scorer in enumerate(scorers):
            if not callable(getattr(scorer, "score", None)):
                raise TypeError(
                    f"scorers[{i}] ({_name(scorer)}) has no score(observation, poses) method"
                )
        w = np.ones(len(scorers)) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != (len(scorers),) or not np.all(np.isfinite(w) & (w >= 0)) or w.sum() <= 0:
            raise ValueError(
                f"weights must be {len(scorers)} numbers >= 0, not all 0, got {weights!r}"
            )
        self.scorers = scorers
        self.weights = w / w.sum()

    def __repr__(self) -> str:
        members = ", ".join(_name(s) for s in self.scorers)
        return f"MeanScorer([{members}], weights={np.round(self.weights, 3).tolist()})"

    @property
    def aim(self) -> str | None:
        """The members' common aim (`critic.views.AIMS`), None if they have none or differ.

        Setting it sets every member that has an aim (`critic.GraspCritic.aim`).
        """
        aims = {s.aim for s in self.scorers if hasattr(s, "aim")}
        return aims.pop() if len(aims) == 1 else None

    @aim.setter
    def aim(self, value: str) -> None:
        for scorer in self.scorers:
            if hasattr(scorer, "aim"):
                scorer.aim = value

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """(N,) weighted mean of the members' probabilities of (N, 7) poses, in [0, 1]."""
        total = np.zeros(len(poses))
        for weight, scorer in zip(self.weights, self.scorers, strict=True):
            total += weight * score_poses(scorer, observation, poses)
        return np.clip(total, 0.0, 1.0)

    def check_env(self, env: object, strict: bool = False) -> list[str]:
        """What any member says of an env's gripper and camera (`critic.GraspCritic`)."""
        return _check_envs(self.scorers, env, strict)
