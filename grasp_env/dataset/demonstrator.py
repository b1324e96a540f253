"""The scripted demonstrator: five styles standing in for the paper's five people in VR.

Pure geometry (numpy, trimesh) on the object's mesh; it never touches the simulator. Candidates
are antipodal grasps from `grasp_env.grasps` (surface samples and normals, the partner point by
ray casting, the friction-cone check, the gripper's width limit
`grasp_env.gripper.GripperConfig.max_grasp_width`, approaches over the upper hemisphere). A
style is a prior over them: a filter on the approach direction and the grasp location, plus a
score; `StyleCandidates.order` draws them without replacement in score order
with Gumbel noise, so the same style still varies from one demonstration to the next.

The styles (object frame: z up, base on z = 0; tilt = angle of the approach from straight down):

- ``top_down``: approach within 35 degrees of vertical; prefers steeper approaches and grasp
  points high on the object (the way most people reach into a bowl or over a bottle).
- ``side``: approach within 30 degrees of horizontal, closing axis level; prefers mid-height
  grasp points (a hand wrapped round a cup's body).
- ``rim``: grasp point in the top fifth of the object's height, any approach from above;
  prefers the very top and narrow pinches (a bowl or plate picked by its rim, a bottle by its
  mouth).
- ``handle_or_neck``: grasp points on a protrusion sticking out of the body's radial profile (a
  mug's or teapot's handle, a spout); without one, the neck (the upper part where the profile
  is narrower than 60 % of the widest); without either (bowls, plates, cups), the narrowest
  sections in the upper third.
- ``oblique``: approach tilted 30-65 degrees; prefers grasp points near the centre of mass in
  plan view.
- ``antipodal``: no person's prior, only the true mesh (the diverse objects' demonstrator,
  beside the five): the candidates where both jaws, closing from the open gripper along the
  closing line, first touch the mesh inside the friction cone (`ANTIPODAL_FRICTION`) and
  no more than `GripperConfig.max_grasp_width` apart (`grasp_env.grasps.jaw_contacts`: a
  mug's handle in the way is what the jaw touches); any approach from above; prefers
  contacts that face the jaws square on.

A filter that keeps fewer than `MIN_FILTERED` candidates falls back to the score over all
candidates. The generator also relaxes a style on a scene where none of its filtered
candidates succeeds (then any candidate, still ranked by the style's score) and remembers, per
unit, candidates that collided in every depth variant, so every style works on every object
(the way a person who cannot reach a bowl from the side grasps it another way) without
simulating the same infeasible grasp scene after scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_env.grasps import GraspSet, antipodal_pairs, grasps_from_pairs, jaw_contacts
from grasp_env.gripper import GripperConfig

__all__ = [
    "ANTIPODAL_FRICTION",
    "MIN_FILTERED",
    "STYLES",
    "CandidateFeatures",
    "NoCandidatesError",
    "StyleCandidates",
    "style_candidates",
]

STYLES: tuple[str, ...] = ("top_down", "side", "rim", "handle_or_neck", "oblique", "antipodal")
ANTIPODAL_FRICTION = 0.5  # the friction cone of the candidates (`antipodal_pairs`' default)
ANTIPODAL_SCORE_SCALE = 20.0  # score per unit of the worse contact's cosine (0.89..1 in the cone)
MIN_FILTERED = 24
GUMBEL_TEMPERATURE = 0.35  # noise scale relative to the scores' unit; higher = more varied


class NoCandidatesError(ValueError):
    """An object with no antipodal grasp the gripper can close on (too wide everywhere)."""


@dataclass(frozen=True)
class CandidateFeatures:
    """What a style looks at, per candidate (object frame).

    Attributes:
        tilt_deg: (N,) angle between the approach and straight down, degrees.
        height: (N,) grasp-centre height over the object's height, 0 (base) to 1 (top).
        radial: (N,) distance of the grasp centre from the z axis, metres.
        protrusion: (N,) how far the centre lies outside the body's radial profile at its
            height, metres (handles and spouts are positive).
        neck: (N,) bool, on a neck (upper part narrower than 60 % of the widest section).
        level: (N,) 1 for a horizontal closing axis, 0 for a vertical one.
        offset: (N,) plan-view distance of the centre from the centre of mass, metres.
        width: (N,) width of the grasped section, metres.
    """

    tilt_deg: np.ndarray
    height: np.ndarray
    radial: np.ndarray
    protrusion: np.ndarray
    neck: np.ndarray
    level: np.ndarray
    offset: np.ndarray
    width: np.ndarray


def candidate_features(grasps: GraspSet, mesh: trimesh.Trimesh, seed: int) -> CandidateFeatures:
    """Compute the style features of object-frame grasps on a mesh.

    Args:
        grasps: Candidates, object frame.
        mesh: The object's visual mesh (object frame, metres, base on z = 0).
        seed: Seed of the surface samples for the radial profile.

    Returns:
        The features.
    """
    approach = grasps.approaches
    closing = grasps.closing_axes
    top = max(float(mesh.bounds[1, 2]), 1e-6)
    centers = grasps.positions
    radial = np.linalg.norm(centers[:, :2], axis=1)
    # Radial profile: the 80th percentile of the surface samples' radii in 16 height bins. A
    # handle covers a narrow range of azimuths (a small share of a bin's points), and inner
    # walls and floors lie inside the outer wall, so this is the body's outer radius.
    points, _ = trimesh.sample.sample_surface(mesh, 4000, seed=seed)
    bins = 16
    index = np.clip((points[:, 2] / top * bins).astype(int), 0, bins - 1)
    r_points = np.linalg.norm(points[:, :2], axis=1)
    profile = np.array(
        [
            np.percentile(r_points[index == b], 80) if np.any(index == b) else 0.0
            for b in range(bins)
        ]
    )
    cand_bin = np.clip((centers[:, 2] / top * bins).astype(int), 0, bins - 1)
    widest = max(float(profile.max()), 1e-6)
    height = centers[:, 2] / top
    com = np.asarray(mesh.center_mass)
    return CandidateFeatures(
        tilt_deg=np.degrees(np.arccos(np.clip(-approach[:, 2], -1.0, 1.0))),
        height=height,
        radial=radial,
        protrusion=radial - profile[cand_bin],
        neck=(height > 0.5) & (profile[cand_bin] < 0.6 * widest),
        level=1.0 - np.abs(closing[:, 2]),
        offset=np.linalg.norm(centers[:, :2] - com[:2], axis=1),
        width=grasps.widths,
    )


def _style_filter_and_score(style: str, f: CandidateFeatures) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool filter and (N,) float score of a style (higher is preferred)."""
    if style == "top_down":
        return f.tilt_deg <= 35.0, -f.tilt_deg / 15.0 + 1.5 * f.height
    if style == "side":
        keep = (f.tilt_deg >= 60.0) & (f.level > 0.8)
        return keep, -4.0 * np.abs(f.height - 0.45) + 2.0 * f.level
    if style == "rim":
        return f.height >= 0.8, 4.0 * f.height - 40.0 * f.width - f.tilt_deg / 60.0
    if style == "handle_or_neck":
        handle = f.protrusion > 0.012
        if np.count_nonzero(handle) >= MIN_FILTERED:
            return handle, 40.0 * f.protrusion - 20.0 * f.width
        if np.count_nonzero(f.neck) >= MIN_FILTERED:
            return f.neck, -40.0 * f.width + f.height
        return f.height >= 0.66, -60.0 * f.width
    if style == "oblique":
        keep = (f.tilt_deg >= 30.0) & (f.tilt_deg <= 65.0)
        return keep, -20.0 * f.offset - np.abs(f.tilt_deg - 47.5) / 20.0
    raise ValueError(f"unknown style {style!r}; expected one of {STYLES}")


