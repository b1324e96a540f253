"""Drawing clutter scenes: which objects, and where they start (numpy only, no simulator).

`VRGraspClutter-v0` (`grasp_env.envs.clutter_v0`) draws a round's scene here and hands the poses
to the simulator (`grasp_env.sim.ClutterWorld`):

- **packed**: objects upright at a random yaw, placed one after another without overlap inside
  the workspace square, as close to its centre as they fit. Each object gets
  `PACKED_CANDIDATES` random positions where its footprint (the convex hull of its mesh seen
  from above, turned by its yaw) lies inside the square; the one nearest the centre that keeps
  `PACKED_GAP` from every object placed before it wins. An
  object with no free place is left out and the next one drawn is tried, as in VGN: a packed
  scene of large objects (tableware plates and bowls are 19-26 cm across) can hold fewer than
  asked.
- **pile**: objects at uniformly random orientations and random positions inside the box over
  the workspace, each at the lowest height where its bounding sphere clears the spheres of the
  objects placed before it, so the pile starts compact and falls only a little.

Every draw comes from the generator passed in, in a fixed order and count, so a seed means one
scene.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

__all__ = [
    "SCENES",
    "SceneDoesNotFit",
    "ScenePoses",
    "footprint",
    "packed_poses",
    "pile_poses",
]

SCENES = ("packed", "pile")
PACKED_CANDIDATES = 64  # random positions tried per object in a packed scene
PACKED_GAP = 0.004  # metres between two footprints
PILE_CLEARANCE = 0.005  # metres between two bounding spheres, and above the table


class SceneDoesNotFit(ValueError):
    """The objects asked for cannot be placed in the workspace."""


@dataclass(frozen=True)
class ScenePoses:
    """Where a scene's objects start.

    Attributes:
        positions: (N, 3) object-frame origins, world, metres (the workspace centre is the
            world origin, the table top z = 0).
        quaternions: (N, 4) object orientations, xyzw.
    """

    positions: np.ndarray
    quaternions: np.ndarray


def _check_widths(radii: np.ndarray, half_side: float) -> None:
    """Refuse an object whose footprint radius does not fit inside the workspace."""
    too_wide = np.flatnonzero(radii > half_side - 1e-3)
    if too_wide.size:
        raise SceneDoesNotFit(
            f"object(s) {too_wide.tolist()} have radius {radii[too_wide].round(3).tolist()} m: "
            f"too wide for the {2 * half_side:.2f} m workspace"
        )


def packed_poses(
    footprints: Sequence[np.ndarray],
    half_side: float,
    rng: np.random.Generator,
    count: int | None = None,
) -> tuple[ScenePoses, list[int]]:
    """Upright objects at random yaws, packed towards the workspace centre without overlap.

    The objects are tried in order; one that finds no free place is left out (as VGN's packed
    scenes leave out an object that collides), until `count` are placed. Two footprints
    overlap unless a separating axis leaves `PACKED_GAP` between them.

    Args:
        footprints: For each object to try, in order, the (K, 2) convex hull of its footprint
            in its own frame (`footprint`), metres.
        half_side: Half the workspace side, metres.
        rng: Draws M yaws, then M x `PACKED_CANDIDATES` x 2 positions, whatever is placed.
        count: How many to place; None for all M, and then every one must fit.

    Returns:
        The poses of the placed objects (z = 0: their bases on the table), and their indices
        into `footprints`.

    Raises:
        SceneDoesNotFit: An object wider than the workspace; with `count` None, an object
            that found no free place.
    """
    n = len(footprints)
    yaws = rng.uniform(0.0, 2.0 * math.pi, size=n)
    unit = rng.uniform(0.0, 1.0, size=(n, PACKED_CANDIDATES, 2))
    wanted = n if count is None else int(count)
    placed: list[np.ndarray] = []  # world-frame footprints of the placed objects
    centres: list[np.ndarray] = []
    chosen: list[int] = []
    for index in range(n):
        if len(chosen) == wanted:
            break
        c, s = math.cos(yaws[index]), math.sin(yaws[index])
        turned = np.asarray(footprints[index], dtype=np.float64) @ np.array([[c, s], [-s, c]])
        low = -half_side - turned.min(axis=0)
        high = half_side - turned.max(axis=0)
        if np.any(high < low):
            raise SceneDoesNotFit(
                f"object {index} is {np.ptp(turned, axis=0).round(3).tolist()} m across: too "
                f"wide for the {2 * half_side:.2f} m workspace"
            )
        candidates = low + unit[index] * (high - low)
        order = np.argsort(np.hypot(candidates[:, 0], candidates[:, 1]), kind="stable")
        for candidate in candidates[order]:
            polygon = turned + candidate
            if all(_separated(polygon, other, PACKED_GAP) for other in placed):
                placed.append(polygon)
                centres.append(candidate)
                chosen.append(index)
                break
        else:
            if count is None:
                raise SceneDoesNotFit(
                    f"object {index} found no free place among {PACKED_CANDIDATES} tries "
                    f"beside {len(chosen)} packed objects"
                )
    positions = np.zeros((len(chosen), 3))
    positions[:, :2] = np.reshape(centres, (-1, 2))
    quaternions = Rotation.from_euler("z", yaws[chosen][:, None]).as_quat() if chosen else []
    return ScenePoses(positions, np.reshape(quaternions, (-1, 4))), chosen


def footprint(vertices: np.ndarray) -> np.ndarray:
    """The convex hull of a mesh's vertices seen from above.

    Args:
        vertices: (V, 3) the mesh's vertices in its object frame, metres.

    Returns:
        (K, 2) the hull's corners, counter-clockwise, metres.
    """
    points = np.asarray(vertices, dtype=np.float64)[:, :2]
    return points[ConvexHull(points).vertices]


def _separated(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Whether two convex polygons (K, 2) are at least `gap` apart along some edge normal."""
    for polygon in (a, b):
        edges = np.roll(polygon, -1, axis=0) - polygon
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        pa, pb = a @ normals.T, b @ normals.T
        apart = (pa.min(axis=0) >= pb.max(axis=0) + gap) | (pb.min(axis=0) >= pa.max(axis=0) + gap)
        if np.any(apart):
            return True
    return False


