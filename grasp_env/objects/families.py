"""The diverse procedural families: names, counts, splits and ``build_family_geometry``.

This room turns a (family, index) pair into an
:class:`~grasp_env.objects.recipes.ObjectGeometry` deterministically; it never touches
pybullet or the file system. The recipes live in :mod:`grasp_env.objects.family_shapes` and
:mod:`grasp_env.objects.blobs`, the geometry kernel in :mod:`grasp_env.objects.convex`.

Objects are named ``f"{family}_{index:03d}"`` (``"box_007"``, ``"blob_031"``). The size class
of an object follows its index: ``SIZE_CYCLE[index % 5]``, three graspable, one large, one
flat, so every family and every split holds each class. The split: in each family and size
class, ``round(n / 5)`` indices (at least one) drawn with
``default_rng(SeedSequence([FAMILY_SEED, family_id(family), 0]))`` are ``"diverse-test"``,
the rest ``"diverse-train"``; `tests/objects/test_families.py` pins the result.
"""

from __future__ import annotations

import colorsys
import hashlib
import inspect
import sys
import zlib
from functools import cache

import numpy as np

from grasp_env.objects import blobs, convex, family_shapes
from grasp_env.objects.recipes import ObjectGeometry
from grasp_env.objects.shapes import COLLISION_MARGIN

__all__ = [
    "DENSITY_RANGE",
    "DIVERSE_FAMILIES",
    "FAMILY_COUNTS",
    "FAMILY_SEED",
    "FAMILY_VERSION",
    "FRICTION_RANGE",
    "MASS_RANGE",
    "SIZE_CYCLE",
    "build_family_geometry",
    "family_hash",
    "family_id",
    "family_names",
    "family_split",
    "parse_family_name",
]

RECIPES = {**family_shapes.RECIPES, "blob": blobs.blob, "blobunion": blobs.blobunion}
DIVERSE_FAMILIES: tuple[str, ...] = tuple(RECIPES)
FAMILY_COUNTS: dict[str, int] = {
    "box": 50,
    "cylinder": 40,
    "ellipsoid": 30,
    "superquadric": 40,
    "prism": 40,
    "lshape": 30,
    "tshape": 30,
    "ushape": 30,
    "ring": 30,
    "blob": 50,
    "blobunion": 40,
}
SIZE_CYCLE: tuple[str, ...] = ("graspable", "graspable", "graspable", "large", "flat")
FAMILY_SEED = 2026_13
FAMILY_VERSION = "1"
DENSITY_RANGE = (200.0, 2000.0)  # kg/m^3, drawn log-uniform: foam, wood, plastic, ceramic
MASS_RANGE = (0.05, 1.0)  # kg, what the density gives, clipped (the tableware: 0.10-0.68 kg)
FRICTION_RANGE = (0.5, 0.8)  # lateral friction (the tableware: 0.6; pads multiply it)


def family_id(family: str) -> int:
    """A stable integer per family (crc32 of its name) that seeds its objects."""
    return zlib.crc32(family.encode())


def _check_family(family: str) -> None:
    if family not in FAMILY_COUNTS:
        raise ValueError(f"unknown family {family!r}; expected one of {DIVERSE_FAMILIES}")


def family_names(family: str | None = None) -> list[str]:
    """Names of the procedural diverse objects, family by family (``DIVERSE_FAMILIES`` order).

    Args:
        family: None for every family, else one of :data:`DIVERSE_FAMILIES`.

    Returns:
        Names like ``"box_007"``.
    """
    families = DIVERSE_FAMILIES if family is None else (family,)
    for f in families:
        _check_family(f)
    return [f"{f}_{i:03d}" for f in families for i in range(FAMILY_COUNTS[f])]


def parse_family_name(name: str) -> tuple[str, int]:
    """Split a family object name like ``"box_007"`` into ``("box", 7)``.

    Raises:
        ValueError: if ``name`` is not a diverse family object.
    """
    family, _, index = name.rpartition("_")
    if family in FAMILY_COUNTS and index.isdigit() and len(index) == 3:
        if int(index) < FAMILY_COUNTS[family]:
            return family, int(index)
    raise ValueError(f"not a diverse family object name: {name!r} (expected e.g. 'box_007')")


