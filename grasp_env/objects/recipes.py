"""The 101 procedural objects: names, counts, and ``build_geometry`` (pure, no I/O).

This room turns a (category, index) pair into an :class:`ObjectGeometry`
deterministically; it never touches pybullet or the file system. The recipes
themselves live in :mod:`grasp_env.objects.shapes`, the geometry kernel in
:mod:`grasp_env.objects.geometry`.
"""

from __future__ import annotations

import colorsys
import hashlib
import inspect
import sys
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from grasp_env.objects import geometry, shapes
from grasp_env.objects.shapes import COLLISION_MARGIN, Parts

__all__ = [
    "CATEGORIES",
    "COLLISION_MARGIN",
    "GENERATOR_VERSION",
    "OBJECT_COUNTS",
    "ObjectGeometry",
    "build_geometry",
    "builtin_names",
    "parse_name",
    "recipe_hash",
]

CATEGORIES: tuple[str, ...] = ("bottle", "bowl", "cup", "plate", "mug", "sugarbowl", "teapot")
OBJECT_COUNTS: dict[str, int] = {
    "bottle": 15,
    "bowl": 15,
    "cup": 15,
    "plate": 14,
    "mug": 14,
    "sugarbowl": 14,
    "teapot": 14,
}
GENERATOR_VERSION = "1"
RECIPE_SEED = 101_2018
CERAMIC_DENSITY = 2000.0  # kg/m^3, hollow vessels
# Most convex cells per object. Big round bodies need more patches for the same
# accuracy (a 17 cm teapot body alone needs ~230 at +-0.5 mm).
MAX_CELLS: dict[str, int] = {"sugarbowl": 200, "teapot": 300}
DEFAULT_MAX_CELLS = 150
# Collision cells: profile chord tolerance and angular chord sagitta, metres. Both
# errors are centred (+-half), so the hull + margin surface is within about
# +-0.5 mm of the visual one; objects over MAX_CELLS get both coarsened together.
COLLISION_TOL = 0.8e-3
SAGITTA = 1.0e-3

# (saturation range, value range) of the colours per category.
_PALETTE = {
    "bottle": ((0.35, 0.9), (0.35, 0.85)),
    "plate": ((0.0, 0.35), (0.75, 0.98)),
}


@dataclass(frozen=True)
class ObjectGeometry:
    """One object's geometry, in metres, in the object frame (z up, base on z = 0).

    Attributes:
        name: ``f"{category}_{index:02d}"``.
        category: one of :data:`CATEGORIES`.
        mesh: watertight visual and inertial mesh.
        hulls: convex collision cells, each (K_i, 3) float64 hull vertices,
            eroded by :data:`COLLISION_MARGIN` (pybullet adds it back).
        mass: kg.
        color: RGBA in [0, 1].
        params: the recipe parameters actually used (JSON-serialisable).
    """

    name: str
    category: str
    mesh: trimesh.Trimesh
    hulls: tuple[np.ndarray, ...]
    mass: float
    color: tuple[float, float, float, float]
    params: dict


def builtin_names() -> list[str]:
    """All 101 built-in object names, category by category."""
    return [f"{c}_{i:02d}" for c in CATEGORIES for i in range(OBJECT_COUNTS[c])]


def parse_name(name: str) -> tuple[str, int]:
    """Split a built-in name like ``"mug_03"`` into ``("mug", 3)``.

    Raises:
        ValueError: if ``name`` is not a built-in object name.
    """
    category, _, index = name.rpartition("_")
    if category in OBJECT_COUNTS and index.isdigit() and len(index) == 2:
        if int(index) < OBJECT_COUNTS[category]:
            return category, int(index)
    raise ValueError(f"not a built-in object name: {name!r} (expected e.g. 'mug_03')")


def recipe_hash(category: str) -> str:
    """Hex digest over the recipe source code and :data:`GENERATOR_VERSION`.

    Caches compare it to decide whether an object must be rebuilt.

    Args:
        category: one of :data:`CATEGORIES`.

    Returns:
        sha256 hex digest.
    """
    _check_category(category)
    h = hashlib.sha256()
    for module in (geometry, shapes, sys.modules[__name__]):
        h.update(inspect.getsource(module).encode())
    h.update(f"{GENERATOR_VERSION}:{RECIPE_SEED}:{category}".encode())
    return h.hexdigest()


def _check_category(category: str) -> None:
    if category not in OBJECT_COUNTS:
        raise ValueError(f"unknown category {category!r}; expected one of {CATEGORIES}")


def _color(category: str, rng: np.random.Generator) -> tuple[float, float, float, float]:
    sat, val = _PALETTE.get(category, ((0.2, 0.75), (0.55, 0.95)))
    rgb = colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(*sat), rng.uniform(*val))
    return (*(round(float(c), 4) for c in rgb), 1.0)


def _assemble(category: str, index: int, coarsen: float) -> tuple[Parts, dict, tuple]:
    seed = np.random.SeedSequence([RECIPE_SEED, CATEGORIES.index(category), index])
    rng = np.random.default_rng(seed)
    color = _color(category, rng)
    parts = Parts(collision_tol=COLLISION_TOL * coarsen, sagitta=SAGITTA * coarsen)
    params = shapes.RECIPES[category](rng, parts)
    return parts, params, color


def build_geometry(category: str, index: int) -> ObjectGeometry:
    """Build one built-in object from its category recipe and index.

    Args:
        category: one of :data:`CATEGORIES`.
        index: 0 <= index < ``OBJECT_COUNTS[category]``.

    Returns:
        The object's geometry; identical on every call.

    Raises:
        ValueError: for an unknown category or an index out of range.
    """
    _check_category(category)
    if not 0 <= index < OBJECT_COUNTS[category]:
        raise ValueError(f"{category} index must be in [0, {OBJECT_COUNTS[category]}), got {index}")
    coarsen = 1.0
    parts, params, color = _assemble(category, index, coarsen)
    budget = MAX_CELLS.get(category, DEFAULT_MAX_CELLS)
    while len(parts.cells) > budget:  # coarser cells until the budget holds
        coarsen *= 1.15
        parts, params, color = _assemble(category, index, coarsen)
    mesh = trimesh.boolean.union(parts.meshes, engine="manifold")
    shift = float(mesh.bounds[0, 2])  # ~0 by construction; make z-min exactly 0
    mesh.apply_translation([0.0, 0.0, -shift])
    hulls = []
    for cell in parts.cells:
        pts = np.asarray(cell, dtype=float)
        pts = pts[np.sort(ConvexHull(pts).vertices)]  # drop interior points
        hulls.append(pts - [0.0, 0.0, shift])
    if category == "bottle":  # solid body, effective density gives the drawn mass
        mass = params["mass"]
    else:
        mass = CERAMIC_DENSITY * float(mesh.volume)
    params = {k: (round(v, 6) if isinstance(v, float) else v) for k, v in params.items()}
    params["collision_tol"] = round(COLLISION_TOL * coarsen, 6)
    params["collision_sagitta"] = round(SAGITTA * coarsen, 6)
    return ObjectGeometry(
        name=f"{category}_{index:02d}",
        category=category,
        mesh=mesh,
        hulls=tuple(hulls),
        mass=float(mass),
        color=color,
        params=params,
    )
