"""User meshes: loading, validation, normalisation and convex decomposition (CoACD).

This room only reads the user's mesh file and runs CoACD; it never touches
pybullet. Writing the cache entry is :mod:`grasp_env.objects.catalog`'s job.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pathlib

import numpy as np
import trimesh

MESH_SUFFIXES: tuple[str, ...] = (".obj", ".stl", ".glb", ".gltf", ".ply")
MAX_EXTENT = 0.5  # metres; anything larger is almost surely in millimetres
USER_DENSITY = 1000.0  # kg/m^3 when no mass is given
COACD_THRESHOLD = 0.05
COACD_MAX_HULLS = 32

logger = logging.getLogger(__name__)


def source_hash(path: str | os.PathLike, scale: float) -> str:
    """sha256 of a file's bytes and the scale it is used at (the cache key)."""
    h = hashlib.sha256(pathlib.Path(path).read_bytes())
    h.update(repr(float(scale)).encode())
    return h.hexdigest()


def load_user_mesh(path: str | os.PathLike, scale: float = 1.0) -> trimesh.Trimesh:
    """Load, scale, check and place a user mesh in the object frame.

    The result has its base on z = 0 and its xy bounding-box centre on the z axis.

    Args:
        path: a ``.obj/.stl/.glb/.gltf/.ply`` file, in metres (after ``scale``).
        scale: factor applied to the file's coordinates (e.g. 0.001 for mm).

    Returns:
        The placed mesh.

    Raises:
        ValueError: empty, non-finite, or larger than 0.5 m in any extent.
    """
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"scale must be a positive finite number, got {scale!r}")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ValueError(f"could not read a mesh from {path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path} contains no triangles")
    mesh = mesh.copy()
    mesh.apply_scale(scale)
    if not np.all(np.isfinite(mesh.vertices)):
        raise ValueError(f"{path} has non-finite vertex coordinates")
    extents = mesh.extents
    if np.any(extents > MAX_EXTENT):
        raise ValueError(
            f"{path} is {np.round(extents, 3).tolist()} m across (after scale={scale}); "
            f"object meshes must be in metres and at most {MAX_EXTENT} m in every extent "
            "(pass scale=0.001 for a mesh in millimetres)"
        )
    if np.any(extents <= 0):
        raise ValueError(f"{path} is flat (extents {extents.tolist()} m); a solid is expected")
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def decompose(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Convex decomposition of a user mesh with CoACD.

    Args:
        mesh: the placed mesh, metres.

    Returns:
        List of (K_i, 3) hull vertex arrays, metres.
    """
    import coacd  # heavy native module: imported only when a user mesh is registered

    if hasattr(coacd, "set_log_level"):
        coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
        threshold=COACD_THRESHOLD,
        preprocess_mode="on",
        max_convex_hull=COACD_MAX_HULLS,
    )
    return [np.asarray(v, dtype=float) for v, _ in parts if len(v) >= 4]


def mass_properties(
    mesh: trimesh.Trimesh, mass: float | None
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia of a user mesh (its convex hull if not a volume).

    Args:
        mesh: the placed mesh, metres.
        mass: kg, or None for :data:`USER_DENSITY` times the volume.

    Returns:
        mass (kg), com (3,) metres, inertia (3, 3) kg m^2 about the com.

    Raises:
        ValueError: for a non-positive mass.
    """
    solid = mesh if mesh.is_volume else mesh.convex_hull
    if not mesh.is_volume:
        logger.warning("mesh is not watertight; using its convex hull for mass properties")
    volume = float(solid.volume)
    if mass is None:
        mass = USER_DENSITY * volume
    if not np.isfinite(mass) or mass <= 0:
        raise ValueError(f"mass must be a positive number of kg, got {mass!r}")
    inertia = np.asarray(solid.moment_inertia) * (mass / float(solid.mass))
    return float(mass), np.asarray(solid.center_mass, dtype=float), inertia
