"""Baselines that need no learning: random grasps near the object, and an antipodal heuristic.

Both see only the observation (the masked depth, back-projected: `agents.geometry`) and both
are scorers (``score(observation, poses)``, usable by `agents.CEMPlanner`) and planners
(``plan(observation) -> (7,) pose``). Pure numpy and scipy; the gripper's geometry comes from
`grasp_env.gripper.GripperConfig` (data; importing it imports no simulator).

`AntipodalScorer` rates a pose by what lies between its open jaws in the gripper frame (+z
approach, +y closing):

- the extreme points along y inside the closing region (the pads' swept box) are where the
  fingers would touch; their estimated normals should point out along -y and +y (antipodal);
- points in the palm's path (behind the pads, up to `approach_clearance` back along the
  approach) or just outside the full opening (under a finger) mean a collision;
- the open gripper's bounding box, at the pose and pulled back along the approach, must stay
  above the table;
- a level closing axis, the contacts' midpoint near the centre and object points over much of
  the pads' length help;
- probe points on the open fingers and the palm's path that hide behind the visible surface
  (where the unseen object may be) cost.

The product of these terms is in [0, 1]. With one view, the far side of the object is unseen:
the heuristic favours closing axes across the object's silhouette, where both contacts show.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from agents.geometry import CloudCache, ObjectCloud, clears_table
from agents.sampling import ProposalConfig, sample_proposals
from agents.scoring import check_poses
from grasp_env.gripper import GripperConfig
from grasp_env.planning import gripper_corners
from grasp_env.validation import positive_int

__all__ = ["AntipodalPlanner", "AntipodalScorer", "RandomPlanner"]


class RandomPlanner:
    """Random grasps near the object's visible points (`agents.sampling.sample_proposals`).

    As a scorer it rates every pose with an independent uniform draw (a chance-level ranking).

    Args:
        seed: Seeds the planner's generator; successive calls continue its stream.
        proposals: Where poses are drawn; defaults to `ProposalConfig()`.
    """

    def __init__(self, seed: int = 0, proposals: ProposalConfig | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.proposals = ProposalConfig() if proposals is None else proposals
        self._clouds = CloudCache()

    def reseed(self, seed: int) -> None:
        """Restart the planner's generator from a seed (the benchmark does, per episode)."""
        self.rng = np.random.default_rng(seed)

    def plan(self, observation: Mapping) -> np.ndarray:
        """One random pose near the object: (7,) world, xyz metres + quaternion xyzw."""
        cloud = self._clouds.get(observation)
        return sample_proposals(cloud, 1, self.rng, self.proposals)[0]

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """(N,) uniform random scores in [0, 1) for (N, 7) poses (the observation is ignored)."""
        return self.rng.random(len(check_poses(poses)))


