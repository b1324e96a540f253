"""Objects from pybullet_data (Kuka's random_urdfs, the duck, teddy and mug) as cache entries.

This room reads pybullet_data's URDF and OBJ files (the ``pybullet_data`` package holds only
data and never imports pybullet) and returns the geometry that
:mod:`grasp_env.objects.catalog` writes to the cache; nothing of pybullet_data is copied into
the repository.

The object keeps its own collision model: one convex hull per ``o``/``g`` group of its
collision OBJ, as pybullet builds it, not eroded (pybullet adds the same margin around it as
when it loads the file). Its mass, lateral friction and ``inertia_scaling`` are the file's.
What changes is the frame and the inertia:

- the frame is turned and moved so that the object rests on the table like every VRGrasp
  object (base on z = 0, bounding box centred on the z axis): the file's own orientation when
  its hulls already rest stably in it (the mug), else the hull face it rests on most stably
  (`convex.stable_facet`; random_urdfs are drawn in arbitrary poses), then yawed onto the
  principal axes of its horizontal inertia;
- the inertia is computed from the union of the hulls at uniform density (the files say
  ``ixx=1 iyy=1 izz=0``, which pybullet's ``loadURDF`` ignores and replaces by the box inertia
  of the bounding box), times the file's ``inertia_scaling``; the centre of mass is the
  union's centroid.

The visual mesh is the union of the hulls when the URDF draws its collision file (random_urdfs,
the teddy), else the URDF's visual mesh (the duck, the mug), in the same frame.

A one-link URDF loaded by path (`grasp_env.objects.register_object`; the benchmark's "custom"
objects are pybullet_data files) keeps its frame and its files, but not an inertia like those
(`sensible_inertia`): one that no body of its mass and size can have is replaced by the hulls'
at uniform density, as above.
"""

from __future__ import annotations

import hashlib
import inspect
import pathlib
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_env.objects import convex
from grasp_env.objects.diverse import EVAL_ONLY_SOURCES, diverse_category, kuka_number

__all__ = [
    "EXTERNAL_VERSION",
    "ExternalGeometry",
    "collision_report",
    "external_geometry",
    "hull_inertia",
    "plausible_inertia",
    "sensible_inertia",
    "source_hash",
    "source_urdf",
]

EXTERNAL_VERSION = "1"
MIN_TILT_DEG = 15.0  # the file's own pose is kept when the object can tip this far in it
INERTIA_FACTOR = 10.0
"""A file's inertia is kept when its trace is within this factor of the uniform solid's."""


@dataclass(frozen=True)
class ExternalGeometry:
    """A pybullet_data object in the VRGrasp object frame (z up, base on z = 0).

    Attributes:
        name: e.g. ``"kuka_001"``.
        category: ``"kuka"`` or ``"pybullet-extra"``.
        mesh: the visual mesh, metres.
        hulls: the collision hulls, each (K_i, 3) float64, metres (not eroded).
        mass: kg (the file's).
        com: (3,) centre of mass, metres.
        inertia: (3, 3) about the centre of mass, kg m^2.
        color: RGBA in [0, 1] (the file's material, else grey).
        friction: lateral friction (the file's).
        params: where it came from and what was done to it (JSON-serialisable).
    """

    name: str
    category: str
    mesh: trimesh.Trimesh
    hulls: tuple[np.ndarray, ...]
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    color: tuple[float, float, float, float]
    friction: float
    params: dict


def _data_root() -> pathlib.Path:
    import pybullet_data  # data only: it does not import pybullet

    return pathlib.Path(pybullet_data.getDataPath())


def source_urdf(name: str) -> pathlib.Path:
    """The pybullet_data URDF of a Kuka or evaluation-only object.

    Raises:
        ValueError: for another name.
        FileNotFoundError: if this pybullet wheel's pybullet_data lacks the file.
    """
    if name in EVAL_ONLY_SOURCES:
        relative = EVAL_ONLY_SOURCES[name]
    else:
        number = kuka_number(name)
        relative = f"random_urdfs/{number:03d}/{number:03d}.urdf"
    path = _data_root() / relative
    if not path.is_file():
        raise FileNotFoundError(f"{relative} is missing from this pybullet wheel's pybullet_data")
    return path


