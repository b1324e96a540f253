"""CEM over a whole clutter scene: proposals on every visible object, one critic, one batch.

`SceneCEMPlanner` is the cross-entropy-method planner (`agents.cem.CEMPlanner`) for a
`VRGraspClutter-v0` observation (or a real frame's, `observation_from_rgbd(..., mode="scene")`):

1. The first round's ``initial_samples`` proposals are shared equally among the visible
   objects (`agents.clutter.visible_objects`); each object's share is drawn as the
   single-object planner draws it, from that object's own points (the grasp prior's grasps
   carried to the object, the antipodal heuristic's picks, geometric ones). The antipodal
   heuristic ranks its pool on the whole scene's points, so it sees the neighbours its
   fingers would hit.
2. Every pose of a round is scored in one batch by the scorer on the whole scene (every
   object under the mask). A critic aimed at the view (``aim="view"``: the grid placed where
   the camera's axis meets the table, the workspace's centre) reconstructs the whole
   workspace once per plan; its crop around a grasp holds the neighbours too.
3. The elites are the best poses within `elite_radius` of the round's best one: the Gaussian
   is fitted to one object's grasps, not to an average of grasps on two objects.
4. The robust pick, as the single-object planner's: the candidate whose neighbourhood scores
   best. Its neighbourhood's mean score is `last_score`; when it is under `stop_below`, the
   plan raises `agents.scoring.NoGraspFound` and the clutter round ends (VGN's "no grasp
   found"). How the shipped planner's threshold was chosen: ``docs/clutter.md``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from agents.cem import CEMConfig, CEMPlanner
from agents.clutter import (
    MIN_SEGMENT_PIXELS,
    checked_stop,
    object_observation,
    scene_observation,
    stop_if_below,
    visible_objects,
)
from agents.geometry import ObjectCloud
from agents.prior import GraspPrior
from agents.sampling import clip_positions
from agents.scoring import Scorer
from grasp_env.observation import ObjectNotInView

__all__ = ["ELITE_RADIUS", "SceneCEMPlanner"]

ELITE_RADIUS = 0.04
"""Elites lie within this of the round's best pose, metres: about half the gap between the
centres of two neighbours in a packed scene, wider than one object's grasp positions spread."""


class SceneCEMPlanner(CEMPlanner):
    """CEM over every visible object of a clutter scene (module doc).

    Args:
        scorer: Scores poses on the whole-scene observation (a critic: ``aim="view"``).
        config: CEM's knobs (`agents.cem.CEMConfig`); `initial_samples` is the round's
            total over all objects.
        seed: Seeds the planner's generator.
        prior: The grasp prior; defaults to the shipped one.
        stop_below: A plan whose robust score (`last_score`) is under this raises
            `NoGraspFound`, in [0, 1]; None never stops.
        elite_radius: Elites lie within this of the round's best pose, metres; None fits
            the Gaussian to the best poses wherever they are.
        min_pixels: Smallest object segment proposals are drawn on.

    Raises:
        ValueError: a `stop_below` outside [0, 1] or an `elite_radius` not above 0.
    """

    def __init__(
        self,
        scorer: Scorer,
        config: CEMConfig | None = None,
        seed: int = 0,
        prior: GraspPrior | None = None,
        stop_below: float | None = None,
        elite_radius: float | None = ELITE_RADIUS,
        min_pixels: int = MIN_SEGMENT_PIXELS,
    ) -> None:
        super().__init__(scorer, config, seed, prior)
        self.stop_below = checked_stop(stop_below)
        if elite_radius is not None and not float(elite_radius) > 0.0:
            raise ValueError(f"elite_radius must be above 0 metres or None, got {elite_radius}")
        self.elite_radius = None if elite_radius is None else float(elite_radius)
        self.min_pixels = int(min_pixels)
        self._objects: list[dict[str, np.ndarray]] = []

    def __repr__(self) -> str:
        return (
            f"SceneCEMPlanner(scorer={type(self.scorer).__name__}, stop_below={self.stop_below}, "
            f"elite_radius={self.elite_radius}, config={self.config})"
        )

    def with_config(self, config: CEMConfig, seed: int = 0) -> SceneCEMPlanner:
        """A new planner like this one (scorer, prior, stop, radius) with another config."""
        return SceneCEMPlanner(
            self.scorer,
            config,
            seed=seed,
            prior=self.prior,
            stop_below=self.stop_below,
            elite_radius=self.elite_radius,
            min_pixels=self.min_pixels,
        )

    def plan(self, observation: Mapping) -> np.ndarray:
        """The best grasp pose in a clutter scene, (7,) world xyz + quaternion xyzw.

        Args:
            observation: A `VRGraspClutter-v0` observation (with ``segmentation``), or a
                single object's (VRGrasp-v0's, its ``mask``), planned on as one object.

        Raises:
            ObjectNotInView: no object segment of at least `min_pixels` pixels.
            NoGraspFound: the pose's robust score is under `stop_below`.
        """
        if "segmentation" in observation:
            ids = visible_objects(observation, self.min_pixels)
            if not ids:
                raise ObjectNotInView(f"no object segment of {self.min_pixels} pixels or more")
            self._objects = [object_observation(observation, i) for i in ids]
            observation = scene_observation(observation)
        else:  # a single object's observation (VRGrasp-v0's): its mask is the one object
            self._objects = []
        return stop_if_below(self.search(observation).pose, self.last_score, self.stop_below)

    def _proposals(
        self, observation: Mapping, cloud: ObjectCloud, bounds: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """``initial_samples`` proposals shared equally among the visible objects."""
        objects = self._objects or [observation]
        shares = np.full(len(objects), self.config.initial_samples // len(objects))
        shares[: self.config.initial_samples % len(objects)] += 1
        parts = []
        for one, n in zip(objects, shares, strict=True):
            if n:
                drawn = self._proposals_on(
                    observation, ObjectCloud.from_observation(one), bounds, n
                )
                drawn[:, :3] = clip_positions(drawn[:, :3], bounds)
                parts.append(drawn)
        return np.concatenate(parts)

    def _elites(self, samples: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """The best poses within `elite_radius` of the best one (the whole round's if None)."""
        order = np.argsort(-scores, kind="stable")
        if self.elite_radius is not None:
            gap = np.linalg.norm(samples[order, :3] - samples[order[0], :3], axis=1)
            order = order[gap <= self.elite_radius]
        return order[: self.config.elite_count(len(samples))]