def _antipodal_filter_and_score(
    mesh: trimesh.Trimesh, grasps: GraspSet, max_width: float, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """The ``antipodal`` style: (N,) bool jaws-on-the-mesh check and (N,) float score.

    Args:
        mesh: The object's mesh, object frame, metres.
        grasps: Candidates, object frame.
        max_width: Widest section to grasp, metres.
        reach: Distance of each open jaw from the grasp centre, metres.
    """
    contacts = jaw_contacts(mesh, grasps, reach)
    keep = contacts.antipodal(ANTIPODAL_FRICTION, max_width)
    worse = np.fmin(contacts.cos_minus, contacts.cos_plus)
    return keep, ANTIPODAL_SCORE_SCALE * np.nan_to_num(worse, nan=0.0)


@dataclass(frozen=True)
class StyleCandidates:
    """A style's candidates on one object, object frame, with their scores.

    Attributes:
        style: The style name.
        grasps: All antipodal candidates.
        scores: (N,) the style's score per candidate.
        strict: (N,) bool, the candidates that pass the style's filter (all of them on
            fallback).
        fallback: Whether the filter kept fewer than `MIN_FILTERED` and was dropped.
    """

    style: str
    grasps: GraspSet
    scores: np.ndarray
    strict: np.ndarray
    fallback: bool

    def __len__(self) -> int:
        return len(self.grasps)

    def order(
        self,
        rng: np.random.Generator,
        k: int,
        allowed: np.ndarray | None = None,
        strict: bool = True,
    ) -> np.ndarray:
        """Draw up to k candidates without replacement, preferring high scores.

        Gumbel-top-k: the indices of the k largest ``score + T * Gumbel noise`` among the
        allowed candidates. One Gumbel draw per candidate whatever the filters, so the random
        stream does not depend on them.

        Args:
            rng: Randomness.
            k: How many.
            allowed: (N,) bool, candidates that may be drawn (default: all).
            strict: Draw only from the style's filter (else from every candidate, still
                ranked by the style's score: the relaxed style).

        Returns:
            (<= k,) indices into `grasps`, in draw order.
        """
        keys = self.scores + rng.gumbel(size=len(self.scores)) * GUMBEL_TEMPERATURE
        ok = np.ones(len(keys), bool) if allowed is None else np.asarray(allowed, bool).copy()
        if strict:
            ok &= self.strict
        order = np.argsort(-keys, kind="stable")
        return order[ok[order]][:k]


def style_candidates(
    mesh: trimesh.Trimesh,
    style: str,
    rng: np.random.Generator,
    n_samples: int = 1500,
    max_width: float | None = None,
    approaches_per_pair: int = 4,
    gripper: GripperConfig | None = None,
) -> StyleCandidates:
    """Antipodal candidates on a mesh under one style's prior.

    Args:
        mesh: The object's visual mesh, object frame, metres.
        style: One of `STYLES`.
        rng: Randomness (surface samples, approach angles).
        n_samples: Surface samples for the antipodal search.
        max_width: Widest section to grasp, metres. Defaults to the gripper's
            `GripperConfig.max_grasp_width` (0.095 for the default gripper).
        approaches_per_pair: Approach angles drawn around each closing axis.
        gripper: The gripper the demonstrations are for. Defaults to `GripperConfig()`.

    Returns:
        The style's candidates (object frame).

    Raises:
        ValueError: for an unknown style.
        NoCandidatesError: (a ValueError) for an object with no antipodal grasps.
    """
    if style not in STYLES:
        raise ValueError(f"unknown style {style!r}; expected one of {STYLES}")
    if max_width is None:
        max_width = (GripperConfig() if gripper is None else gripper).max_grasp_width
    pairs = antipodal_pairs(mesh, rng, n_samples=n_samples, max_width=max_width)
    grasps = grasps_from_pairs(pairs, rng, approaches_per_pair, max_tilt_deg=90.0)
    if len(grasps) == 0:
        raise NoCandidatesError(
            f"no antipodal grasps found on the mesh (none within max_width {max_width} m)"
        )
    if style == "antipodal":
        reach = (GripperConfig() if gripper is None else gripper).stroke
        keep, score = _antipodal_filter_and_score(mesh, grasps, max_width, reach)
    else:
        features = candidate_features(grasps, mesh, seed=int(rng.integers(0, 2**31 - 1)))
        keep, score = _style_filter_and_score(style, features)
    fallback = int(np.count_nonzero(keep)) < MIN_FILTERED
    if fallback:
        keep = np.ones(len(grasps), dtype=bool)
    return StyleCandidates(style, grasps, np.asarray(score, dtype=np.float64), keep, fallback)
