"""Parametric recipes of the diverse families: boxes to blobs, as unions of convex pieces.

This room only draws parameters from a ``numpy.random.Generator`` and returns convex point
sets; it never touches pybullet or the file system. Lengths are metres in the object frame,
z up. A recipe returns its pieces in any placement: :mod:`grasp_env.objects.families` puts
the base on z = 0 and centres the bounding box on the z axis.

Every recipe takes a *size class* (`SIZE_CLASSES`):

- ``"graspable"``: some horizontal width is at most ``GRASPABLE_WIDTH`` (8.5 cm, under the
  default gripper's widest grasp of 9.5 cm) and the object is at least 1 cm tall;
- ``"large"``: wider than ``LARGE_WIDTH`` (10 cm) in every direction (for compounds and
  rings: every bar, tube and wall is), mostly 10-20 cm: past the widest grasp the
  demonstrators aim for (9.5 cm), mostly past the open jaws (11 cm); those just under 11 cm
  mark the edge;
- ``"flat"``: at most ``FLAT_HEIGHT`` (1.5 cm) tall: chips, coins, washers, slabs.

Faces meet at angles no sharper than 60 degrees (a triangular prism's), so that the collision
cells (the pieces eroded by pybullet's margin, `grasp_env.objects.convex.erode`) plus the
margin fall short of the visual surface by at most 1.25 mm, at corners; on faces they match.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from grasp_env.objects.convex import box_points, erode, extrude, vertex_gap
from grasp_env.objects.shapes import COLLISION_MARGIN

__all__ = [
    "FLAT_HEIGHT",
    "GRASPABLE_WIDTH",
    "LARGE_WIDTH",
    "MAX_ATTEMPTS",
    "MAX_EXTENT",
    "MAX_GAP",
    "RECIPES",
    "SIZE_CLASSES",
    "Shape",
]

SIZE_CLASSES: tuple[str, ...] = ("graspable", "large", "flat")
GRASPABLE_WIDTH = 0.085
LARGE_WIDTH = 0.10
FLAT_HEIGHT = 0.015
MAX_EXTENT = 0.26  # largest extent of any object, metres (the critic's grid is 0.32 m)
MAX_GAP = COLLISION_MARGIN + 1.0e-3  # how far a cell + margin may fall short of the surface
MAX_ATTEMPTS = 100  # draws a recipe tries before it gives up
MIN_CHORD = 4.0e-3  # narrowest end of a ring's sector or segment, metres (margins erode 2 mm)
CYLINDER_SIDES = 32
ROUND_SIDES = 24  # points around each ring of an ellipsoid or superquadric


@dataclass(frozen=True)
class Shape:
    """What a recipe returns.

    Attributes:
        pieces: (K_i, 3) point sets whose convex hulls' union is the solid, metres.
        params: the parameters drawn (JSON-serialisable).
    """

    pieces: list[np.ndarray]
    params: dict


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _spow(x: np.ndarray, e: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** e


def _regular(n: int, radius: float, phase: float) -> np.ndarray:
    """(n, 2) vertices of a regular n-gon of circumradius ``radius``."""
    t = phase + 2.0 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(t), np.sin(t)])


def _ngon_width(n: int) -> float:
    """Smallest width of a regular n-gon of circumradius 1."""
    return 2.0 * np.cos(np.pi / n) if n % 2 == 0 else 1.0 + np.cos(np.pi / n)


def _lying(polygon: np.ndarray, length: float) -> np.ndarray:
    """A polygon in the x-z plane (its (u, v) as (x, z)) extruded along y over ``length``."""
    pts = extrude(polygon, -length / 2.0, length / 2.0)
    return pts[:, [0, 2, 1]]


def _superquadric_rings(
    axes: tuple[float, float, float], e1: float, e2: float, eta: tuple[float, float], n: int
) -> list[np.ndarray]:
    """Horizontal rings of a superquadric between latitudes ``eta`` (a pole where |eta| = pi/2)."""
    a, b, c = axes
    omega = np.linspace(0.0, 2.0 * np.pi, ROUND_SIDES, endpoint=False)
    rings = []
    for lat in np.linspace(eta[0], eta[1], n):
        if abs(abs(lat) - np.pi / 2.0) < 1e-9:
            rings.append(np.array([[0.0, 0.0, c * np.sign(lat)]]))
            continue
        ce, se = _spow(np.cos(lat), e1), _spow(np.sin(lat), e1)
        rings.append(
            np.column_stack(
                [
                    a * ce * _spow(np.cos(omega), e2),
                    b * ce * _spow(np.sin(omega), e2),
                    np.full(ROUND_SIDES, c * se),
                ]
            )
        )
    return rings


def _footprint(rng: np.random.Generator, size: str) -> tuple[float, float, float]:
    """(x, y, z) extents of a convex solid for a size class, metres."""
    if size == "large":
        return _u(rng, LARGE_WIDTH, 0.2), _u(rng, LARGE_WIDTH, 0.2), _u(rng, LARGE_WIDTH, 0.2)
    if size == "flat":
        return _u(rng, 0.03, 0.18), _u(rng, 0.03, 0.18), _u(rng, 0.004, 0.012)
    narrow, wide = _u(rng, 0.02, GRASPABLE_WIDTH), _u(rng, 0.02, 0.2)
    x, y = (narrow, wide) if rng.random() < 0.5 else (wide, narrow)
    return x, y, _u(rng, 0.02, min(0.2, 8.0 * min(x, y)))


def box(rng: np.random.Generator, size: str) -> Shape:
    """Box: 2-20 cm per side (large: 10.5-20 cm every side; flat: 4-12 mm tall)."""
    x, y, z = _footprint(rng, size)
    return Shape([box_points((-x / 2, -y / 2, 0.0), (x / 2, y / 2, z))], {"size": [x, y, z]})


def cylinder(rng: np.random.Generator, size: str) -> Shape:
    """Cylinder (a 32-gon prism): upright or lying, 1.5-20 cm across, 4 mm-22 cm long."""
    pose = "upright"
    if size == "large":
        diameter, length = _u(rng, LARGE_WIDTH, 0.2), _u(rng, LARGE_WIDTH, 0.2)
    elif size == "flat":
        diameter, length = _u(rng, 0.03, 0.2), _u(rng, 0.004, 0.012)
    else:
        diameter = _u(rng, 0.015, GRASPABLE_WIDTH)
        pose = "lying" if rng.random() < 0.3 else "upright"
        hi = 0.22 if pose == "lying" else min(0.22, 8.0 * diameter)
        length = _u(rng, max(0.02, diameter / 2), hi)
    n = CYLINDER_SIDES
    if pose == "lying":  # a side face down: vertices at -90 deg +- half a sector
        ring = _regular(n, diameter / 2, -np.pi / 2 + np.pi / n)
        piece = _lying(ring, length)
    else:
        piece = extrude(_regular(n, diameter / 2, 0.0), 0.0, length)
    return Shape([piece], {"pose": pose, "diameter": diameter, "length": length, "sides": n})


def ellipsoid(rng: np.random.Generator, size: str) -> Shape:
    """Ellipsoid with a flat base cut off (flat class: its equatorial band, 4-12 mm tall)."""
    x, y, height = _footprint(rng, size)
    if size == "flat":  # a band around the equator, steep-sided
        c = _u(rng, 0.7, 1.0) * max(x, y) / 2
        half = np.arcsin(min(height / 2 / c, 0.5))
        eta, cut = (-half, half), None
        axes = (x / 2, y / 2, c)
    else:
        cut = _u(rng, 0.06, 0.3)  # cap height cut off, fraction of the full height
        c = height / (2.0 * (1.0 - cut))
        eta = (-np.arcsin(1.0 - 2.0 * cut), np.pi / 2)
        axes = (x / 2, y / 2, c)
    rings = _superquadric_rings(axes, 1.0, 1.0, eta, 12)
    params = {"semi_axes": list(axes), "base_cut": cut, "latitudes": list(eta)}
    return Shape([np.vstack(rings)], params)


def superquadric(rng: np.random.Generator, size: str) -> Shape:
    """Superquadric (convex: exponents < 2) on a flat base; boxy to round to diamond-like.

    A draw whose sharpest vertex (a thin diamond's tip) would leave the collision cell more
    than ``MAX_GAP`` short of the surface is drawn again from the same generator.
    """
    for attempt in range(1, MAX_ATTEMPTS + 1):
        x, y, height = _footprint(rng, size)
        # vertical profile: boxy (0.2) .. elliptic (1); flat ones boxy, else their rim is sharp
        e1 = _u(rng, 0.2, 0.5 if size == "flat" else 1.0)
        e2 = _u(rng, 0.2, 1.0 if size == "large" else 1.6)  # cross-section: square .. diamond
        if size == "flat":
            half = 0.5 * np.pi / 2
            axes = (x / 2, y / 2, height / 2 / np.sin(half) ** e1)
            eta, cut = (-half, half), None
        else:
            cut = _u(rng, 0.03, 0.15)
            axes = (x / 2, y / 2, height / (2.0 * (1.0 - cut)))
            eta = (-np.arcsin((1.0 - 2.0 * cut) ** (1.0 / e1)), np.pi / 2)
        piece = np.vstack(_superquadric_rings(axes, e1, e2, eta, 12))
        if vertex_gap(piece, erode(piece, COLLISION_MARGIN)) <= MAX_GAP:
            params = {"semi_axes": list(axes), "e1": e1, "e2": e2, "base_cut": cut}
            return Shape([piece], {**params, "attempts": attempt})
    raise RuntimeError(f"no acceptable {size} superquadric in {MAX_ATTEMPTS} draws")


def prism(rng: np.random.Generator, size: str) -> Shape:
    """Regular 3- to 8-gon prism, upright (may be stretched) or lying on a side face."""
    n = int(rng.integers(3, 9))
    pose, stretch = "upright", 1.0
    if size == "large":
        width, length = _u(rng, LARGE_WIDTH, 0.16), _u(rng, LARGE_WIDTH, 0.18)
    elif size == "flat":
        width, length = _u(rng, 0.03, 0.15), _u(rng, 0.004, 0.012)
    else:
        width = _u(rng, 0.02, GRASPABLE_WIDTH)
        pose = "lying" if rng.random() < 0.35 else "upright"
        if pose == "upright":  # triangles unstretched: their 60-degree corners are the sharpest
            stretch = _u(rng, 0.6, 1.0) if n > 3 and rng.random() < 0.5 else 1.0
            length = _u(rng, 0.02, min(0.2, 8.0 * width * stretch))
        else:
            length = _u(rng, 0.05, 0.2)
    radius = width / _ngon_width(n)
    if pose == "lying":
        piece = _lying(_regular(n, radius, -np.pi / 2 + np.pi / n), length)
    else:
        polygon = _regular(n, radius, np.pi / 2) * [1.0, stretch]
        piece = extrude(polygon, 0.0, length)
    params = {"pose": pose, "sides": n, "circumradius": radius, "length": length}
    return Shape([piece], {**params, "stretch": stretch})


def _letter_size(rng: np.random.Generator, size: str, width_lo: float) -> dict:
    """Stroke, width, height and depth of a letter (``width_lo``: narrowest width / stroke)."""
    if size == "large":
        stroke = _u(rng, LARGE_WIDTH, 0.12)
        return {
            "stroke": stroke,
            "width": _u(rng, max(0.16, width_lo * stroke + 0.015), MAX_EXTENT),
            "height": _u(rng, 0.16, 0.24),
            "depth": _u(rng, LARGE_WIDTH, 0.14),
            "orientation": str(rng.choice(["flat", "upright"])),
        }
    stroke = _u(rng, 0.012, 0.04)
    flat = size == "flat"
    return {
        "stroke": stroke,
        "width": _u(rng, max(0.05, width_lo * stroke + 0.02), 0.2),
        "height": _u(rng, max(0.05, 2.5 * stroke), 0.2),
        "depth": _u(rng, 0.004, 0.012) if flat else _u(rng, 0.015, 0.06),
        "orientation": "flat" if flat else str(rng.choice(["flat", "upright"])),
    }


def _letter(rects: list[tuple[float, float, float, float]], p: dict) -> list[np.ndarray]:
    """Boxes of a letter from its (u0, v0, u1, v1) rectangles in the letter plane.

    ``"flat"`` letters lie in the x-y plane (depth along z); ``"upright"`` ones stand in the
    x-z plane (depth along y), the letter's v axis pointing up.
    """
    d = p["depth"]
    boxes = []
    for u0, v0, u1, v1 in rects:
        if p["orientation"] == "flat":
            boxes.append(box_points((u0, v0, 0.0), (u1, v1, d)))
        else:
            boxes.append(box_points((u0, -d / 2, v0), (u1, d / 2, v1)))
    return boxes


def lshape(rng: np.random.Generator, size: str) -> Shape:
    """L: a foot and an upright stroke at one end; stands on its foot when upright."""
    p = _letter_size(rng, size, 1.5)
    b, w = p["stroke"], p["width"]
    if p["orientation"] == "upright":  # a foot at least half as long as the L is tall
        p["height"] = min(p["height"], 2.0 * w)
    h = p["height"]
    return Shape(_letter([(0.0, 0.0, w, b), (0.0, 0.0, b, h)], p), p)


def tshape(rng: np.random.Generator, size: str) -> Shape:
    """T: a bar and a centred stem; upright it stands on its bar (an inverted T)."""
    p = _letter_size(rng, size, 2.0)
    b, w, h = p["stroke"], p["width"], p["height"]
    stem = (w / 2 - b / 2, 0.0, w / 2 + b / 2, h)
    bar = (0.0, 0.0, w, b) if p["orientation"] == "upright" else (0.0, h - b, w, h)
    return Shape(_letter([bar, stem], p), p)


def ushape(rng: np.random.Generator, size: str) -> Shape:
    """U: a bar and two posts at its ends; upright as a U on its bar or an arch on its posts."""
    p = _letter_size(rng, size, 2.0)
    b, w, h = p["stroke"], p["width"], p["height"]
    p["style"] = str(rng.choice(["cup", "arch"])) if p["orientation"] == "upright" else "cup"
    bar = (0.0, h - b, w, h) if p["style"] == "arch" else (0.0, 0.0, w, b)
    posts = [(0.0, 0.0, b, h), (w - b, 0.0, w, h)]
    return Shape(_letter([bar, *posts], p), p)


def ring(rng: np.random.Generator, size: str) -> Shape:
    """Ring lying flat: a torus (round tube) or an annulus (washer, tape roll, pipe section)."""
    style = str(rng.choice(["torus", "annulus"]))
    if style == "torus":
        # large: a round tube of 10.7 cm or more has no chord narrower than 9.5 cm in the
        # friction cone (atan 0.5) the antipodal planners use
        tube = {"large": (0.107, 0.115), "flat": (0.004, 0.008)}.get(size, (0.01, 0.04))
        r = _u(rng, *tube) / 2
        hole = _u(rng, 0.01, 0.0125) if size == "large" else _u(rng, 0.01, 0.08)
        major = r + hole
        p = {"style": style, "major_radius": major, "tube_radius": r}
        return Shape(_torus_segments(major, r), p)
    if size == "large":
        outer = _u(rng, 0.115, 0.13)
        wall, height = _u(rng, LARGE_WIDTH, outer - 0.006), _u(rng, LARGE_WIDTH, 0.15)
    else:
        outer = _u(rng, 0.02, 0.1)
        wall = _u(rng, 0.004, min(0.04, outer - 0.008))
        height = _u(rng, 0.004, 0.012) if size == "flat" else _u(rng, 0.01, 0.12)
    p = {"style": style, "outer_radius": outer, "inner_radius": outer - wall, "height": height}
    return Shape(_annulus_sectors(outer, outer - wall, height), p)


def _annulus_sectors(outer: float, inner: float, height: float) -> list[np.ndarray]:
    """Sector cells of an annulus: one inner-polygon edge each, ``k`` outer edges over it.

    The inner polygon is coarser where the hole is small, so no sector is thinner than
    ``MIN_CHORD`` at its inner end; each sector stays convex (its inner side is one chord).
    """
    n_out = int(np.clip(np.ceil(np.pi / np.arccos(1.0 - 0.5e-3 / outer)), 24, 48))
    n_in = int(np.clip(2.0 * np.pi * inner // MIN_CHORD, 6, n_out))
    per = int(np.ceil(n_out / n_in))
    t = np.linspace(0.0, 2.0 * np.pi, n_in * per + 1)
    pieces = []
    for k in range(n_in):
        arc = t[k * per : (k + 1) * per + 1]
        rim = outer * np.column_stack([np.cos(arc), np.sin(arc)])
        ends = inner * np.array(
            [[np.cos(arc[-1]), np.sin(arc[-1])], [np.cos(arc[0]), np.sin(arc[0])]]
        )
        pieces.append(extrude(np.vstack([rim, ends]), 0.0, height))
    return pieces


def _torus_segments(major: float, minor: float) -> list[np.ndarray]:
    """Segment cells of a torus: hulls of consecutive 12-point tube sections.

    Fewer segments where the hole is small, so none is thinner than ``MIN_CHORD`` at the
    inner equator.
    """
    n_sag = np.ceil(np.pi / np.arccos(1.0 - 0.7e-3 / (major + minor)))
    n = int(np.clip(min(n_sag, 2.0 * np.pi * (major - minor) // MIN_CHORD), 8, 40))
    phi = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False) - np.pi / 2 + np.pi / 12  # flat base
    section = np.column_stack([major + minor * np.cos(phi), minor * np.sin(phi)])
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    rings = [
        np.column_stack([section[:, 0] * np.cos(a), section[:, 0] * np.sin(a), section[:, 1]])
        for a in t
    ]
    return [np.vstack([rings[i], rings[i + 1]]) for i in range(n)]


RECIPES: dict[str, Callable[[np.random.Generator, str], Shape]] = {
    "box": box,
    "cylinder": cylinder,
    "ellipsoid": ellipsoid,
    "superquadric": superquadric,
    "prism": prism,
    "lshape": lshape,
    "tshape": tshape,
    "ushape": ushape,
    "ring": ring,
}
"""The analytic families; blobs and their unions (`grasp_env.objects.blobs`) join them there."""