@dataclass(frozen=True)
class _Urdf:
    visual: pathlib.Path
    collision: pathlib.Path
    scale: np.ndarray
    mass: float
    friction: float
    inertia_scaling: float
    color: tuple[float, float, float, float]
    inertial_origin: list[float]


def _floats(text: str | None, default: list[float]) -> list[float]:
    return [float(v) for v in text.split()] if text else list(default)


def _read_urdf(path: pathlib.Path) -> _Urdf:
    root = ET.parse(path).getroot()
    links = root.findall("link")
    if len(links) != 1 or root.findall("joint"):
        raise ValueError(f"{path}: expected a single link without joints")
    link = links[0]
    meshes = {}
    for kind in ("visual", "collision"):
        element = link.find(kind)
        mesh = None if element is None else element.find("geometry/mesh")
        if mesh is None:
            raise ValueError(f"{path}: no <{kind}><geometry><mesh>")
        origin = element.find("origin")
        if origin is not None and any(
            abs(v) > 1e-12
            for v in _floats(origin.get("xyz"), [0] * 3) + _floats(origin.get("rpy"), [0] * 3)
        ):
            raise ValueError(f"{path}: an offset or rotated <{kind}> origin is not supported")
        scale = np.broadcast_to(np.array(_floats(mesh.get("scale"), [1.0])), 3)
        meshes[kind] = (path.parent / mesh.get("filename"), scale)
    if not np.allclose(meshes["visual"][1], meshes["collision"][1]):
        raise ValueError(f"{path}: visual and collision meshes at different scales")
    inertial = link.find("inertial")
    origin = None if inertial is None else inertial.find("origin")

    def contact(tag: str, default: float) -> float:
        element = link.find(f"contact/{tag}")
        return float(element.get("value")) if element is not None else default

    color = link.find("visual/material/color")
    rgba = _floats(color.get("rgba"), [0.7] * 3 + [1.0]) if color is not None else [0.7] * 3 + [1]
    mass = link.find("inertial/mass")
    return _Urdf(
        visual=meshes["visual"][0],
        collision=meshes["collision"][0],
        scale=np.array(meshes["visual"][1], dtype=float),
        mass=float(mass.get("value")) if mass is not None else 1.0,
        friction=contact("lateral_friction", 0.5),
        inertia_scaling=contact("inertia_scaling", 1.0),
        color=(*(round(float(c), 4) for c in rgba[:4]),),
        inertial_origin=_floats(origin.get("xyz") if origin is not None else None, [0.0] * 3),
    )


def _obj_groups(path: pathlib.Path) -> list[np.ndarray]:
    """Vertices used by each ``o``/``g`` group of an OBJ (the hulls pybullet makes of it)."""
    vertices, groups, current = [], [], []
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("v "):
            vertices.append([float(v) for v in line.split()[1:4]])
        elif line.startswith(("o ", "g ")):
            if current:
                groups.append(current)
            current = []
        elif line.startswith("f "):
            for token in line.split()[1:]:
                index = int(token.split("/")[0])
                current.append(index - 1 if index > 0 else len(vertices) + index)
    if current:
        groups.append(current)
    table = np.asarray(vertices, dtype=float)
    return [table[np.unique(g)] for g in groups if len(np.unique(g)) >= 4]


def source_hash(name: str) -> str:
    """sha256 over this module's source and the object's URDF and mesh files (the cache key)."""
    path = source_urdf(name)
    urdf = _read_urdf(path)
    h = hashlib.sha256(inspect.getsource(sys.modules[__name__]).encode())
    h.update(inspect.getsource(convex).encode())
    h.update(f"{EXTERNAL_VERSION}:{name}".encode())
    for file in dict.fromkeys((path, urdf.visual, urdf.collision)):
        h.update(file.read_bytes())
    return h.hexdigest()


def _rest_rotation(hulls: list[np.ndarray], com: np.ndarray) -> np.ndarray:
    """(3, 3) rotation that sets the object on its resting face, yawed onto its axes."""
    points = np.vstack(hulls)
    if convex.tipping_angle(points, com) >= np.radians(MIN_TILT_DEG):
        rot = np.eye(3)
    else:
        normal, _ = convex.stable_facet(points, com)
        rot = convex.rest_on_facet(normal)
    inertia = convex.union([h @ rot.T for h in hulls]).moment_inertia
    _, vectors = np.linalg.eigh(inertia[:2, :2])
    yaw = -np.arctan2(vectors[1, 0], vectors[0, 0])
    turn = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0, 0, 1]])
    return turn @ rot


