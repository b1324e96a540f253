r"""A top-down height map of what one observation shows, in the visible object's frame (numpy).

The ``"heightmap"`` observation of the action designs (`grasp_env.envs.designs`) is built here:
every depth pixel in front of the far plane (object and table alike) is back-projected into the
world, expressed in the object frame (origin at the visible centroid, x the camera's optical
axis on the table, z up) and dropped into a square grid of `HEIGHTMAP_SIZE` x `HEIGHTMAP_SIZE`
cells of side `HEIGHTMAP_WINDOW_M` centred on the centroid: 5 mm cells over 0.32 m, the compact
crop's window. Cell ``(i, j)`` covers object-frame x in
``[-W/2 + i W/N, -W/2 + (i + 1) W/N)`` and y likewise for ``j`` (W the window, N the size), so
rows run along +x (away from the camera) and columns along +y (to the camera's left).

| channel | meaning | unit |
|---|---|---|
| 0 | the cell's highest point above the table (0 where nothing was seen) | m, in [0, 0.32] |
| 1 | 1 where a point of the object (the mask) fell in the cell | 0 / 1 |
| 2 | 1 where any point fell in the cell (seen); 0 is occluded or out of view | 0 / 1 |

A top-down action's x and y are a point of this grid, so a network can read the surface under
and around the fingers directly (`agents.rl.qtopt`). Nothing here reads the simulator.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from grasp_env.camera import backproject_depth

__all__ = ["HEIGHTMAP_SIZE", "HEIGHTMAP_WINDOW_M", "HEIGHT_MAX_M", "cell_of", "height_map"]

HEIGHTMAP_SIZE = 64
"""Cells along each side of the height map."""
HEIGHTMAP_WINDOW_M = 0.32
"""Side of the height map's square window, metres (cells of 5 mm)."""
HEIGHT_MAX_M = 0.32
"""Heights are clipped to [0, 0.32] m above the table (the tallest object is 28.8 cm)."""


def cell_of(local_xy: np.ndarray) -> np.ndarray:
    """Fractional (row, column) grid coordinates of object-frame (x, y) offsets.

    Args:
        local_xy: (..., 2) object-frame x, y relative to the visible centroid, metres.

    Returns:
        (..., 2) float64: cell ``(i, j)``'s centre is at ``(i + 0.5, j + 0.5)``.
    """
    xy = np.asarray(local_xy, dtype=np.float64)
    return (xy + 0.5 * HEIGHTMAP_WINDOW_M) * (HEIGHTMAP_SIZE / HEIGHTMAP_WINDOW_M)


def height_map(
    observation: Mapping[str, np.ndarray],
    centroid: np.ndarray,
    frame: np.ndarray,
    table_z: float = 0.0,
) -> np.ndarray:
    """The height map (module docstring) of one checked observation.

    Args:
        observation: `grasp_env.observation.check_observation`'s output (``depth`` (H, W)
            metres, ``mask`` (H, W) bool, ``view_matrix``, ``projection_matrix``).
        centroid: (3,) world metres, the grid's centre (the visible centroid).
        frame: (3, 3) the object frame's axes (columns x, y, z) in the world.
        table_z: The table top's height in the world, metres. Defaults to 0.

    Returns:
        (64, 64, 3) float32: height above the table (metres), object, seen.
    """
    depth, mask = observation["depth"], observation["mask"]
    view, projection = observation["view_matrix"], observation["projection_matrix"]
    out = np.zeros((HEIGHTMAP_SIZE, HEIGHTMAP_SIZE, 3), dtype=np.float32)
    rows, cols, heights = _cells(backproject_depth(depth, view, projection), centroid, frame)
    out[rows, cols, 2] = 1.0
    top = np.full((HEIGHTMAP_SIZE, HEIGHTMAP_SIZE), -np.inf)
    np.maximum.at(top, (rows, cols), heights - table_z)
    out[:, :, 0] = np.where(np.isfinite(top), np.clip(top, 0.0, HEIGHT_MAX_M), 0.0)
    rows, cols, _ = _cells(backproject_depth(depth, view, projection, mask), centroid, frame)
    out[rows, cols, 1] = 1.0
    return out


def _cells(
    points: np.ndarray, centroid: np.ndarray, frame: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid cells (rows, columns) of the world points inside the window, and their heights."""
    local = (points - centroid) @ frame
    cells = np.floor(cell_of(local[:, :2])).astype(np.int64)
    inside = np.all((cells >= 0) & (cells < HEIGHTMAP_SIZE), axis=1)
    return cells[inside, 0], cells[inside, 1], local[inside, 2] + centroid[2]
