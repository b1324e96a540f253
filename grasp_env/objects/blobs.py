"""Random convex blobs and unions of 2-3 of them, resting on their most stable face.

This room only draws random points from a ``numpy.random.Generator`` and shapes them with
:mod:`grasp_env.objects.convex`; it never touches pybullet or the file system. Lengths are
metres, z up.

A blob is the convex hull of 12-60 random points on a noisy ellipsoid. It is turned onto the
hull face it rests on most stably (`convex.stable_facet`), yawed onto the principal axes of its
horizontal inertia (the URDF's inertia is diagonal) and scaled to the extents its size class
asks for. Flat ones are slabs: random points at two heights. A draw that would tip at less
than `MIN_TILT_DEG`, whose sharpest corner lets the collision cell fall more than `MAX_GAP`
short of the surface, or whose blobs do not overlap, is drawn again from the same generator.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_env.objects import convex
from grasp_env.objects.family_shapes import (
    GRASPABLE_WIDTH,
    LARGE_WIDTH,
    MAX_ATTEMPTS,
    MAX_EXTENT,
    MAX_GAP,
    Shape,
)
from grasp_env.objects.shapes import COLLISION_MARGIN

__all__ = ["MIN_TILT_DEG", "blob", "blobunion"]

MIN_TILT_DEG = 8.0


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _noisy_ellipsoid(rng: np.random.Generator, n: int, axes, noise: float) -> np.ndarray:
    """(n, 3) random points on an ellipsoid with semi-axes ``axes``, radii jittered by +-noise."""
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = 1.0 + noise * rng.uniform(-1.0, 1.0, n)
    return directions * radii[:, None] * np.asarray(axes)


def _slab(rng: np.random.Generator, x: float, y: float, height: float) -> np.ndarray:
    """Random convex slab: points near an ellipse's rim, and the same inset on top."""
    n = int(rng.integers(8, 30))
    t = rng.uniform(0.0, 2.0 * np.pi, n)
    r = np.sqrt(rng.uniform(0.6, 1.0, n))
    bottom = np.column_stack([x / 2 * r * np.cos(t), y / 2 * r * np.sin(t)])
    inset = _u(rng, 0.0, 0.5) * height  # side faces at least 63 degrees steep
    top = bottom * (1.0 - inset / (min(x, y) / 2))
    return np.vstack(
        [np.column_stack([bottom, np.zeros(n)]), np.column_stack([top, np.full(n, height)])]
    )


def _targets(rng: np.random.Generator, size: str) -> tuple[float, float, float]:
    """(x, y, z) extents a blob is scaled to (large ones are scaled by their width instead)."""
    if size == "flat":
        return _u(rng, 0.03, 0.16), _u(rng, 0.03, 0.16), _u(rng, 0.004, 0.012)
    narrow = _u(rng, 0.025, GRASPABLE_WIDTH)
    wide = _u(rng, narrow, 0.18)
    x, y = (narrow, wide) if rng.random() < 0.5 else (wide, narrow)
    return x, y, _u(rng, 0.02, min(0.15, 3.0 * narrow))