class AntipodalScorer:
    """Scores grasp poses by how antipodal the visible points between the jaws are.

    Args:
        gripper: The gripper's geometry; defaults to `GripperConfig()` (0.11 m opening).
        max_points: The object cloud is subsampled (evenly, deterministically) to this many
            points to bound the cost per pose. Defaults to 400.
        contact_band: Points within this of the extreme y on each side count as that side's
            contact, metres. Defaults to 0.006.
        approach_clearance: How far back along the approach the palm's path must be free,
            metres (as `grasp_env.sim.TrialProtocol.approach_clearance`). Defaults to 0.05.
        table_clearance: Height the open gripper's lowest corner keeps above the table,
            metres. Defaults to 0.002.
        min_points: Fewest object points between the pads for a nonzero score. Defaults to 5.
        hidden_weight: The score is multiplied by ``exp(-hidden_weight * k)`` for the ``k`` of
            15 probe points (on the open fingers and along the palm's path) hidden behind the
            visible surface, where the unseen object may be. Defaults to 0.5.
        level_weight: The score is multiplied by ``1 - level_weight * |c_z|`` for the closing
            axis's world z component ``c_z`` (a level squeeze holds against gravity), in [0, 1].
            Defaults to 0.8.
        chunk: Poses scored per vectorized batch. Defaults to 256.
    """

    def __init__(
        self,
        gripper: GripperConfig | None = None,
        max_points: int = 400,
        contact_band: float = 0.006,
        approach_clearance: float = 0.05,
        table_clearance: float = 0.002,
        min_points: int = 5,
        hidden_weight: float = 0.5,
        level_weight: float = 0.8,
        chunk: int = 256,
    ) -> None:
        self.gripper = GripperConfig() if gripper is None else gripper
        if not isinstance(self.gripper, GripperConfig):
            raise TypeError(f"gripper must be a GripperConfig, got {type(gripper).__name__}")
        counts = (("max_points", max_points), ("min_points", min_points), ("chunk", chunk))
        for name, value in counts:
            positive_int(name, value)
        for name, value in (
            ("contact_band", contact_band),
            ("approach_clearance", approach_clearance),
            ("table_clearance", table_clearance),
            ("hidden_weight", hidden_weight),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0 metres, got {value!r}")
        self.max_points = max_points
        self.contact_band = float(contact_band)
        self.approach_clearance = float(approach_clearance)
        self.table_clearance = float(table_clearance)
        self.min_points = min_points
        self.hidden_weight = float(hidden_weight)
        if not 0.0 <= level_weight <= 1.0:
            raise ValueError(f"level_weight must be in [0, 1], got {level_weight!r}")
        self.level_weight = float(level_weight)
        self.chunk = chunk
        self._clouds = CloudCache()
        self._corners = gripper_corners(self.gripper)
        self._probes = self._probe_points()

    def _probe_points(self) -> np.ndarray:
        """(K, 3) points of the open fingers and the palm's path, gripper frame, metres."""
        g = self.gripper
        half_open, half_len = g.max_opening / 2.0, g.finger_length / 2.0
        fingers = [
            (0.0, sign * (half_open + g.finger_thickness / 2.0), z)
            for sign in (-1.0, 1.0)
            for z in (-0.8 * half_len, 0.0, 0.8 * half_len)
        ]
        palm = [
            (0.0, y, g.palm_face_z - g.palm_depth / 2.0 - back)
            for y in (-half_open / 2.0, 0.0, half_open / 2.0)
            for back in (0.0, self.approach_clearance / 2.0, self.approach_clearance)
        ]
        return np.array(fingers + palm)

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """Antipodal quality of grasp poses on one observation.

        Args:
            observation: VRGrasp-v0's observation dict.
            poses: (N, 7) world poses, xyz metres + quaternion xyzw.

        Returns:
            (N,) float64 scores in [0, 1].

        Raises:
            ValueError: For malformed poses or observation, one that shows no object (an empty
                mask, depth all background: `grasp_env.observation.require_object` says
                which) or a projection matrix with singular intrinsics.
        """
        arr = check_poses(poses)
        cloud = self._clouds.get(observation)
        out = np.empty(len(arr))
        for start in range(0, len(arr), self.chunk):
            part = arr[start : start + self.chunk]
            out[start : start + len(part)] = self._score_chunk(part, cloud)
        return out

    def _subsample(self, cloud: ObjectCloud) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        stride = max(1, math.ceil(len(cloud.points) / self.max_points))
        return cloud.points[::stride], cloud.normals[::stride], cloud.has_normal[::stride]

    def _score_chunk(self, poses: np.ndarray, cloud: ObjectCloud) -> np.ndarray:
        g = self.gripper
        points, normals, has_normal = self._subsample(cloud)
        rotations = Rotation.from_quat(poses[:, 3:])
        matrices = rotations.as_matrix()  # columns are the gripper axes in the world
        # Fingers or palm hidden behind the visible surface may be inside the unseen object.
        probes = poses[:, None, :3] + np.einsum("nij,kj->nki", matrices, self._probes)
        hidden = cloud.occluded(probes).sum(axis=1)
        local = np.matmul(points[None] - poses[:, None, :3], matrices)  # (N, M, 3)
        local_n = np.matmul(normals[None], matrices)
        x, y, z = local[..., 0], local[..., 1], local[..., 2]
        half_open, half_len = g.max_opening / 2.0, g.finger_length / 2.0
        half_w = g.finger_width / 2.0
        in_x = np.abs(x) <= half_w
        between = in_x & (np.abs(z) <= half_len) & (np.abs(y) <= half_open)
        under_finger = (
            in_x
            & (np.abs(z) <= half_len)
            & (np.abs(y) > half_open)
            & (np.abs(y) <= half_open + g.finger_thickness + 0.004)
        )
        palm_x = np.abs(x) <= max(half_w, g.palm_width / 2.0)
        palm = (
            palm_x
            & (z < -half_len)
            & (z >= -half_len - g.palm_depth - self.approach_clearance)
            & (np.abs(y) <= half_open + g.finger_thickness)
        )
        count = between.sum(axis=1)
        y_lo = np.where(between, y, np.inf).min(axis=1)
        y_hi = np.where(between, y, -np.inf).max(axis=1)
        valid = between & has_normal[None]
        left = valid & (y <= y_lo[:, None] + self.contact_band)
        right = valid & (y >= y_hi[:, None] - self.contact_band)
        quality = np.ones(len(poses))
        for side, sign in ((left, -1.0), (right, 1.0)):
            mean_n = np.einsum("nm,nmk->nk", side.astype(np.float64), local_n)
            norm = np.linalg.norm(mean_n, axis=1)
            facing = np.where(norm > 1e-9, sign * mean_n[:, 1] / np.maximum(norm, 1e-9), 0.0)
            quality *= np.clip(facing, 0.0, 1.0)
        enough = count >= self.min_points
        y_lo, y_hi = np.where(enough, y_lo, 0.0), np.where(enough, y_hi, 0.0)
        width, middle = y_hi - y_lo, 0.5 * (y_hi + y_lo)
        z_lo = np.where(enough, np.where(between, z, np.inf).min(axis=1), 0.0)
        z_hi = np.where(enough, np.where(between, z, -np.inf).max(axis=1), 0.0)
        coverage = (z_hi - z_lo) / (2.0 * half_len)
        # A level closing axis: gravity then pulls along the pads, not out of them.
        level = 1.0 - self.level_weight * np.abs(matrices[:, 2, 1])
        score = (
            quality
            * level
            * np.exp(-((middle / 0.03) ** 2))
            * (0.5 + 0.5 * np.clip(coverage, 0.0, 1.0))
            * np.exp(-(palm.sum(axis=1) + under_finger.sum(axis=1)) / 3.0)
            * np.exp(-self.hidden_weight * hidden)
        )
        ok = (
            enough
            & (width >= 0.004)
            & clears_table(poses, self._corners, self.table_clearance, self.approach_clearance)
        )
        return np.where(ok, np.clip(score, 0.0, 1.0), 0.0)


class AntipodalPlanner:
    """Sample-and-rank with the antipodal heuristic: the best of many proposals.

    Args:
        seed: Seeds the proposals; successive plans continue the stream.
        samples: Proposals ranked per plan. Defaults to 1000.
        scorer: The heuristic; defaults to `AntipodalScorer()`.
        proposals: Where proposals are drawn; defaults to `ProposalConfig()`.

    Attributes:
        last_score: The heuristic's score of the latest plan's pose (None before the first).
    """

    def __init__(
        self,
        seed: int = 0,
        samples: int = 1000,
        scorer: AntipodalScorer | None = None,
        proposals: ProposalConfig | None = None,
    ) -> None:
        positive_int("samples", samples)
        self.rng = np.random.default_rng(seed)
        self.samples = samples
        self.scorer = AntipodalScorer() if scorer is None else scorer
        self.proposals = ProposalConfig() if proposals is None else proposals
        self.last_score: float | None = None
        self._clouds = CloudCache()

    def reseed(self, seed: int) -> None:
        """Restart the planner's generator from a seed (the benchmark does, per episode)."""
        self.rng = np.random.default_rng(seed)

    def score(self, observation: Mapping, poses: np.ndarray) -> np.ndarray:
        """The heuristic's (N,) scores in [0, 1] of (N, 7) poses (`AntipodalScorer.score`)."""
        return self.scorer.score(observation, poses)

    def plan(self, observation: Mapping) -> np.ndarray:
        """The best-scoring of `samples` proposals: (7,) world, xyz metres + quaternion xyzw."""
        cloud = self._clouds.get(observation)
        poses = sample_proposals(cloud, self.samples, self.rng, self.proposals)
        scores = self.scorer.score(observation, poses)
        best = int(np.argmax(scores))
        self.last_score = float(scores[best])
        return poses[best]