def external_geometry(name: str) -> ExternalGeometry:
    """Read a Kuka or evaluation-only object from pybullet_data and set it on the table.

    Args:
        name: ``"kuka_000"`` .. ``"kuka_999"`` or one of `EVAL_ONLY_OBJECTS`.

    Returns:
        Its geometry in the VRGrasp object frame.

    Raises:
        ValueError: an unknown name or a URDF this reader does not support.
        FileNotFoundError: the file is missing from pybullet_data.
    """
    path = source_urdf(name)
    urdf = _read_urdf(path)
    hulls = [g * urdf.scale for g in _obj_groups(urdf.collision)]
    if not hulls:
        raise ValueError(f"{urdf.collision} has no faces")
    solid = convex.union(hulls)
    rot = _rest_rotation(hulls, solid.center_mass)
    hulls = [h @ rot.T for h in hulls]
    points = np.vstack(hulls)
    lo, hi = points.min(axis=0), points.max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    hulls = [h + shift for h in hulls]
    solid = convex.union(hulls)
    if urdf.visual.resolve() == urdf.collision.resolve():
        mesh = solid.copy()
    else:
        mesh = trimesh.load(str(urdf.visual), force="mesh")
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices) * urdf.scale, mesh.faces, process=True)
        mesh.apply_transform(np.block([[rot, shift[:, None]], [np.zeros((1, 3)), 1.0]]))
    inertia = solid.moment_inertia * (urdf.mass / solid.mass) * urdf.inertia_scaling
    params = {
        "source": str(path.relative_to(_data_root())),
        "rotation": [round(float(v), 9) for v in rot.ravel()],
        "translation": [round(float(v), 9) for v in shift],
        "file_mass": urdf.mass,
        "file_inertial_origin": urdf.inertial_origin,
        "inertia_scaling": urdf.inertia_scaling,
        "friction": urdf.friction,
        "n_hulls": len(hulls),
        "extents": [round(float(e), 6) for e in solid.extents],
    }
    return ExternalGeometry(
        name=name,
        category=diverse_category(name),
        mesh=mesh,
        hulls=tuple(hulls),
        mass=urdf.mass,
        com=np.asarray(solid.center_mass, dtype=float),
        inertia=np.asarray(inertia, dtype=float),
        color=urdf.color,
        friction=urdf.friction,
        params=params,
    )


def _file_inertia(path: pathlib.Path) -> np.ndarray:
    """(3,) the diagonal ``<inertia>`` of a one-link URDF (NaN where missing; products dropped)."""
    element = ET.parse(path).getroot().find("link/inertial/inertia")
    if element is None:
        return np.full(3, np.nan)
    return np.array([float(element.get(k, "nan")) for k in ("ixx", "iyy", "izz")])


def hull_inertia(path: str | pathlib.Path) -> np.ndarray:
    """Inertia of a one-link URDF's collision hulls at uniform density and the file's mass.

    The hulls are those pybullet makes of the collision OBJ (one per ``o``/``g`` group), at the
    file's scale and in its frame; the inertia is about their centroid, along the link axes
    (products of inertia dropped, as for every VRGrasp object), times the file's
    ``inertia_scaling`` (as pybullet applies it).

    Args:
        path: The URDF.

    Returns:
        (3,) float64 ixx, iyy, izz, kg m^2.

    Raises:
        ValueError: for a URDF this reader does not support or a collision mesh without faces.
    """
    urdf = _read_urdf(pathlib.Path(path))
    hulls = [g * urdf.scale for g in _obj_groups(urdf.collision)]
    if not hulls:
        raise ValueError(f"{urdf.collision} has no faces")
    solid = convex.union(hulls)
    inertia = solid.moment_inertia * (urdf.mass / solid.mass) * urdf.inertia_scaling
    return np.diag(inertia).astype(float)


