"""The object registry and its on-disk asset cache (OBJ meshes, URDF, meta.json).

This room reads and writes ``<cache>/objects/<name>/`` and never imports pybullet.
An entry holds ``visual.obj``, ``collision.obj`` (one ``o hull_<i>`` group per
convex cell: pybullet loads it as a compound of convex hulls), ``object.urdf``
and ``meta.json``. Entries are written to a temporary folder and moved into
place, so a crash never leaves half an entry; a stale entry (other recipe hash,
unreadable meta, a file whose sha256 differs, other versions of `MESH_LIBRARIES`) is rebuilt
with a warning.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import logging
import multiprocessing
import os
import pathlib
import re
import shutil
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import platformdirs
import trimesh
from tqdm import tqdm

from grasp_env.files import write_text_atomic
from grasp_env.objects import custom, diverse, external, families
from grasp_env.objects.recipes import (
    CATEGORIES,
    GENERATOR_VERSION,
    build_geometry,
    builtin_names,
    parse_name,
    recipe_hash,
)
from grasp_env.objects.split import split_of
from grasp_env.validation import positive_int

logger = logging.getLogger(__name__)

SPLITS: tuple[str, ...] = diverse.OBJECT_SPLITS
FILES: tuple[str, ...] = ("visual.obj", "collision.obj", "object.urdf")
MESH_LIBRARIES: tuple[str, ...] = ("trimesh", "manifold3d", "coacd")
"""The libraries that shape an entry's bytes: an entry built under other versions of them is
rebuilt (manifold3d 4.0.0, for one, triangulates the tableware's unions differently)."""


def mesh_library_versions() -> dict[str, str]:
    """{library: installed version} of `MESH_LIBRARIES` ("missing" where one is not installed)."""
    return dict(_mesh_library_versions())


@functools.cache
def _mesh_library_versions() -> tuple[tuple[str, str], ...]:
    from importlib import metadata

    versions = {}
    for name in MESH_LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "missing"
    return tuple(versions.items())


_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")  # the whole name (re.fullmatch)
MAX_NAME_LENGTH = 100
"""Longest registered object name, in characters. A name becomes cache file names
(``objects/<name>/``, ``urdf/<name>-<digest>.urdf``) and file systems allow 255 bytes."""
COLLISION_WARN_MM = 5.0
"""A registered URDF whose collision hulls stray more than this many millimetres from its visual
surface (`grasp_env.objects.external.collision_report`'s ``max_mm``) is warned about once, when
it is first registered in a process (`CollisionMismatchWarning`). A few millimetres is what a
convex decomposition of a smooth surface costs; pybullet_data's mug strays 30.7 mm (its body
hull closes the cup) and its duck 12.4 mm."""
_REGISTRY: dict[str, ObjectAsset] = {}
_COLLISION_CHECKED: set[tuple[pathlib.Path, str]] = set()  # (URDF, its sha256) reported on
_URDF_MESH_SCALE: dict[str, np.ndarray] = {}
_URDF_SOURCE: dict[str, pathlib.Path] = {}  # a registered URDF's own file, when a copy is loaded


@dataclass(frozen=True)
class ObjectAsset:
    """A built object on disk, ready for pybullet.

    Attributes:
        name: object name, e.g. ``"mug_03"``.
        category: one of ``CATEGORIES`` or ``DIVERSE_CATEGORIES``, ``"pybullet-extra"``, or
            the category given at registration.
        split: ``"train"``, ``"test"``, ``"diverse-train"``, ``"diverse-test"``,
            ``"eval-only"`` or ``"custom"`` (registered objects).
        urdf_path: the URDF to load.
        visual_mesh_path: the visual mesh, object frame, metres.
        mass: kg.
        com: centre of mass in the object frame, metres.
        height: z extent of the visual mesh (its base is on z = 0), metres.
        radius: largest xy distance of the visual mesh from the z axis, metres.
    """

    name: str
    category: str
    split: str
    urdf_path: pathlib.Path
    visual_mesh_path: pathlib.Path
    mass: float
    com: tuple[float, float, float]
    height: float
    radius: float


class UnknownObjectError(KeyError, ValueError):
    """An object name that is neither built in nor registered."""

    def __str__(self) -> str:
        return str(self.args[0])


def cache_dir() -> pathlib.Path:
    """The asset cache root: ``$VRGRASP_CACHE_DIR`` or the user cache folder."""
    env = os.environ.get("VRGRASP_CACHE_DIR")
    return pathlib.Path(env) if env else pathlib.Path(platformdirs.user_cache_dir("vrgrasp"))


def _entry_dir(name: str) -> pathlib.Path:
    return cache_dir() / "objects" / name


def list_objects(split: str | None = None, category: str | None = None) -> list[str]:
    """Names of the known objects.

    Args:
        split: None (the 101 tableware objects and the registered ones), ``"train"`` or
            ``"test"`` (the tableware's 80/21 split), ``"diverse-train"`` or
            ``"diverse-test"`` (the procedural families and Kuka's random_urdfs) or
            ``"eval-only"`` (pybullet_data's duck, teddy and mug); see `SPLITS`.
        category: None (all), a tableware category (``CATEGORIES``), a diverse one
            (``DIVERSE_CATEGORIES`` or ``"pybullet-extra"``: with split None, all of that
            category's objects), or one used by a registered object, e.g. ``"custom"``.

    Returns:
        Sorted-by-category list of names.

    Raises:
        ValueError: for an unknown split or category.
    """
    if split is not None and split not in SPLITS:
        raise ValueError(f"split must be None or one of {SPLITS}, got {split!r}")
    extra = sorted({a.category for a in _REGISTRY.values()} | {"custom"} - set(CATEGORIES))
    diverse_categories = (*diverse.DIVERSE_CATEGORIES, diverse.EVAL_ONLY_CATEGORY)
    if category is not None and category not in CATEGORIES + tuple(extra) + diverse_categories:
        allowed = CATEGORIES + tuple(extra) + diverse_categories
        raise ValueError(f"category must be None or one of {allowed}, got {category!r}")
    if split in diverse.DIVERSE_SPLITS or (split is None and category in diverse_categories):
        if category is not None and category not in diverse_categories:
            return []
        return diverse.diverse_names(split, category)
    names = [n for n in builtin_names() if split is None or split_of(n) == split]
    names = [n for n in names if category is None or parse_name(n)[0] == category]
    if split is None:
        names += [n for n, a in _REGISTRY.items() if category in (None, a.category)]
    return names


def _sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _obj_text(groups: list[tuple[str | None, np.ndarray, np.ndarray]]) -> str:
    """OBJ text of (group name, (V, 3) vertices, (F, 3) faces) blocks."""
    lines, offset = [], 1
    for group, verts, faces in groups:
        if group:
            lines.append(f"o {group}")
        lines += [f"v {x:.10g} {y:.10g} {z:.10g}" for x, y, z in verts]
        lines += [f"f {a} {b} {c}" for a, b, c in np.asarray(faces) + offset]
        offset += len(verts)
    return "\n".join(lines) + "\n"


def _urdf_text(
    name: str, mass: float, com: np.ndarray, inertia: np.ndarray, rgba, friction: float = 0.6
) -> str:
    # Diagonal inertia in the object frame: pybullet would otherwise rotate the base
    # frame onto the principal axes (an upright mug then reported a 41-degree tilt).
    # Our objects are near-axisymmetric, so the dropped off-diagonals are small.
    ixx, iyy, izz = (float(v) for v in np.diag(inertia))
    color = " ".join(f"{c:.4f}" for c in rgba)
    xyz = " ".join(f"{c:.7f}" for c in com)
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <contact>
      <lateral_friction value="{friction:g}"/>
      <spinning_friction value="0.001"/>
      <rolling_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="{xyz}" rpy="0 0 0"/>
      <mass value="{mass:.6f}"/>
      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="{name}_color"><color rgba="{color}"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
"""


def _write_entry(
    name: str,
    mesh: trimesh.Trimesh,
    hulls,
    mass: float,
    com,
    inertia,
    meta: dict,
    friction: float = 0.6,
) -> ObjectAsset:
    """Write one cache entry atomically and return its asset (``friction``: lateral)."""
    hull_groups = []
    for i, pts in enumerate(hulls):
        hull = trimesh.convex.convex_hull(np.asarray(pts, dtype=float))
        hull_groups.append((f"hull_{i}", hull.vertices, hull.faces))
    radius = float(np.linalg.norm(mesh.vertices[:, :2], axis=1).max())
    root = cache_dir() / "objects"
    root.mkdir(parents=True, exist_ok=True)
    # An entry is a folder of four files that must appear together, and a folder cannot go
    # through grasp_env.files.atomic_path (os.replace cannot swap a non-empty directory for
    # another): the files are written into a temporary sibling folder, which is renamed into
    # place, moving an old entry aside first.
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".tmp-{name}-", dir=root))
    try:
        (tmp / "visual.obj").write_text(_obj_text([(None, mesh.vertices, mesh.faces)]))
        (tmp / "collision.obj").write_text(_obj_text(hull_groups))
        urdf = _urdf_text(name, mass, com, inertia, meta["color"], friction)
        (tmp / "object.urdf").write_text(urdf)
        meta = {
            **meta,
            "name": name,
            "mass": float(mass),
            "com": [float(c) for c in com],
            "inertia_diag": [float(v) for v in np.diag(inertia)],
            "height": float(mesh.bounds[1, 2]),
            "radius": radius,
            "n_hulls": len(hulls),
            "generator_version": GENERATOR_VERSION,
            "mesh_libraries": mesh_library_versions(),
            "sha256": {f: _sha256(tmp / f) for f in FILES},
        }
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True))
        dest = root / name
        if dest.exists():  # a directory cannot be replaced in one step: move it aside first
            trash = pathlib.Path(tempfile.mkdtemp(prefix=f".old-{name}-", dir=root))
            try:
                os.replace(dest, trash / name)
            except FileNotFoundError:  # another process rebuilding it moved it aside first
                pass
            shutil.rmtree(trash, ignore_errors=True)
        try:
            os.replace(tmp, dest)
        except OSError:
            # Another process put its entry in place first (dataset workers rebuild the same
            # stale entries at once): built from the same recipe, it is this one; keep it.
            if not (dest / "meta.json").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return _asset_from_meta(dest, meta)


def _asset_from_meta(folder: pathlib.Path, meta: dict) -> ObjectAsset:
    return ObjectAsset(
        name=meta["name"],
        category=meta["category"],
        split=meta["split"],
        urdf_path=folder / "object.urdf",
        visual_mesh_path=folder / "visual.obj",
        mass=float(meta["mass"]),
        com=tuple(float(c) for c in meta["com"]),
        height=float(meta["height"]),
        radius=float(meta["radius"]),
    )


def _read_valid(folder: pathlib.Path, key: str, value: str) -> tuple[dict | None, str]:
    """meta.json of a valid entry whose ``meta[key] == value``, else (None, reason)."""
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except FileNotFoundError:
        return None, "no cache entry"
    except (OSError, ValueError) as exc:
        return None, f"unreadable meta.json ({exc})"
    if not isinstance(meta, dict) or meta.get(key) != value:
        return None, f"{key} changed"
    installed = mesh_library_versions()
    if meta.get("mesh_libraries") != installed:
        return None, f"built with {meta.get('mesh_libraries')}, not the installed {installed}"
    for f in FILES:
        path = folder / f
        if not path.is_file() or _sha256(path) != meta.get("sha256", {}).get(f):
            return None, f"{f} is missing or its sha256 differs"
    return meta, ""


def build_object(name: str, force: bool = False) -> ObjectAsset:
    """Build (or reuse) the cache entry of a built-in or diverse object.

    Args:
        name: a tableware (``"mug_03"``), family (``"box_007"``), Kuka (``"kuka_001"``) or
            evaluation-only (``"pybullet_duck"``) object name.
        force: rebuild even if a valid entry exists.

    Returns:
        The asset.

    Raises:
        ValueError: if ``name`` is none of these.
    """
    if diverse.is_diverse(name):
        return _build_diverse(name, force)
    category, index = parse_name(name)
    folder = _entry_dir(name)
    digest = recipe_hash(category)
    cached = None if force else _cached_asset(name, folder, digest)
    if cached is not None:
        return cached
    geo = build_geometry(category, index)
    mesh = geo.mesh
    inertia = _scaled_inertia(mesh, geo.mass)
    meta = {
        "category": category,
        "split": split_of(name),
        "recipe_hash": digest,
        "params": geo.params,
        "color": list(geo.color),
    }
    return _write_entry(name, mesh, geo.hulls, geo.mass, mesh.center_mass, inertia, meta)


def _cached_asset(name: str, folder: pathlib.Path, digest: str) -> ObjectAsset | None:
    """The cached entry if its recipe hash is ``digest``; None (and why, logged) otherwise."""
    meta, reason = _read_valid(folder, "recipe_hash", digest)
    if meta is not None:
        return _asset_from_meta(folder, meta)
    if folder.exists():
        logger.warning("rebuilding object %s: %s", name, reason)
    return None


def _scaled_inertia(mesh, mass: float) -> np.ndarray:
    """(3, 3) the mesh's inertia tensor at uniform density, scaled to ``mass`` kg."""
    return np.asarray(mesh.moment_inertia) * (mass / float(mesh.mass))


def _build_diverse(name: str, force: bool) -> ObjectAsset:
    """A family object (from its recipe) or a pybullet_data object (from its files)."""
    folder = _entry_dir(name)
    split = diverse.diverse_split(name)
    is_family = split != "eval-only" and not name.startswith(diverse.KUKA_CATEGORY + "_")
    if is_family:
        family, index = families.parse_family_name(name)
        digest = families.family_hash(family)
    else:
        digest = external.source_hash(name)
    cached = None if force else _cached_asset(name, folder, digest)
    if cached is not None:
        return cached
    meta = {"split": split, "recipe_hash": digest}
    if is_family:
        geo = families.build_family_geometry(family, index)
        mesh = geo.mesh
        inertia = _scaled_inertia(mesh, geo.mass)
        meta.update(category=geo.category, params=geo.params, color=list(geo.color))
        friction = geo.params["friction"]
        return _write_entry(
            name, mesh, geo.hulls, geo.mass, mesh.center_mass, inertia, meta, friction
        )
    ext = external.external_geometry(name)
    meta.update(category=ext.category, params=ext.params, color=list(ext.color))
    return _write_entry(
        name, ext.mesh, ext.hulls, ext.mass, ext.com, ext.inertia, meta, ext.friction
    )


def _known(name: str) -> bool:
    """Whether ``name`` is a tableware or diverse object (not a registered one)."""
    try:
        parse_name(name)
    except ValueError:
        return diverse.is_diverse(name)
    return True


def _unknown(name: str) -> UnknownObjectError:
    if name.startswith(diverse.KUKA_CATEGORY + "_") and name[-3:].isdigit():
        if int(name[-3:]) in diverse.KUKA_BROKEN:
            return UnknownObjectError(f"{name!r} is left out: pybullet_data's mesh of it is broken")
    known = builtin_names() + list(_REGISTRY) + diverse.diverse_names()
    close = difflib.get_close_matches(name, known, n=5, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return UnknownObjectError(
        f"unknown object {name!r}{hint} (built-ins are like 'mug_03', 'box_007', 'kuka_001'; "
        "register_object() adds your own, resolve_object() accepts a file path)"
    )


def get_object(name: str) -> ObjectAsset:
    """The asset of a built-in or registered object, building it on first use.

    Args:
        name: object name.

    Returns:
        The asset.

    Raises:
        UnknownObjectError: (a KeyError and ValueError) naming close matches.
    """
    if name in _REGISTRY:
        return _REGISTRY[name]
    if not _known(name):
        raise _unknown(name)
    return build_object(name)


def _build_quiet(name: str) -> ObjectAsset:
    return build_object(name)


def build_all(names=None, workers: int = 1, progress: bool = True) -> list[ObjectAsset]:
    """Build (or reuse) many built-in or diverse objects with a progress bar.

    Args:
        names: iterable of object names (tableware, family, Kuka, evaluation-only); None
            for the 101 tableware objects.
        workers: processes (spawn context) when > 1.
        progress: show a tqdm bar.

    Returns:
        Assets in the order of ``names``.
    """
    names = builtin_names() if names is None else list(names)
    for n in names:
        if not _known(n):
            parse_name(n)  # raises, naming what a built-in name looks like
    workers = positive_int("workers", workers)
    bar = tqdm(total=len(names), desc="objects", unit="obj", disable=not progress)
    try:
        if workers == 1:
            out = []
            for n in names:
                out.append(build_object(n))
                bar.update()
            return out
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            out = []
            for asset in pool.imap(_build_quiet, names):
                out.append(asset)
                bar.update()
            return out
    finally:
        bar.close()


def register_object(
    name: str,
    path: str | os.PathLike,
    *,
    category: str = "custom",
    mass: float | None = None,
    scale: float = 1.0,
) -> ObjectAsset:
    """Register a user object (in this process) from a URDF or a mesh file.

    A ``.urdf`` is referenced in place; one whose collision hulls stray more than
    `COLLISION_WARN_MM` from its visual surface is warned about (`CollisionMismatchWarning`,
    once per file and process). A mesh (``.obj/.stl/.glb/.gltf/.ply``,
    metres) is scaled, placed (base on z = 0, xy centre on the axis), decomposed
    with CoACD and written to the cache (keyed by the file's sha256 and scale).

    Args:
        name: new object name (letters, digits, ``_.-``, at most `MAX_NAME_LENGTH`
            characters); must not be a built-in.
        path: the file.
        category: category reported for it.
        mass: kg (meshes only); default 1000 kg/m^3 times the volume.
        scale: factor applied to mesh coordinates (meshes only).

    Returns:
        The asset (split ``"custom"``).

    Raises:
        ValueError: bad name, missing file, unsupported extension, bad mesh.
    """
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise ValueError(
            f"object name must be letters, digits and _.- (starting with a letter or digit; "
            f"the pattern {_NAME_RE.pattern}), got {name!r}"
        )
    if len(name) > MAX_NAME_LENGTH:
        raise ValueError(
            f"object name must be at most {MAX_NAME_LENGTH} characters, got {len(name)}"
        )
    if _known(name):
        raise ValueError(f"{name!r} is a built-in object; choose another name")
    path = pathlib.Path(path).expanduser().resolve()
    if not path.is_file():
        raise ValueError(f"no such file: {path}")
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        if mass is not None or scale != 1.0:
            raise ValueError("mass and scale apply to meshes only; edit the URDF instead")
        asset = _urdf_asset(name, path, category)
    elif suffix in custom.MESH_SUFFIXES:
        asset = _mesh_asset(name, path, category, mass, scale)
    else:
        raise ValueError(
            f"unsupported file type {suffix!r}; expected .urdf or one of {custom.MESH_SUFFIXES}"
        )
    _REGISTRY[name] = asset
    return asset


def _mesh_asset(name: str, path: pathlib.Path, category: str, mass, scale: float) -> ObjectAsset:
    key = f"{custom.source_hash(path, scale)}:{mass}:{category}"
    folder = _entry_dir(name)
    meta, _ = _read_valid(folder, "source_hash", key)
    if meta is not None:
        return _asset_from_meta(folder, meta)
    mesh = custom.load_user_mesh(path, scale)
    hulls = custom.decompose(mesh)
    if not hulls:
        raise ValueError(f"convex decomposition of {path} produced no hulls")
    mass, com, inertia = custom.mass_properties(mesh, mass)
    meta = {
        "category": category,
        "split": "custom",
        "source_hash": key,
        "source": str(path),
        "scale": scale,
        "color": [0.7, 0.7, 0.7, 1.0],
    }
    return _write_entry(name, mesh, hulls, mass, com, inertia, meta)


def _urdf_asset(name: str, path: pathlib.Path, category: str) -> ObjectAsset:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path} is not valid URDF/XML: {exc}") from exc
    node = root.find(".//visual/geometry/mesh")
    if node is None or not node.get("filename"):
        raise ValueError(f"{path} has no <visual><geometry><mesh filename=...>; one is needed")
    mesh_path = (path.parent / node.get("filename").removeprefix("file://")).resolve()
    if not mesh_path.is_file():
        raise ValueError(f"visual mesh {mesh_path} referenced by {path} does not exist")
    scale = np.array([float(s) for s in node.get("scale", "1 1 1").split()])
    mesh = trimesh.load(str(mesh_path), force="mesh")
    mesh.apply_transform(np.diag([*np.broadcast_to(scale, 3), 1.0]))
    inertial = root.find(".//inertial")
    mass_node = None if inertial is None else inertial.find("mass")
    origin = None if inertial is None else inertial.find("origin")
    xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
    com = [float(c) for c in xyz.split()]
    _warn_collision_mismatch(path)
    _URDF_MESH_SCALE[name] = scale
    _URDF_SOURCE[name] = path
    return ObjectAsset(
        name=name,
        category=category,
        split="custom",
        urdf_path=_with_sensible_inertia(name, path),
        visual_mesh_path=mesh_path,
        mass=float(mass_node.get("value", 0.0)) if mass_node is not None else 0.0,
        com=(com[0], com[1], com[2]),
        height=float(mesh.bounds[1, 2] - mesh.bounds[0, 2]),
        radius=float(np.linalg.norm(mesh.vertices[:, :2], axis=1).max()),
    )


class CollisionMismatchWarning(UserWarning):
    """A registered URDF's collision model strays from its visual mesh (`COLLISION_WARN_MM`)."""


def _warn_collision_mismatch(path: pathlib.Path) -> None:
    """Warn once per file and process when its hulls stray over `COLLISION_WARN_MM`.

    A URDF that `external.collision_report` cannot read (several links, offset geometry) is
    not judged.
    """
    key = (path, hashlib.sha256(path.read_bytes()).hexdigest())
    if key in _COLLISION_CHECKED:
        return
    _COLLISION_CHECKED.add(key)
    try:
        report = external.collision_report(path)
    except (ValueError, OSError, KeyError, IndexError):
        return
    if report["max_mm"] > COLLISION_WARN_MM:
        warnings.warn(
            f"{path}: its collision hulls stray up to {report['max_mm']:.1f} mm from its visual "
            f"surface (more than {COLLISION_WARN_MM:g} mm), so the camera sees one object and the "
            "simulator collides with another: grasps where they differ end in 'collision'. "
            "grasp_env.objects.external.collision_report(path) gives each hull's distances; "
            "docs/own_objects.md says how to give the object a faithful collision model.",
            CollisionMismatchWarning,
            stacklevel=4,  # register_object's caller
        )


def _with_sensible_inertia(name: str, path: pathlib.Path) -> pathlib.Path:
    """The URDF to load for a registered one: itself, or a copy with a sensible inertia.

    pybullet_data's object files carry inertias no body of their size can have
    (`external.sensible_inertia`); for such a file a copy is written to the cache with the
    inertia of its collision hulls (the file's ``inertia_scaling`` applied and dropped, its
    meshes referenced by absolute path), everything else as it was. A URDF the reader does
    not support (several links, offset geometry) is loaded as it is.
    """
    try:
        inertia, source = external.sensible_inertia(path)
    except (ValueError, OSError, KeyError):
        return path
    if source == "file":
        return path
    tree = ET.parse(path)
    link = tree.getroot().find("link")
    element = link.find("inertial/inertia")
    for key, value in zip(("ixx", "iyy", "izz"), inertia, strict=True):
        element.set(key, f"{float(value):.9g}")
    for key in ("ixy", "ixz", "iyz"):
        element.set(key, "0")
    contact = link.find("contact")
    for scaling in [] if contact is None else contact.findall("inertia_scaling"):
        contact.remove(scaling)
    for mesh in link.iter("mesh"):
        file = mesh.get("filename", "").removeprefix("file://")
        mesh.set("filename", str((path.parent / file).resolve()))
    text = ET.tostring(tree.getroot(), encoding="unicode")
    digest = hashlib.sha256(path.read_bytes() + text.encode()).hexdigest()[:16]
    out = cache_dir() / "urdf" / f"{name}-{digest}.urdf"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out, text + "\n")
    logger.info("%s: inertia %s kg m^2 from its collision hulls (%s)", path, inertia, out)
    return out


