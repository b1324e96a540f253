"""Geometry kernel of the diverse object families: convex pieces, erosion, resting poses.

This room only does numpy/scipy/trimesh geometry; it never touches pybullet or the file system.

An object of a diverse family is a union of convex *pieces*, each a (K, 3) point set whose
convex hull is part of the solid. The visual mesh is the exact union of the pieces' hulls; the
collision cells are the same hulls *eroded* by the collision margin, every face plane moved
inwards by the margin, so that pybullet's margin around each hull gives back the visual surface
(faces exactly, edges and corners rounded by at most ``margin * (1 / sin(a / 2) - 1)`` for a
dihedral angle ``a``: 0.41 mm at a right-angled edge, 0.73 mm at a cube's corner).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation

__all__ = [
    "box_points",
    "erode",
    "extrude",
    "hull_mesh",
    "min_width",
    "rest_on_facet",
    "stable_facet",
    "tipping_angle",
    "union",
    "vertex_gap",
]

_PLANE_DECIMALS = 9


def box_points(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> np.ndarray:
    """The 8 corners of an axis-aligned box.

    Args:
        lo: (3,) lower corner, metres.
        hi: (3,) upper corner, metres.

    Returns:
        (8, 3) float64 corners.
    """
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def extrude(polygon: np.ndarray, z0: float, z1: float) -> np.ndarray:
    """Points of a convex polygon extruded along z.

    Args:
        polygon: (N, 2) convex polygon (x, y), metres.
        z0: bottom height, metres.
        z1: top height, metres.

    Returns:
        (2 N, 3) points: the bottom ring, then the top ring.
    """
    polygon = np.asarray(polygon, dtype=float)
    n = len(polygon)
    return np.vstack(
        [np.column_stack([polygon, np.full(n, z0)]), np.column_stack([polygon, np.full(n, z1)])]
    )


def _planes(points: np.ndarray) -> np.ndarray:
    """(F, 4) distinct outward face planes ``n . x + d <= 0`` of the hull of ``points``."""
    eq = ConvexHull(points).equations
    return np.unique(np.round(eq, _PLANE_DECIMALS), axis=0)


def erode(points: np.ndarray, margin: float) -> np.ndarray:
    """Vertices of a convex hull with every face plane moved inwards by ``margin``.

    Args:
        points: (K, 3) points whose hull is the piece, metres.
        margin: inward offset, metres (pybullet's collision margin).

    Returns:
        (M, 3) float64 vertices of the eroded hull, in a deterministic order.

    Raises:
        ValueError: if the piece is too thin to erode (no point lies ``margin`` inside it).
    """
    planes = _planes(np.asarray(points, dtype=float))
    normals, offsets = planes[:, :3], planes[:, 3]
    # Chebyshev centre of the eroded polytope: max r with n . x + d + margin + r <= 0.
    res = linprog(
        c=[0.0, 0.0, 0.0, -1.0],
        A_ub=np.hstack([normals, np.ones((len(planes), 1))]),
        b_ub=-(offsets + margin),
        bounds=[(None, None)] * 3 + [(0.0, None)],
        method="highs",
    )
    if res.status != 0 or res.x[3] <= 1e-6:
        raise ValueError(f"a piece is too thin to erode by {margin} m")
    shifted = np.hstack([normals, (offsets + margin)[:, None]])
    corners = HalfspaceIntersection(shifted, res.x[:3]).intersections
    hull = ConvexHull(corners)
    return corners[np.sort(hull.vertices)]


def hull_mesh(points: np.ndarray) -> trimesh.Trimesh:
    """Watertight mesh of the convex hull of ``points`` (outward normals)."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def union(pieces: list[np.ndarray]) -> trimesh.Trimesh:
    """Watertight visual mesh: the union of the pieces' convex hulls.

    Args:
        pieces: list of (K_i, 3) point sets, metres.

    Returns:
        The union (one hull when there is one piece), without internal zero-volume sheets.
    """
    meshes = [hull_mesh(p) for p in pieces]
    if len(meshes) == 1:
        return meshes[0]
    merged = trimesh.boolean.union(meshes, engine="manifold")
    # Pieces that share a face (sectors, segments, a letter's boxes) can leave zero-volume
    # sheets inside the union; they would stop rays cast through the solid.
    bodies = merged.split(only_watertight=False)
    with np.errstate(divide="ignore", invalid="ignore"):  # a sheet's centroid is 0 / 0
        solid = [b for b in bodies if b.volume > 1e-6 * merged.volume]
    if len(solid) == len(bodies):
        return merged
    return trimesh.util.concatenate(solid)


def _support(normal: np.ndarray, points: np.ndarray, com: np.ndarray) -> tuple[float, float]:
    """(distance of the com's projection inside the support polygon, com height) on a plane.

    The support polygon is the hull of the points lying on the supporting plane with outward
    normal ``normal``; the distance is negative when the projection falls outside it.
    """
    heights = points @ normal
    top = heights.max()
    scale = max(float(np.ptp(points, axis=0).max()), 1e-9)
    on_plane = points[heights > top - 1e-7 * scale]
    height = float(top - com @ normal)
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    flat = on_plane @ np.column_stack([u, v])
    centre = np.array([com @ u, com @ v])
    if len(flat) < 3:
        return -np.inf, height
    try:
        hull2 = ConvexHull(flat)
    except Exception:  # noqa: BLE001 - collinear contact points: a line, not an area
        return -np.inf, height
    # equations: n . x + d <= 0 inside, |n| = 1, so -(n . c + d) is the distance inside.
    inside = -(hull2.equations[:, :2] @ centre + hull2.equations[:, 2])
    return float(inside.min()), height


def tipping_angle(points: np.ndarray, com: np.ndarray, normal=(0.0, 0.0, -1.0)) -> float:
    """How far a body resting on the hull face with outward normal ``normal`` can tip, radians.

    Args:
        points: (K, 3) the body's points, metres.
        com: (3,) centre of mass, metres.
        normal: (3,) outward unit normal of the face it rests on (default: the bottom).

    Returns:
        ``atan(d / h)``; negative when the centre of mass projects outside the face.
    """
    inside, height = _support(np.asarray(normal, float), np.asarray(points, float), com)
    return float(np.arctan2(inside, height)) if np.isfinite(inside) else -np.pi


def stable_facet(points: np.ndarray, com: np.ndarray) -> tuple[np.ndarray, float]:
    """The hull face a rigid body rests on most stably, and how far it can tip before it rolls.

    A body on a plane rests on a face of its convex hull; it is stable there when the centre
    of mass projects inside that face, and the tipping angle ``atan(d / h)`` (``d`` the
    projection's distance to the face's edge, ``h`` the com's height) says by how much.

    Args:
        points: (K, 3) the body's points (e.g. all piece vertices), metres.
        com: (3,) centre of mass, metres.

    Returns:
        (3,) outward unit normal of the chosen face and its tipping angle, radians (<= 0 when
        no face holds the body, which cannot happen for a body with a proper centre of mass).
    """
    points = np.asarray(points, dtype=float)
    best_normal, best_angle = None, -np.inf
    for plane in _planes(points):
        normal = plane[:3] / np.linalg.norm(plane[:3])
        angle = tipping_angle(points, com, normal)
        if angle > best_angle + 1e-12:
            best_normal, best_angle = normal, angle
    return best_normal, best_angle


def rest_on_facet(normal: np.ndarray) -> np.ndarray:
    """(3, 3) rotation that turns the outward face normal ``normal`` to point down (-z)."""
    rot, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [normal])
    return rot.as_matrix()