def _rest(pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Pieces turned onto their most stable hull face, yawed onto their principal axes."""
    points = np.vstack(pieces)
    com = convex.union(pieces).center_mass
    normal, _ = convex.stable_facet(points, com)
    rot = convex.rest_on_facet(normal)
    pieces = [(p - com) @ rot.T for p in pieces]
    inertia = convex.union(pieces).moment_inertia
    _, vectors = np.linalg.eigh(inertia[:2, :2])
    yaw = np.arctan2(vectors[1, 0], vectors[0, 0])
    c, s = np.cos(-yaw), np.sin(-yaw)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return [p @ turn.T for p in pieces]


def _scaled(pieces: list[np.ndarray], extents) -> list[np.ndarray]:
    points = np.vstack(pieces)
    factor = np.asarray(extents) / np.ptp(points, axis=0)
    return [p * factor for p in pieces]


def _acceptable(pieces: list[np.ndarray], size: str) -> bool:
    """Stable enough, no corner too sharp, in one piece, within the size class."""
    mesh = convex.union(pieces)
    if mesh.body_count != 1 or not mesh.is_volume:
        return False
    points = np.vstack(pieces)
    lo = points.min(axis=0)
    if convex.tipping_angle(points - lo, mesh.center_mass - lo) < np.radians(MIN_TILT_DEG):
        return False
    if np.ptp(points, axis=0).max() > MAX_EXTENT:
        return False
    if size == "large" and min(convex.min_width(p) for p in pieces) < LARGE_WIDTH + 0.002:
        return False
    return all(convex.vertex_gap(p, convex.erode(p, COLLISION_MARGIN)) <= MAX_GAP for p in pieces)


def _large(pieces: list[np.ndarray], rng: np.random.Generator) -> list[np.ndarray]:
    """Scaled so that the narrowest piece is 10.5-14 cm wide in every direction."""
    width = min(convex.min_width(p) for p in pieces)
    factor = _u(rng, LARGE_WIDTH + 0.005, 0.14) / width
    return [p * factor for p in pieces]


def blob(rng: np.random.Generator, size: str) -> Shape:
    """Blob: the hull of 12-60 random points (flat: a slab 4-12 mm thick), 2.5-25 cm across."""
    for attempt in range(1, MAX_ATTEMPTS + 1):
        if size == "flat":
            x, y, z = _targets(rng, size)
            pieces = [_slab(rng, x, y, z)]
            params = {"points": len(pieces[0]) // 2, "noise": 0.0}
        else:
            n, noise = int(rng.integers(12, 61)), _u(rng, 0.0, 0.25)
            if size == "large":  # rounder, without narrow lobes to pinch
                n, noise = int(rng.integers(30, 61)), _u(rng, 0.0, 0.12)
            axes = (1.0, _u(rng, 0.5, 1.0), _u(rng, 0.4, 1.0))
            pieces = _rest([_noisy_ellipsoid(rng, n, axes, noise)])
            if size == "large":
                pieces = _large(pieces, rng)
            else:
                pieces = _scaled(pieces, _targets(rng, size))
            params = {"points": n, "noise": noise, "axes": list(axes)}
        if _acceptable(pieces, size):
            return Shape(pieces, {**params, "attempts": attempt})
    raise RuntimeError(f"no acceptable {size} blob in {MAX_ATTEMPTS} draws")


def blobunion(rng: np.random.Generator, size: str) -> Shape:
    """Union of 2-3 overlapping blobs (flat: of slabs; large: 2 blobs), on its most stable face.

    Large unions have every blob at least 10.5 cm wide; the waist between them may be narrower.
    """
    for attempt in range(1, MAX_ATTEMPTS + 1):
        count = 2 if size == "large" else int(rng.integers(2, 4))  # large: <= 26 cm
        if size == "flat":
            x, y, z = _targets(rng, size)
            pieces, centre = [], np.zeros(2)
            for _ in range(count):
                sx, sy = x * _u(rng, 0.4, 0.7), y * _u(rng, 0.4, 0.7)
                piece = _slab(rng, sx, sy, z)
                piece[:, :2] += centre
                pieces.append(piece)
                step = _u(rng, 0.0, 2.0 * np.pi)
                centre = centre + 0.3 * np.array([sx * np.cos(step), sy * np.sin(step)])
        else:
            pieces, centre, previous = [], np.zeros(3), 0.0
            for _ in range(count):
                scale = _u(rng, 0.6, 1.0)
                axes = scale * np.array([1.0, _u(rng, 0.6, 1.0), _u(rng, 0.5, 1.0)])
                points = _noisy_ellipsoid(rng, int(rng.integers(10, 41)), axes, _u(rng, 0.0, 0.2))
                points = Rotation.from_quat(rng.normal(size=4)).apply(points)  # uniform
                if pieces:
                    direction = rng.normal(size=3) * [1.0, 1.0, 0.4]
                    direction /= np.linalg.norm(direction)
                    spread = (0.35, 0.5) if size == "large" else (0.45, 0.7)
                    centre = centre + direction * (previous + scale) * _u(rng, *spread)
                pieces.append(points + centre)
                previous = scale
            pieces = _rest(pieces)
            pieces = (
                _large(pieces, rng) if size == "large" else _scaled(pieces, _targets(rng, size))
            )
        if _acceptable(pieces, size):
            return Shape(pieces, {"blobs": count, "attempts": attempt})
    raise RuntimeError(f"no acceptable {size} blob union in {MAX_ATTEMPTS} draws")
