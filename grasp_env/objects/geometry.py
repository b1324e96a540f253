"""Geometry kernel of the object recipes: profiles of revolution, tubes, convex cells.

This room only does numpy/scipy/trimesh geometry; it never touches pybullet.

Every part is built twice from the same parameters: once as a watertight visual
mesh and once as a list of convex collision cells *eroded* by the collision
margin that pybullet adds around every convex hull (so hull + margin matches the
visual surface). Profiles live in the (r, z) half-plane and are revolved about z.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.interpolate import BSpline

_EPS_AXIS = 1e-9


def bspline(ctrl: np.ndarray, n: int = 160, degree: int = 3) -> np.ndarray:
    """Evaluate a clamped uniform B-spline.

    The curve starts at the first and ends at the last control point, tangent to
    the first and last legs of the control polygon; collinear runs of
    ``degree + 1`` control points give exactly straight pieces.

    Args:
        ctrl: (N, D) control points (e.g. r, z, thickness in metres).
        n: number of samples.
        degree: spline degree.

    Returns:
        (n, D) float64 samples, evenly spaced in the spline parameter.
    """
    ctrl = np.asarray(ctrl, dtype=float)
    k = min(degree, len(ctrl) - 1)
    inner = np.linspace(0.0, 1.0, len(ctrl) - k + 1)
    knots = np.concatenate([np.zeros(k), inner, np.ones(k)])
    return BSpline(knots, ctrl, k)(np.linspace(0.0, 1.0, n))


def bezier(ctrl: np.ndarray, n: int) -> np.ndarray:
    """Evaluate a Bezier curve (any degree, any dimension).

    Args:
        ctrl: (K, D) control points.
        n: number of samples.

    Returns:
        (n, D) float64 points from ``ctrl[0]`` to ``ctrl[-1]``.
    """
    pts = np.asarray(ctrl, dtype=float)
    t = np.linspace(0.0, 1.0, n)[:, None, None]
    layer = np.broadcast_to(pts, (n, *pts.shape))
    while layer.shape[1] > 1:
        layer = (1.0 - t) * layer[:, :-1] + t * layer[:, 1:]
    return layer[:, 0]


def curve_normals(curve: np.ndarray) -> np.ndarray:
    """Unit left-hand normals of a 2D polyline at its vertices.

    For a wall centreline running from the axis outwards and up, the left
    normal (-dz, dr) points into the vessel's cavity; we return the right normal
    (dz, -dr), which points to the outside.

    Args:
        curve: (N, 2) points (r, z).

    Returns:
        (N, 2) unit normals.
    """
    tangent = np.gradient(curve, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)


def trim_end(curve: np.ndarray, length: float, dims: int = 2) -> np.ndarray:
    """Shorten a polyline by ``length`` metres of arc length at its end.

    Args:
        curve: (N, D) points; the first ``dims`` columns are spatial, the rest
            are attributes (thickness, radii) interpolated along.
        length: arc length to remove, metres.
        dims: number of spatial columns.

    Returns:
        (M, D) points, M <= N, ending at the new end point.
    """
    seg = np.linalg.norm(np.diff(curve[:, :dims], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    target = s[-1] - length
    keep = s < target
    end = np.array([np.interp(target, s, curve[:, j]) for j in range(curve.shape[1])])
    return np.vstack([curve[keep], end])


def simplify(curves: list[np.ndarray], tol: float) -> np.ndarray:
    """Douglas-Peucker on several polylines that share their vertex indices.

    Args:
        curves: list of (N, 2) polylines of equal length.
        tol: largest allowed distance of a dropped vertex from its chord, metres.

    Returns:
        (M,) sorted int indices of the kept vertices (first and last always kept).
    """
    n = len(curves[0])
    keep = {0, n - 1}
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        worst, worst_k = 0.0, -1
        for c in curves:
            a, b = c[i], c[j]
            d = b - a
            length = np.hypot(*d)
            rel = c[i + 1 : j] - a
            if length < 1e-12:
                dist = np.hypot(rel[:, 0], rel[:, 1])
            else:
                dist = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]) / length
            k = int(np.argmax(dist))
            if dist[k] > worst:
                worst, worst_k = float(dist[k]), i + 1 + k
        if worst > tol:
            keep.add(worst_k)
            stack += [(i, worst_k), (worst_k, j)]
    return np.array(sorted(keep))


def centred(curve: np.ndarray, keep: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Kept vertices of a simplified polyline, shifted to centre the chord error.

    A chord lies on one side of the curve it replaces; moving each kept vertex
    along its normal by half the mean signed deviation of its two chords turns a
    one-sided error ``0 .. tol`` into ``-tol/2 .. tol/2``. Straight runs do not move.

    Args:
        curve: (N, 2) dense polyline.
        keep: (M,) kept indices from :func:`simplify`.
        normals: (N, 2) unit normals (the side the error is measured on).

    Returns:
        (M, 2) shifted vertices.
    """
    shift = np.zeros(len(keep) - 1)
    for k, (a, b) in enumerate(zip(keep[:-1], keep[1:], strict=True)):
        d = curve[b] - curve[a]
        w = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-12)
        if w @ normals[a : b + 1].sum(axis=0) < 0:
            w = -w
        dev = (curve[a : b + 1] - curve[a]) @ w
        shift[k] = 0.5 * (max(dev.max(), 0.0) + min(dev.min(), 0.0))
    per_vertex = np.concatenate([[shift[0]], 0.5 * (shift[:-1] + shift[1:]), [shift[-1]]])
    out = curve[keep] + normals[keep] * per_vertex[:, None]
    out[curve[keep, 0] < _EPS_AXIS, 0] = 0.0
    return out