def min_width(points: np.ndarray, n_directions: int = 2000) -> float:
    """Smallest width of the convex hull of ``points`` (an upper bound, tight to ~0.1 %).

    Tries the hull's face normals (where the minimum of a polytope usually lies) and a fixed
    spiral of ``n_directions`` directions.

    Args:
        points: (K, 3) points, metres.
        n_directions: extra directions on the unit sphere.

    Returns:
        The smallest extent found, metres.
    """
    points = np.asarray(points, dtype=float)
    k = np.arange(n_directions) + 0.5
    polar = np.arccos(1.0 - k / n_directions)  # the upper hemisphere is enough for widths
    azimuth = np.pi * (1.0 + 5.0**0.5) * k
    spiral = np.column_stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)]
    )
    normals = _planes(points)[:, :3]
    directions = np.vstack([normals / np.linalg.norm(normals, axis=1, keepdims=True), spiral])
    extent = points @ directions.T
    return float((extent.max(axis=0) - extent.min(axis=0)).min())


def vertex_gap(piece: np.ndarray, cell: np.ndarray) -> float:
    """Largest distance from a piece's hull vertices to its eroded cell, metres.

    Where the cell plus pybullet's margin falls short of the visual surface, it does so most at
    the piece's vertices; the gap there is ``margin`` on a flat face and grows at sharp corners.

    Args:
        piece: (K, 3) the piece's points, metres.
        cell: (M, 3) the eroded cell's vertices, metres.

    Returns:
        The exact largest vertex-to-cell distance, metres.
    """
    hull = ConvexHull(piece)
    vertices = piece[hull.vertices]
    closest, distance, _ = trimesh.proximity.closest_point(hull_mesh(cell), vertices)
    return float(distance.max())
