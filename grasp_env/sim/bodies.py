"""Loading object bodies into a pybullet connection without leaking memory.

Part of `grasp_env.sim`. pybullet never frees the collision shapes `loadURDF` creates, even after
`removeBody`: loading an object's URDF once per episode grew a process by about 200 kB an
episode (100 MB over 500). A single-link URDF with mesh geometry, like every VRGrasp object, is
therefore read here and built with `createCollisionShape` / `createVisualShape` /
`createMultiBody`, and the shapes are cached per connection, so an object's meshes are parsed
once and every later episode only creates a body. Anything else (several links, joints,
primitive geometry) goes through `loadURDF`.

Creating a body still leaves memory behind that `removeBody` never frees: pybullet's
`createMultiBody` wraps the shared collision shape in a new `btCompoundShape` per body, adding
every convex hull of the object as a child again, and keeps it until `resetSimulation`. Measured
with pybullet 3.2.7: about 450 bytes per hull plus about 2 kB per body, 5 kB for a 7-hull bottle,
100 kB for a 236-hull teapot, 50 kB for the average object (109 hulls). `BodyFactory` therefore
keeps an estimate of that memory (`unfreed_bytes`) so that the world can start afresh
(`World.rebuild`) before it adds up.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pybullet

__all__ = ["BodySpec", "parse_simple_urdf", "count_hulls", "BodyFactory"]

# What one body leaves behind until `resetSimulation` (pybullet 3.2.7, measured; see above).
UNFREED_BYTES_PER_BODY = 2048
UNFREED_BYTES_PER_HULL = 450
# `loadURDF` also leaks the collision shapes it creates (about 200 kB a load;
# ``docs/physics_notes.md``).
UNFREED_BYTES_PER_URDF_LOAD = 200_000


@dataclass(frozen=True)
class BodySpec:
    """What a single rigid link needs: meshes, mass properties and contact parameters.

    Attributes:
        collision_path: Collision mesh (one convex hull per `o` group), absolute path.
        visual_path: Visual mesh, absolute path, or None for an invisible body.
        scale: (3,) mesh scale.
        mass: kg.
        com: (3,) centre of mass in the link frame, metres.
        inertia_diagonal: (3,) principal moments about the centre of mass, kg m^2.
        rgba: (4,) colour, or None to keep the mesh's.
        lateral_friction: Coulomb friction coefficient.
        spinning_friction: Torsional friction.
        rolling_friction: Rolling friction.
    """

    collision_path: str
    visual_path: str | None
    scale: tuple[float, float, float]
    mass: float
    com: tuple[float, float, float]
    inertia_diagonal: tuple[float, float, float]
    rgba: tuple[float, float, float, float] | None
    lateral_friction: float
    spinning_friction: float
    rolling_friction: float


def _floats(text: str | None, n: int, default: tuple[float, ...]) -> tuple[float, ...]:
    if text is None:
        return default
    values = tuple(float(v) for v in text.split())
    return values if len(values) == n else default


def parse_simple_urdf(path: str | os.PathLike) -> BodySpec | None:
    """Read a one-link URDF with mesh geometry, or return None if it is anything more.

    Args:
        path: The URDF file.

    Returns:
        The body's description, or None when the URDF has joints, several links, several
        collision elements, non-mesh geometry, rotated/offset geometry or a rotated inertial
        frame (those load through `loadURDF` instead).
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return None
    links = root.findall("link")
    if len(links) != 1 or root.findall("joint"):
        return None
    link = links[0]
    collisions = link.findall("collision")
    visuals = link.findall("visual")
    if len(collisions) != 1 or len(visuals) > 1:
        return None

    def mesh_of(element) -> tuple[str, tuple[float, ...]] | None:
        origin = element.find("origin")
        if origin is not None:
            xyz = _floats(origin.get("xyz"), 3, (0.0, 0.0, 0.0))
            rpy = _floats(origin.get("rpy"), 3, (0.0, 0.0, 0.0))
            if any(abs(v) > 1e-12 for v in xyz + rpy):
                return None
        mesh = element.find("geometry/mesh")
        if mesh is None or not mesh.get("filename"):
            return None
        return str((path.parent / mesh.get("filename")).resolve()), _floats(
            mesh.get("scale"), 3, (1.0, 1.0, 1.0)
        )

    collision = mesh_of(collisions[0])
    visual = mesh_of(visuals[0]) if visuals else None
    if collision is None or (visuals and visual is None):
        return None
    if visual is not None and visual[1] != collision[1]:
        return None
    inertial = link.find("inertial")
    if inertial is None:
        return None
    origin = inertial.find("origin")
    com = _floats(origin.get("xyz") if origin is not None else None, 3, (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, (0.0, 0.0, 0.0))
    inertia = inertial.find("inertia")
    mass_el = inertial.find("mass")
    if mass_el is None or inertia is None or any(abs(v) > 1e-12 for v in rpy):
        return None
    off_diagonal = [float(inertia.get(k, "0")) for k in ("ixy", "ixz", "iyz")]
    if any(abs(v) > 1e-12 for v in off_diagonal):
        return None
    diagonal = tuple(float(inertia.get(k, "0")) for k in ("ixx", "iyy", "izz"))
    color = link.find("visual/material/color")
    rgba = _floats(color.get("rgba"), 4, (1.0, 1.0, 1.0, 1.0)) if color is not None else None

    def contact(name: str, default: float) -> float:
        element = link.find(f"contact/{name}")
        return float(element.get("value")) if element is not None else default

    return BodySpec(
        collision_path=collision[0],
        visual_path=visual[0] if visual else None,
        scale=tuple(collision[1]),
        mass=float(mass_el.get("value")),
        com=com,
        inertia_diagonal=diagonal,
        rgba=rgba,
        lateral_friction=contact("lateral_friction", 0.5),
        spinning_friction=contact("spinning_friction", 0.0),
        rolling_friction=contact("rolling_friction", 0.0),
    )


def count_hulls(obj_path: str | os.PathLike) -> int:
    """Number of convex hulls pybullet makes of a collision OBJ: one per `o`/`g` group (>= 1).

    Args:
        obj_path: The collision mesh.

    Returns:
        The number of groups, at least 1.
    """
    groups = 0
    with open(obj_path, "rb") as handle:
        for line in handle:
            if line.startswith((b"o ", b"g ")):
                groups += 1
    return max(groups, 1)


class BodyFactory:
    """Creates object bodies in one connection, parsing each URDF's meshes only once.

    Args:
        client: The connection's `BulletClient`.
    """

    def __init__(self, client) -> None:
        self._p = client
        self._shapes: dict[tuple, tuple[BodySpec, int, int]] = {}
        # Hull counts per file, kept across `forget_shapes` (the files do not change).
        self._hulls: dict[tuple, int] = {}
        self.unfreed_bytes = 0

    def forget_shapes(self) -> None:
        """Drop the cached shape ids, after `resetSimulation` deleted the shapes themselves."""
        self._shapes.clear()
        self.unfreed_bytes = 0

    def unfreed_bytes_of(self, urdf_path: str | os.PathLike) -> int:
        """Estimated memory a body of this URDF leaves behind until `resetSimulation`, bytes."""
        path = Path(urdf_path)
        key = self._key(path) if path.is_file() else None
        if key is None:
            return 0
        if key not in self._hulls:
            spec = parse_simple_urdf(path)
            self._hulls[key] = -1 if spec is None else count_hulls(spec.collision_path)
        hulls = self._hulls[key]
        if hulls < 0:
            return UNFREED_BYTES_PER_URDF_LOAD
        return UNFREED_BYTES_PER_BODY + UNFREED_BYTES_PER_HULL * hulls

    def _key(self, path: Path) -> tuple:
        stat = path.stat()
        return (str(path.resolve()), stat.st_mtime_ns, stat.st_size)

    def create(
        self,
        urdf_path: str | os.PathLike,
        position: tuple[float, float, float],
        quaternion: tuple[float, float, float, float],
    ) -> int:
        """A new body from a URDF, its link frame at a pose; returns the body id."""
        path = Path(urdf_path)
        if not path.is_file():
            raise FileNotFoundError(f"object URDF not found: {path}")
        key = self._key(path)
        self.unfreed_bytes += self.unfreed_bytes_of(path)
        cached = self._shapes.get(key)
        if cached is None:
            spec = parse_simple_urdf(path)
            if spec is None:
                return self._p.loadURDF(str(path), list(position), list(quaternion))
            collision = self._p.createCollisionShape(
                pybullet.GEOM_MESH, fileName=spec.collision_path, meshScale=list(spec.scale)
            )
            visual = -1
            if spec.visual_path is not None:
                kwargs = {"rgbaColor": list(spec.rgba)} if spec.rgba is not None else {}
                visual = self._p.createVisualShape(
                    pybullet.GEOM_MESH,
                    fileName=spec.visual_path,
                    meshScale=list(spec.scale),
                    **kwargs,
                )
            cached = (spec, collision, visual)
            self._shapes[key] = cached
        spec, collision, visual = cached
        body = self._p.createMultiBody(
            baseMass=spec.mass,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=list(position),
            baseOrientation=list(quaternion),
            baseInertialFramePosition=list(spec.com),
        )
        self._p.changeDynamics(
            body,
            -1,
            localInertiaDiagonal=list(spec.inertia_diagonal),
            lateralFriction=spec.lateral_friction,
            spinningFriction=spec.spinning_friction,
            rollingFriction=spec.rolling_friction,
        )
        return body