def pile_poses(
    radii: Sequence[float],
    heights: Sequence[float],
    coms: Sequence[Sequence[float]],
    half_side: float,
    rng: np.random.Generator,
) -> ScenePoses:
    """Objects at random orientations stacked loosely inside the box over the workspace.

    Each object's bounding sphere is centred on its centre of mass with the radius that covers
    its footprint and height from there. Positions are uniform over the box's floor where the
    sphere clears the walls (or the box's centre, for a sphere wider than the box); heights are
    the lowest where the sphere clears the table and every sphere before it.

    Args:
        radii: (N,) footprint radii, metres.
        heights: (N,) heights, metres.
        coms: (N, 3) centres of mass in the object frames, metres.
        half_side: Half the box's inner side, metres.
        rng: Draws N orientations, then N x 2 positions.

    Returns:
        The poses of the object frames.
    """
    radii = np.asarray(radii, dtype=np.float64)
    heights = np.asarray(heights, dtype=np.float64)
    coms = np.reshape(np.asarray(coms, dtype=np.float64), (-1, 3))
    _check_widths(radii, half_side)
    n = radii.size
    rotations = Rotation.random(n, random_state=rng) if n else Rotation.identity(0)
    unit = rng.uniform(-1.0, 1.0, size=(n, 2))
    spheres = np.hypot(radii, np.maximum(heights - coms[:, 2], coms[:, 2])) + 1e-3
    centres = np.zeros((n, 3))
    for i in range(n):
        reach = max(half_side - spheres[i] - PILE_CLEARANCE, 0.0)
        xy = unit[i] * reach
        centres[i] = (*xy, _lowest_free_height(xy, spheres[i], centres[:i], spheres[:i]))
    offsets = rotations.apply(coms) if n else np.zeros((0, 3))
    positions = centres - offsets
    return ScenePoses(positions, np.reshape(rotations.as_quat(), (-1, 4)))


def _lowest_free_height(
    xy: np.ndarray, radius: float, centres: np.ndarray, radii: np.ndarray
) -> float:
    """The lowest centre height at `xy` where a sphere clears the table and the given spheres."""
    floor = radius + PILE_CLEARANCE
    blocked = []  # (low, high) centre heights each earlier sphere rules out
    for centre, other in zip(centres, radii, strict=True):
        reach = radius + other + PILE_CLEARANCE
        horizontal = math.dist(xy, centre[:2])
        if horizontal < reach:
            half = math.sqrt(reach**2 - horizontal**2)
            blocked.append((centre[2] - half, centre[2] + half))
    for z in sorted([floor] + [high for _, high in blocked]):
        if z >= floor and all(not (low < z < high) for low, high in blocked):
            return z
    return floor  # unreachable: the highest interval's top is always free
