"""Grasps computed from an object's mesh: antipodal candidates and pose conversions.

Pure geometry (numpy, scipy, trimesh); no simulator. Used by the demo, by the tests that check
every object can be grasped, and by the dataset's scripted demonstrator.

A candidate is a pair of surface points whose inward normals are (within a friction cone)
opposite each other and whose distance fits the gripper; the gripper frame sits at their midpoint
with +y (the closing axis) along the pair and +z (the approach) perpendicular to it. Every
function takes a `numpy.random.Generator` for its randomness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from grasp_env.validation import positive_int

__all__ = [
    "AntipodalPair",
    "GraspSet",
    "JawContacts",
    "antipodal_pairs",
    "gripper_rotation",
    "grasps_from_pairs",
    "jaw_contacts",
    "transform_grasps",
]


@dataclass(frozen=True)
class AntipodalPair:
    """Antipodal contact pairs on a mesh, object frame.

    Attributes:
        p1: (N, 3) first contact points, metres.
        p2: (N, 3) second contact points, metres.
        normals1: (N, 3) outward unit normals at p1.
        normals2: (N, 3) outward unit normals at p2.
    """

    p1: np.ndarray
    p2: np.ndarray
    normals1: np.ndarray
    normals2: np.ndarray

    def __len__(self) -> int:
        return len(self.p1)

    @property
    def centers(self) -> np.ndarray:
        """(N, 3) midpoints, metres."""
        return 0.5 * (self.p1 + self.p2)

    @property
    def widths(self) -> np.ndarray:
        """(N,) distance between the two contacts, metres."""
        return np.linalg.norm(self.p2 - self.p1, axis=1)

    @property
    def axes(self) -> np.ndarray:
        """(N, 3) unit closing axes, from p1 to p2."""
        return (self.p2 - self.p1) / np.maximum(self.widths, 1e-12)[:, None]


@dataclass(frozen=True)
class GraspSet:
    """Gripper poses (the gripper frame: origin between the pads, +z approach, +y closing).

    Attributes:
        positions: (N, 3) metres.
        quaternions: (N, 4) xyzw.
        widths: (N,) width of the grasped section, metres.
    """

    positions: np.ndarray
    quaternions: np.ndarray
    widths: np.ndarray

    def __len__(self) -> int:
        return len(self.positions)

    def __getitem__(self, index) -> GraspSet:
        return GraspSet(self.positions[index], self.quaternions[index], self.widths[index])

    @property
    def poses(self) -> np.ndarray:
        """(N, 7) position + quaternion xyzw."""
        return np.concatenate([self.positions, self.quaternions], axis=1)

    @property
    def approaches(self) -> np.ndarray:
        """(N, 3) unit approach directions (the gripper's +z), in the grasps' frame."""
        return Rotation.from_quat(self.quaternions).apply([0.0, 0.0, 1.0])

    @property
    def closing_axes(self) -> np.ndarray:
        """(N, 3) unit closing directions (the gripper's +y), in the grasps' frame."""
        return Rotation.from_quat(self.quaternions).apply([0.0, 1.0, 0.0])


def antipodal_pairs(
    mesh: trimesh.Trimesh,
    rng: np.random.Generator,
    n_samples: int = 2000,
    max_width: float = 0.10,
    min_width: float = 0.002,
    friction: float = 0.5,
) -> AntipodalPair:
    """Find antipodal contact pairs by casting rays inward from surface samples.

    Each sample point shoots a ray along its inward normal; the first exit through the other
    side of the material is the partner point. A pair is kept if the line between the points
    lies inside both friction cones (half-angle atan(friction)) and the width fits the gripper.

    Args:
        mesh: Watertight mesh, metres.
        rng: Randomness for the surface samples.
        n_samples: Surface points to try.
        max_width: Largest width the gripper can close on, metres.
        min_width: Smallest width to keep, metres.
        friction: Friction coefficient setting the cone half-angle.

    Returns:
        The pairs that passed, object frame.
    """
    n_samples = positive_int("n_samples", n_samples)
    seed = int(rng.integers(0, 2**31 - 1))
    points, faces = trimesh.sample.sample_surface(mesh, n_samples, seed=seed)
    normals = mesh.face_normals[faces]
    origins = points - normals * 1e-5
    with np.errstate(divide="ignore", invalid="ignore"):  # degenerate slivers in the ray test
        hits, ray_index, tri_index = mesh.ray.intersects_location(
            origins, -normals, multiple_hits=False
        )
    if len(hits) == 0:
        empty = np.zeros((0, 3))
        return AntipodalPair(empty, empty, empty, empty)
    p1 = points[ray_index]
    n1 = normals[ray_index]
    n2 = mesh.face_normals[tri_index]
    axis = hits - p1
    width = np.linalg.norm(axis, axis=1)
    axis = axis / np.maximum(width, 1e-12)[:, None]
    cos_cone = math.cos(math.atan(friction))
    keep = (
        (width >= min_width)
        & (width <= max_width)
        & (np.einsum("ij,ij->i", -n1, axis) >= cos_cone)
        & (np.einsum("ij,ij->i", n2, axis) >= cos_cone)
    )
    return AntipodalPair(p1[keep], hits[keep], n1[keep], n2[keep])


@dataclass(frozen=True)
class JawContacts:
    """Where closing jaws first touch a mesh along each grasp's closing line.

    Attributes:
        hit: (N,) bool, both jaws touch the mesh before reaching the grasp centre.
        p_minus: (N, 3) contact of the jaw coming from -y, metres (NaN where not hit).
        p_plus: (N, 3) contact of the jaw coming from +y, metres (NaN where not hit).
        cos_minus: (N,) cosine between the outward normal at `p_minus` and -y (1: the surface
            faces the jaw square on; NaN where not hit).
        cos_plus: (N,) cosine between the outward normal at `p_plus` and +y.
    """

    hit: np.ndarray
    p_minus: np.ndarray
    p_plus: np.ndarray
    cos_minus: np.ndarray
    cos_plus: np.ndarray

    @property
    def widths(self) -> np.ndarray:
        """(N,) distance between the two contacts, metres (NaN where not hit)."""
        return np.linalg.norm(self.p_plus - self.p_minus, axis=1)

    def antipodal(self, friction: float, max_width: float) -> np.ndarray:
        """(N,) bool: both contacts inside the friction cone and the width within `max_width`.

        Args:
            friction: Friction coefficient; the cone's half-angle is atan(friction).
            max_width: Widest section the gripper closes on, metres.
        """
        cos_cone = math.cos(math.atan(friction))
        with np.errstate(invalid="ignore"):
            return (
                self.hit
                & (self.cos_minus >= cos_cone)
                & (self.cos_plus >= cos_cone)
                & (self.widths <= max_width)
            )


def jaw_contacts(mesh: trimesh.Trimesh, grasps: GraspSet, reach: float) -> JawContacts:
    """Cast each jaw's path onto a mesh: from `reach` out along +-y towards the grasp centre.

    A jaw closing on the object touches the outermost surface on its side of the closing
    line (a mug's handle before its body), so each ray starts outside, at the open jaw, and
    the first face it meets is the contact; a ray that meets nothing before the centre means
    the jaws close on air there.

    Args:
        mesh: The object's mesh, in the grasps' frame, metres (outward face normals).
        grasps: The grasps (their positions are the centres between the pads).
        reach: Distance of each open jaw from the centre, metres (half the full opening).

    Returns:
        The contacts and their normals' alignment with the closing axis.
    """
    n = len(grasps)
    axes = grasps.closing_axes
    centres = np.asarray(grasps.positions, dtype=np.float64)
    nan3 = np.full((n, 3), np.nan)
    points = {-1: nan3.copy(), 1: nan3.copy()}
    cosines = {-1: np.full(n, np.nan), 1: np.full(n, np.nan)}
    for side in (-1, 1):
        if n == 0:
            break
        origins = centres + side * reach * axes
        with np.errstate(divide="ignore", invalid="ignore"):
            hits, ray, tri = mesh.ray.intersects_location(
                origins, -side * axes, multiple_hits=False
            )
        if len(hits) == 0:
            continue
        before_centre = np.einsum("ij,ij->i", hits - origins[ray], -side * axes[ray]) <= reach
        ray, hits, tri = ray[before_centre], hits[before_centre], tri[before_centre]
        points[side][ray] = hits
        cosines[side][ray] = np.einsum("ij,ij->i", mesh.face_normals[tri], side * axes[ray])
    hit = ~np.isnan(cosines[-1]) & ~np.isnan(cosines[1])
    return JawContacts(hit, points[-1], points[1], cosines[-1], cosines[1])


def gripper_rotation(closing_axis: np.ndarray, approach: np.ndarray) -> Rotation:
    """The rotation whose gripper +y is `closing_axis` and +z is `approach` (orthogonalised).

    Args:
        closing_axis: (N, 3) or (3,) closing directions.
        approach: (N, 3) or (3,) approach directions; the part along the closing axis is
            removed.

    Returns:
        A scipy `Rotation` (stacked for N inputs).
    """
    y = np.atleast_2d(np.asarray(closing_axis, dtype=np.float64))
    z = np.atleast_2d(np.asarray(approach, dtype=np.float64))
    y = y / np.linalg.norm(y, axis=1, keepdims=True)
    z = z - np.einsum("ij,ij->i", z, y)[:, None] * y
    norm = np.linalg.norm(z, axis=1, keepdims=True)
    if np.any(norm < 1e-9):
        raise ValueError("approach direction is parallel to the closing axis")
    z = z / norm
    x = np.cross(y, z)
    return Rotation.from_matrix(np.stack([x, y, z], axis=2))


def grasps_from_pairs(
    pairs: AntipodalPair,
    rng: np.random.Generator,
    approaches_per_pair: int = 4,
    max_tilt_deg: float = 90.0,
    depth_offset: tuple[float, float] = (0.0, 0.0),
) -> GraspSet:
    """Turn contact pairs into gripper poses with approach directions from above.

    For each pair the approach is drawn around the closing axis, keeping those that come from
    the upper hemisphere within `max_tilt_deg` of straight down (90: anything not from below).

    Args:
        pairs: Antipodal pairs, object frame.
        rng: Randomness for the approach angles and depth offsets.
        approaches_per_pair: Approach angles tried per pair.
        max_tilt_deg: Largest angle between the approach and straight down, degrees.
        depth_offset: (low, high) shift of the gripper along its approach axis, metres
            (negative pulls the pads back from the contacts' midpoint).

    Returns:
        The candidate grasps, object frame, in random order.
    """
    if len(pairs) == 0:
        return GraspSet(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0))
    axes = np.repeat(pairs.axes, approaches_per_pair, axis=0)
    centers = np.repeat(pairs.centers, approaches_per_pair, axis=0)
    widths = np.repeat(pairs.widths, approaches_per_pair, axis=0)
    # Two directions perpendicular to each closing axis.
    helper = np.where(np.abs(axes[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axes, u)
    phi = rng.uniform(0.0, 2.0 * math.pi, size=len(axes))
    approach = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    # Make every approach point downwards (a parallel jaw is symmetric under approach -> -approach
    # only if the grasp is turned round; here we simply flip the ones that come from below).
    approach[approach[:, 2] > 0] *= -1.0
    tilt = np.degrees(np.arccos(np.clip(-approach[:, 2], -1.0, 1.0)))
    keep = tilt <= max_tilt_deg + 1e-9
    approach, axes, centers, widths = approach[keep], axes[keep], centers[keep], widths[keep]
    depth = rng.uniform(depth_offset[0], depth_offset[1], size=len(centers))
    positions = centers + depth[:, None] * approach
    rotations = gripper_rotation(axes, approach)
    order = rng.permutation(len(positions))
    return GraspSet(positions[order], rotations.as_quat()[order], widths[order])


def transform_grasps(grasps: GraspSet, position: np.ndarray, quaternion: np.ndarray) -> GraspSet:
    """Map grasps from the object frame to the world, given the object's pose.

    Args:
        grasps: Grasps in the object frame.
        position: (3,) object frame origin in the world, metres.
        quaternion: (4,) object orientation, xyzw.

    Returns:
        The same grasps in the world frame.
    """
    rot = Rotation.from_quat(quaternion)
    positions = rot.apply(grasps.positions) + np.asarray(position)
    quats = (rot * Rotation.from_quat(grasps.quaternions)).as_quat()
    return GraspSet(positions, quats, grasps.widths.copy())