def plausible_inertia(diagonal, reference) -> bool:
    """Whether principal moments could belong to a body of this mass and size.

    They must be positive and finite, obey the triangle rule (each at most the sum of the other
    two), and sum to within `INERTIA_FACTOR` of a reference's (the same mass spread uniformly
    over the same hulls, `hull_inertia`): a hollow or weighted body stays well inside that.

    Args:
        diagonal: (3,) the moments to judge, kg m^2.
        reference: (3,) the uniform solid's, kg m^2.
    """
    d = np.asarray(diagonal, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
        return False
    if np.any(d > (d.sum() - d) * (1 + 1e-6)):
        return False
    ratio = d.sum() / float(np.sum(reference))
    return 1.0 / INERTIA_FACTOR <= ratio <= INERTIA_FACTOR


def sensible_inertia(path: str | pathlib.Path) -> tuple[np.ndarray, str]:
    """The inertia to simulate a one-link URDF with: its own if plausible, else its hulls'.

    pybullet_data's object files say ``ixx=1 iyy=1 izz=0`` (random_urdfs) or 1, 1, 1 (the duck,
    the teddy, the mug) kg m^2: thousands of times what a 0.1-1 kg object of 5-12 cm can have
    (about 1e-4), and a zero moment is an infinite one to Bullet, so such a body hardly turns.
    `loadURDF` ignores file inertias by default; a body built from the file
    (`grasp_env.sim.bodies`) would not.

    Args:
        path: The URDF.

    Returns:
        (3,) ixx, iyy, izz in kg m^2, and where they came from: ``"file"`` or ``"hulls"``
        (`hull_inertia`).

    Raises:
        ValueError: for a URDF `hull_inertia` cannot read.
    """
    path = pathlib.Path(path)
    reference = hull_inertia(path)
    own = _file_inertia(path)
    if plausible_inertia(own, reference):
        return own, "file"
    return reference, "hulls"


def collision_report(path: str | pathlib.Path, samples: int = 2000) -> dict:
    """How far a one-link URDF's collision hulls stray from its visual mesh.

    The camera renders the visual mesh; the simulator collides with the hulls (one per
    ``o``/``g`` group of the collision OBJ). Where they differ, a planner sees one object and
    grasps another: pybullet_data's ``objects/mug.urdf`` collides as a solid cylinder whose
    top closes the cup, so every rim pinch (one finger inside the cup) ends in ``collision``
    (docs/own_objects.md). Distances are measured from points sampled on each hull's surface
    to the nearest point of the visual surface; a hull that closes an opening or bridges a gap
    shows a large ``max_mm``.

    Args:
        path: The URDF (visual and collision meshes, no offset origins).
        samples: Surface points sampled per hull (seeded: the report is deterministic).

    Returns:
        ``{"hulls": [{"volume_cm3", "median_mm", "p95_mm", "max_mm"}, ...], "hull_volume_cm3"
        (their union's), "visual_volume_cm3" (the visual mesh's if it is a closed volume, else
        None), "max_mm"}``.

    Raises:
        ValueError: for a URDF this reader does not support.
    """
    urdf = _read_urdf(pathlib.Path(path))
    visual = trimesh.load(str(urdf.visual), force="mesh")
    visual = trimesh.Trimesh(np.asarray(visual.vertices) * urdf.scale, visual.faces)
    hulls = [g * urdf.scale for g in _obj_groups(urdf.collision)]
    if not hulls:
        raise ValueError(f"{urdf.collision} has no faces")
    rows = []
    for i, points in enumerate(hulls):
        hull = convex.hull_mesh(points)
        surface, _ = trimesh.sample.sample_surface(hull, samples, seed=i)
        _, distance, _ = trimesh.proximity.closest_point(visual, surface)
        median, p95, top = np.percentile(distance, [50, 95, 100]) * 1000.0
        rows.append(
            {
                "volume_cm3": round(float(hull.volume) * 1e6, 2),
                "median_mm": round(float(median), 2),
                "p95_mm": round(float(p95), 2),
                "max_mm": round(float(top), 2),
            }
        )
    return {
        "hulls": rows,
        "hull_volume_cm3": round(float(convex.union(hulls).volume) * 1e6, 2),
        "visual_volume_cm3": round(float(visual.volume) * 1e6, 2) if visual.is_volume else None,
        "max_mm": max(r["max_mm"] for r in rows),
    }