@cache
def _test_indices(family: str) -> frozenset[int]:
    rng = np.random.default_rng(np.random.SeedSequence([FAMILY_SEED, family_id(family), 0]))
    out = set()
    for k in range(len(SIZE_CYCLE)):
        members = np.arange(k, FAMILY_COUNTS[family], len(SIZE_CYCLE))
        n_test = max(1, int(round(len(members) / 5)))
        out.update(int(i) for i in rng.permutation(members)[:n_test])
    return frozenset(out)


def family_split(name: str) -> str:
    """``"diverse-test"`` or ``"diverse-train"`` for a family object (see the module doc).

    Raises:
        ValueError: if ``name`` is not a diverse family object.
    """
    family, index = parse_family_name(name)
    return "diverse-test" if index in _test_indices(family) else "diverse-train"


def family_hash(family: str) -> str:
    """Hex digest over the family recipes' source and :data:`FAMILY_VERSION` (the cache key).

    Args:
        family: one of :data:`DIVERSE_FAMILIES`.

    Returns:
        sha256 hex digest.
    """
    _check_family(family)
    h = hashlib.sha256()
    for module in (convex, family_shapes, blobs, sys.modules[__name__]):
        h.update(inspect.getsource(module).encode())
    h.update(f"{FAMILY_VERSION}:{FAMILY_SEED}:{family}:{COLLISION_MARGIN}".encode())
    return h.hexdigest()


def _color(rng: np.random.Generator) -> tuple[float, float, float, float]:
    rgb = colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0.3, 0.85), rng.uniform(0.45, 0.95))
    return (*(round(float(c), 4) for c in rgb), 1.0)


def _rounded(value):
    if isinstance(value, float):
        return round(float(value), 6)
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return _rounded(value.item())
    return value


def build_family_geometry(family: str, index: int) -> ObjectGeometry:
    """Build one diverse object from its family recipe and index.

    The visual mesh is the union of the recipe's convex pieces, base on z = 0 and bounding box
    centred on the z axis; the hulls are its collision cells eroded by ``COLLISION_MARGIN``.

    Args:
        family: one of :data:`DIVERSE_FAMILIES`.
        index: 0 <= index < ``FAMILY_COUNTS[family]``.

    Returns:
        The object's geometry (``params`` holds the recipe's parameters, the size class, the
        density, the friction and the extents); identical on every call.

    Raises:
        ValueError: for an unknown family or an index out of range.
    """
    _check_family(family)
    if not 0 <= index < FAMILY_COUNTS[family]:
        raise ValueError(f"{family} index must be in [0, {FAMILY_COUNTS[family]}), got {index}")
    rng = np.random.default_rng(np.random.SeedSequence([FAMILY_SEED, family_id(family), index]))
    size = SIZE_CYCLE[index % len(SIZE_CYCLE)]
    color = _color(rng)
    shape = RECIPES[family](rng, size)
    points = np.vstack(shape.pieces)
    lo, hi = points.min(axis=0), points.max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    pieces = [p + shift for p in shape.pieces]
    mesh = convex.union(pieces)
    hulls = tuple(convex.erode(p, COLLISION_MARGIN) for p in pieces)
    density = float(np.exp(rng.uniform(*np.log(DENSITY_RANGE))))
    mass = float(np.clip(density * mesh.volume, *MASS_RANGE))
    params = {k: _rounded(v) for k, v in shape.params.items()}
    params.update(
        size_class=size,
        density=round(density, 3),
        friction=round(float(rng.uniform(*FRICTION_RANGE)), 3),
        extents=_rounded([float(e) for e in mesh.extents]),
    )
    return ObjectGeometry(
        name=f"{family}_{index:03d}",
        category=family,
        mesh=mesh,
        hulls=hulls,
        mass=mass,
        color=color,
        params=params,
    )