def chord_scale(n: int) -> float:
    """Radius factor that centres the error of an n-gon inscribed in a circle."""
    return 2.0 / (1.0 + np.cos(np.pi / n))


def revolve(polygon: np.ndarray, n_theta: int) -> trimesh.Trimesh:
    """Revolve a closed (r, z) polygon about the z axis into a watertight mesh.

    Vertices with r == 0 become single apex vertices, so profiles that touch the
    axis along one edge give closed solids.

    Args:
        polygon: (N, 2) simple closed polygon (r >= 0, metres), not repeated at the end.
        n_theta: number of angular segments.

    Returns:
        Watertight mesh with outward normals.
    """
    theta = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    cos, sin = np.cos(theta), np.sin(theta)
    verts, index = [], []
    for r, z in polygon:
        start = sum(len(v) for v in verts)
        if r < _EPS_AXIS:
            verts.append(np.array([[0.0, 0.0, z]]))
            index.append(np.full(n_theta, start))
        else:
            verts.append(np.stack([r * cos, r * sin, np.full(n_theta, z)], axis=1))
            index.append(start + np.arange(n_theta))
    faces = []
    nxt = np.roll(np.arange(n_theta), -1)
    for i in range(len(polygon)):
        a, b = index[i], index[(i + 1) % len(polygon)]
        a_apex, b_apex = a[0] == a[-1], b[0] == b[-1]
        if a_apex and b_apex:
            continue
        if not a_apex:
            faces.append(np.stack([a, a[nxt], b], axis=1))
        if not b_apex:
            faces.append(np.stack([a[nxt], b[nxt], b], axis=1))
    mesh = trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def ring(r: float, z: float, n: int) -> np.ndarray:
    """Points of a horizontal circle (a single point on the axis).

    Args:
        r: radius, metres.
        z: height, metres.
        n: number of points.

    Returns:
        (n, 3) points, or (1, 3) when r == 0.
    """
    if r < _EPS_AXIS:
        return np.array([[0.0, 0.0, z]])
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([r * np.cos(t), r * np.sin(t), np.full(n, z)], axis=1)


def n_sectors(radius: float, sagitta: float, lo: int = 16, hi: int = 32) -> int:
    """Angular sectors so that a chord at ``radius`` sags at most ``sagitta``.

    Args:
        radius: metres.
        sagitta: allowed chord sagitta r (1 - cos(dtheta / 2)), metres.
        lo: fewest sectors.
        hi: most sectors.

    Returns:
        Sector count in [lo, hi].
    """
    if radius <= sagitta:
        return lo
    half = np.arccos(1.0 - sagitta / radius)
    return int(np.clip(np.ceil(np.pi / half), lo, hi))


def _convex_quad(q: np.ndarray) -> bool:
    """Whether a 2D quad (4, 2) is convex (consistent turning sign)."""
    d = np.roll(q, -1, axis=0) - q
    cross = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    return bool(np.all(cross >= -1e-12) or np.all(cross <= 1e-12))


