"""The cluttered world: a table, several objects and the gripper in one pybullet connection.

Part of `grasp_env.sim` (the pybullet boundary). `ClutterWorld` is a `World` whose trials see
every object: the pre-grasp collision check tests the open gripper against all of them and the
table, the fingers hold whichever object they close on, and the lift is measured on the object
the fingers touch. Between attempts the scene is not restored: what an attempt disturbed stays
where it came to rest (`settle_after_attempt`).

Scenes are built here from poses the caller draws (`grasp_env.envs.clutter_v0` draws them from
the episode's generator): `load_objects` puts the objects at their poses, `drop_into_box` lets a
pile fall inside four temporary walls around the workspace and removes them, and `settle` waits
(for a bounded simulated time) until every object rests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pybullet

from grasp_env.sim.world import World

__all__ = ["ClutterWorld", "BOX_WALL_HEIGHT", "BOX_WALL_THICKNESS"]

BOX_WALL_HEIGHT = 0.30  # metres: the pile's box is this tall (objects drop from inside it)
BOX_WALL_THICKNESS = 0.02  # metres
_PARKED_WALL = (0.0, 0.0, -20.0)  # far below the table plane, out of every camera's view


class ClutterWorld(World):
    """A table, any number of objects and a free-floating gripper (see `World` for the args).

    Objects are addressed by their body ids (`objects`, in the order they were loaded); the
    env maps them to its own stable scene ids. `object_id` is unused (None).
    """

    def _build_scene(self) -> None:
        super()._build_scene()
        self._objects: list[int] = []
        self._walls: list[int] = []
        self._wall_half_side: float | None = None
        self._used = False  # objects were loaded since the scene was built

    # -- the objects ------------------------------------------------------------------------
    @property
    def objects(self) -> tuple[int, ...]:
        """Body ids of the objects in the world, in loading order."""
        return tuple(self._objects)

    def load_objects(
        self,
        urdf_paths: Sequence[str],
        positions: Sequence[Sequence[float]],
        quaternions: Sequence[Sequence[float]],
    ) -> list[int]:
        """Replace every object by new ones, each with its frame at a pose.

        A world that held objects before is rebuilt first (`rebuild`): every scene then starts
        in a fresh simulation, its bodies created in the same order with the same ids, so what
        a scene does depends on its poses alone, not on the scenes before it (the pile's
        walls, the ids of bodies removed, the contact caches they left).

        Args:
            urdf_paths: One URDF per object.
            positions: (N, 3) where each object frame's origin goes, world, metres.
            quaternions: (N, 4) object orientations, xyzw.

        Returns:
            The N new body ids, in order.
        """
        self._require_open()
        if self._used:
            self.rebuild()
        self._used = True
        for path, position, quaternion in zip(urdf_paths, positions, quaternions, strict=True):
            body = self._bodies.create(path, tuple(position), tuple(quaternion))
            self._objects.append(body)
        return list(self._objects)

    def remove_objects(self, bodies: Sequence[int]) -> None:
        """Take some objects out of the world (the rest stay where they are).

        The saved state trials start from is dropped: `settle` saves a new one.
        """
        self._require_open()
        for body in bodies:
            if body not in self._objects:
                raise ValueError(f"body {body} is not an object of this world: {self._objects}")
            self._p.removeBody(body)
            self._objects.remove(body)
        self._drop_snapshot()

    def object_coms(self) -> np.ndarray:
        """(N, 3) centre of mass of every object, in `objects` order, world, metres."""
        if not self._objects:
            return np.zeros((0, 3))
        return np.array([self._base_pose(body)[0] for body in self._objects], dtype=np.float64)

    def object_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every object's frame: positions (N, 3) metres and quaternions (N, 4) xyzw, world."""
        positions, quaternions = [], []
        for body in self._objects:
            com, quat = self._base_pose(body)
            offset = np.asarray(self._p.getDynamicsInfo(body, -1)[3], dtype=np.float64)
            rot = np.asarray(self._p.getMatrixFromQuaternion(quat)).reshape(3, 3)
            positions.append(np.asarray(com) - rot @ offset)
            quaternions.append(quat)
        return np.reshape(positions, (-1, 3)), np.reshape(quaternions, (-1, 4)).astype(np.float64)

    def settle(self, *args: float, **kwargs: float) -> bool:
        """Let every object come to rest, then save the state trials start from.

        As `World.settle` (same arguments), waiting for all objects; also records each one's
        resting height (`rest_heights`). True if all came to rest on the table.
        """
        at_rest = super().settle(*args, **kwargs)
        self._rest_heights = self.object_coms()[:, 2].copy()
        return at_rest

    def rest_heights(self) -> np.ndarray:
        """(N,) every object's centre-of-mass height at the last `settle`, metres."""
        if self._snapshot is None:
            raise RuntimeError("no settled scene: call settle() first")
        return self._rest_heights.copy()

    def _object_bodies(self) -> list[int]:
        return list(self._objects)

    def _require_object(self) -> None:
        self._require_open()
        if not self._objects:
            raise RuntimeError("no object in the world: call load_objects() first")

    # -- the pile's box ---------------------------------------------------------------------
    def drop_into_box(
        self, half_side: float, max_time: float = 1.0, still_speed: float = 0.02
    ) -> bool:
        """Let the objects fall inside four walls around the workspace, then take the walls away.

        The walls stand on the table around the square |x|, |y| <= `half_side`, `BOX_WALL_HEIGHT`
        tall. The fall is simulated until every object moves slower than `still_speed` (checked
        every 4 steps) or `max_time` has passed, whichever comes first, so a pile never takes
        more than `max_time` of simulated time here. Call `settle` afterwards.

        Args:
            half_side: Half the inner side of the box, metres.
            max_time: Longest simulated fall, seconds.
            still_speed: Every object's linear speed below this (m/s) ends the fall early.

        Returns:
            True if the objects came (nearly) to rest within `max_time`.
        """
        self._require_object()
        self._set_physics(self.protocol)
        self.gripper.park()
        self._place_walls(half_side)
        calm = False
        for k in range(max(1, int(round(max_time / self.protocol.time_step)))):
            self._step()
            if (k + 1) % 4 == 0 and k > 8:
                speeds = [math.hypot(*self._base_velocity(body)[0]) for body in self._objects]
                if max(speeds) < still_speed:
                    calm = True
                    break
        self._park_walls()
        return calm

    def _place_walls(self, half_side: float) -> None:
        if self._wall_half_side != half_side or not self._walls:
            self._make_walls(half_side)
        t, h = BOX_WALL_THICKNESS, BOX_WALL_HEIGHT
        offset = half_side + t / 2.0
        centres = ((offset, 0.0), (-offset, 0.0), (0.0, offset), (0.0, -offset))
        for wall, (x, y) in zip(self._walls, centres, strict=True):
            self._p.resetBasePositionAndOrientation(wall, [x, y, h / 2.0], [0, 0, 0, 1])

    def _park_walls(self) -> None:
        for wall in self._walls:
            self._p.resetBasePositionAndOrientation(wall, list(_PARKED_WALL), [0, 0, 0, 1])

    def _make_walls(self, half_side: float) -> None:
        for wall in self._walls:
            self._p.removeBody(wall)
        t, h = BOX_WALL_THICKNESS, BOX_WALL_HEIGHT
        long_side = half_side + t
        walls = []
        for half in ((t / 2.0, long_side, h / 2.0), (long_side, t / 2.0, h / 2.0)):
            shape = self._p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=list(half))
            for _ in range(2):
                walls.append(self._p.createMultiBody(0.0, shape, -1, list(_PARKED_WALL)))
        # order: +x, -x (thin in x), +y, -y (thin in y)
        self._walls = walls
        self._wall_half_side = half_side

    # -- the trial --------------------------------------------------------------------------
    def finger_contacts(self) -> tuple[int, int]:
        """Contact points between (left finger, any object) and (right finger, any object)."""
        objects = set(self._objects)
        body = self.gripper.body
        counts = []
        for finger in (0, 1):
            points = self._contacts(bodyA=body, linkIndexA=finger)
            counts.append(sum(1 for point in points if point[2] in objects))
        return counts[0], counts[1]

    def touched_objects(self) -> list[int]:
        """The objects either finger touches now, in `objects` order."""
        body = self.gripper.body
        touched = {point[2] for point in self._contacts(bodyA=body) if point[3] in (0, 1)}
        return [obj for obj in self._objects if obj in touched]

    def lift_start(self) -> np.ndarray:
        """(N,) every object's centre-of-mass height before a trial, metres."""
        return self.object_coms()[:, 2].copy()

    def lift_since(self, start: np.ndarray) -> float:
        """How far the object the fingers touch rose since `lift_start`, metres.

        With several touched objects, the one that rose most; with none, the largest rise of
        any object (0 for an empty world).
        """
        rises = self.object_coms()[:, 2] - start
        if rises.size == 0:
            return 0.0
        touched = set(self.touched_objects())
        held = [rise for body, rise in zip(self._objects, rises, strict=True) if body in touched]
        return float(max(held) if held else rises.max())

    def object_com(self) -> tuple[float, float, float]:
        """The centre of mass of the object the fingers touch (that rose most), else the first."""
        self._require_object()
        touched = self.touched_objects()
        if not touched:
            return self._base_pose(self._objects[0])[0]
        coms = {body: self._base_pose(body)[0] for body in touched}
        return max(coms.values(), key=lambda com: com[2])