def resolve_object(name_or_path: str | os.PathLike) -> ObjectAsset:
    """An object by name, or by a file path (registered under its stem on the fly).

    Args:
        name_or_path: a built-in or registered name, or a ``.urdf``/mesh path.

    Returns:
        The asset.

    Raises:
        UnknownObjectError: neither a known name nor an existing file.
        ValueError: the file cannot be registered.
    """
    text = os.fspath(name_or_path)
    if text in _REGISTRY or _known(text):
        return get_object(text)
    path = pathlib.Path(text).expanduser()
    if not path.is_file():
        raise _unknown(text)
    stem = path.stem
    known = _REGISTRY.get(stem)
    sources = (known.urdf_path, _source_of(stem), _URDF_SOURCE.get(stem)) if known else ()
    if known is not None and path.resolve() in sources:
        return known
    return register_object(stem, path)


def _source_of(name: str) -> pathlib.Path | None:
    meta_path = _entry_dir(name) / "meta.json"
    try:
        return pathlib.Path(json.loads(meta_path.read_text())["source"])
    except (OSError, ValueError, KeyError):
        return None


def load_mesh(name: str) -> trimesh.Trimesh:
    """The visual mesh of an object in its object frame, metres.

    Args:
        name: built-in or registered object name.

    Returns:
        The mesh (a fresh copy).
    """
    asset = get_object(name)
    mesh = trimesh.load(str(asset.visual_mesh_path), force="mesh", process=False)
    if name in _URDF_MESH_SCALE:
        mesh.apply_transform(np.diag([*np.broadcast_to(_URDF_MESH_SCALE[name], 3), 1.0]))
    return mesh