def wall_offsets(line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outer and inner surfaces of a wall given by its centreline and thickness.

    Args:
        line: (N, 3) centreline samples (r, z, thickness), metres.

    Returns:
        outer, inner: (N, 2) each, (r, z); points on the axis stay on it.
    """
    normal = curve_normals(line[:, :2])
    half = line[:, 2:3] / 2.0
    outer, inner = line[:, :2] + normal * half, line[:, :2] - normal * half
    on_axis = line[:, 0] < _EPS_AXIS
    outer[on_axis, 0] = inner[on_axis, 0] = 0.0
    return outer, inner


def wall_mesh(line: np.ndarray, tol: float, n_theta: int) -> trimesh.Trimesh:
    """Visual mesh of a wall of revolution (a vessel's shell, a lid).

    Args:
        line: (N, 3) dense centreline (r, z, thickness), starting on the axis
            (r == 0) with a horizontal tangent, metres.
        tol: profile simplification tolerance, metres.
        n_theta: angular segments.

    Returns:
        Watertight mesh.
    """
    outer, inner = wall_offsets(line)
    keep = simplify([outer, inner], tol)
    return revolve(np.vstack([outer[keep], inner[keep][::-1]]), n_theta)


def wall_cells(line: np.ndarray, margin: float, tol: float, sagitta: float) -> list[np.ndarray]:
    """Convex cells of a wall of revolution, eroded by ``margin``.

    The eroded wall has thickness ``t - 2 margin`` and its free end (the rim) is
    pulled back by ``margin``. Consecutive stations give a quad in (r, z); the
    first quad touches the axis and becomes one 360-degree cell (the floor), the
    others are revolved over angular sectors (8 points each).

    Args:
        line: (N, 3) dense centreline (r, z, thickness) as for :func:`wall_mesh`.
        margin: collision margin, metres.
        tol: profile simplification tolerance, metres.
        sagitta: allowed angular chord sagitta, metres.

    Returns:
        List of (K, 3) point sets, one per convex cell.
    """
    eroded = trim_end(line, margin)
    eroded[:, 2] -= 2.0 * margin
    outer, inner = wall_offsets(eroded)
    keep = list(simplify([outer, inner], tol))
    i = 0
    while i < len(keep) - 1:  # refine non-convex quads where dense points allow
        a, b = keep[i], keep[i + 1]
        quad = np.array([outer[a], outer[b], inner[b], inner[a]])
        if not _convex_quad(quad) and b - a > 1:
            keep.insert(i + 1, (a + b) // 2)
            continue
        i += 1
    normal = curve_normals(eroded[:, :2])
    keep = np.array(keep)
    outer_k, inner_k = centred(outer, keep, normal), centred(inner, keep, -normal)
    cells = []
    for k in range(len(keep) - 1):
        quad = np.array([outer_k[k], outer_k[k + 1], inner_k[k + 1], inner_k[k]])
        n = n_sectors(float(quad[:, 0].max()), sagitta)
        quad[:, 0] *= chord_scale(n)
        if quad[:, 0].min() < _EPS_AXIS:
            cells.append(np.vstack([ring(r, z, n) for r, z in quad]))
            continue
        theta = np.linspace(0.0, 2.0 * np.pi, n + 1)
        for t0, t1 in zip(theta[:-1], theta[1:], strict=True):
            pts = [(r * np.cos(t), r * np.sin(t), z) for t in (t0, t1) for r, z in quad]
            cells.append(np.array(pts))
    return cells


def solid_mesh(side: np.ndarray, tol: float, n_theta: int) -> trimesh.Trimesh:
    """Visual mesh of a solid of revolution with flat bottom and top.

    Args:
        side: (N, 2) dense side curve (r, z) with z increasing, metres; the
            bottom face is the disk at ``side[0]``, the top face at ``side[-1]``.
        tol: profile simplification tolerance, metres.
        n_theta: angular segments.

    Returns:
        Watertight mesh.
    """
    keep = simplify([side], tol)
    pts = side[keep]
    poly = [(0.0, pts[0, 1]), *map(tuple, pts), (0.0, pts[-1, 1])]
    poly = [p for i, p in enumerate(poly) if i == 0 or np.hypot(*np.subtract(p, poly[i - 1])) > 0]
    return revolve(np.array(poly), n_theta)


def solid_cells(side: np.ndarray, margin: float, tol: float, sagitta: float) -> list[np.ndarray]:
    """Convex 360-degree frustum cells of a solid of revolution, eroded by ``margin``.

    Args:
        side: (N, 2) dense side curve (r, z), z strictly increasing, metres.
        margin: collision margin, metres.
        tol: profile simplification tolerance, metres.
        sagitta: allowed angular chord sagitta, metres.

    Returns:
        List of (K, 3) point sets.
    """
    inward = side - curve_normals(side) * margin
    inward[:, 0] = np.maximum(inward[:, 0], 0.0)
    z_lo, z_hi = side[0, 1] + margin, side[-1, 1] - margin
    inward = inward[np.argsort(inward[:, 1], kind="stable")]
    inward = inward[np.concatenate([[True], np.diff(inward[:, 1]) > 1e-12])]
    z = np.clip(inward[:, 1], z_lo, z_hi)
    grid = np.unique(np.concatenate([[z_lo, z_hi], z]))
    r = np.interp(grid, inward[:, 1], inward[:, 0])
    eroded = np.stack([r, grid], axis=1)
    keep = simplify([eroded], tol)
    pts = centred(eroded, keep, curve_normals(eroded)) if len(eroded) > 2 else eroded[keep]
    pts[[0, -1], 1] = z_lo, z_hi
    cells = []
    for (r0, z0), (r1, z1) in zip(pts[:-1], pts[1:], strict=True):
        n = n_sectors(max(r0, r1), sagitta)
        k = chord_scale(n)
        cells.append(np.vstack([ring(r0 * k, z0, n), ring(r1 * k, z1, n)]))
    return cells


def _tube_frames(line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """In-plane and out-of-plane unit vectors along a planar (x-z plane) curve."""
    tangent = np.gradient(line, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    across = np.broadcast_to(np.array([0.0, 1.0, 0.0]), tangent.shape)
    inplane = np.cross(tangent, across)
    return inplane / np.linalg.norm(inplane, axis=1, keepdims=True), across


def tube_rings(line: np.ndarray, radii: np.ndarray, n_side: int) -> np.ndarray:
    """Cross-section rings of an elliptical tube along a curve in the x-z plane.

    Args:
        line: (N, 3) centreline points with y == 0, metres.
        radii: (N, 2) semi-axes (in-plane, across), metres.
        n_side: points per ring.

    Returns:
        (N, n_side, 3) ring points.
    """
    u, v = _tube_frames(line)
    phi = np.linspace(0.0, 2.0 * np.pi, n_side, endpoint=False)
    c, s = np.cos(phi)[None, :, None], np.sin(phi)[None, :, None]
    return (
        line[:, None, :]
        + c * radii[:, None, 0:1] * u[:, None, :]
        + s * radii[:, None, 1:2] * v[:, None, :]
    )


def tube_mesh(line: np.ndarray, radii: np.ndarray, n_side: int = 12) -> trimesh.Trimesh:
    """Watertight mesh of a capped elliptical tube.

    Args:
        line: (N, 3) centreline in the x-z plane, metres.
        radii: (N, 2) semi-axes, metres.
        n_side: points per ring.

    Returns:
        Watertight mesh with outward normals.
    """
    rings = tube_rings(line, radii, n_side)
    n = len(line)
    verts = np.vstack([rings.reshape(-1, 3), line[0], line[-1]])
    idx = np.arange(n * n_side).reshape(n, n_side)
    nxt = np.roll(idx, -1, axis=1)
    a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
    faces = [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    c0, c1 = n * n_side, n * n_side + 1
    faces.append(np.stack([np.full(n_side, c0), nxt[0], idx[0]], 1))
    faces.append(np.stack([np.full(n_side, c1), idx[-1], nxt[-1]], 1))
    mesh = trimesh.Trimesh(verts, np.vstack(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def tube_cells(
    line: np.ndarray, radii: np.ndarray, margin: float, tol: float, n_side: int = 10
) -> list[np.ndarray]:
    """Convex cells of a tube: hulls of consecutive eroded rings.

    Args:
        line: (N, 3) dense centreline, metres; its last point is a free end
            (trimmed by ``margin``), its first is buried in a wall.
        radii: (N, 2) semi-axes, metres.
        margin: collision margin, metres.
        tol: chord tolerance of the tube's in-plane outline, metres (sets the
            cell count: more cells where the tube bends).
        n_side: points per ring.

    Returns:
        List of (2 n_side, 3) point sets.
    """
    full = trim_end(np.hstack([line, radii]), margin, dims=3)
    scale = chord_scale(n_side)
    rings = tube_rings(full[:, :3], (full[:, 3:] - margin) * scale, n_side)  # dense frames
    u, _ = _tube_frames(full[:, :3])
    sides = [(full[:, :3] + sign * u * full[:, 3:4])[:, [0, 2]] for sign in (1.0, -1.0)]
    pick = simplify(sides, tol)
    return [np.vstack([rings[a], rings[b]]) for a, b in zip(pick[:-1], pick[1:], strict=True)]


def rotate_z(points: np.ndarray, angle: float) -> np.ndarray:
    """Rotate (N, 3) points about the z axis by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return points @ rot.T
