"""The simulated world: one pybullet connection holding a table, one object and the gripper.

`grasp_env.sim` is the only package that imports pybullet. A `World` owns its own
`BulletClient` (never the module-level client), so any number of worlds live side by side in
one process. Trials are made independent of history by settling the object once, saving the
physics state, and restoring it before every trial (bit-identical to a fresh world,
``docs/physics_notes.md``).

Memory stays flat over any number of episodes: every object body pybullet creates leaves memory
behind that only `resetSimulation` frees (`grasp_env.sim.bodies`), so a world rebuilds its scene
(`World.rebuild`: reset the simulation, table, gripper) once that memory would pass
`rebuild_budget_bytes`. A rebuilt world is a fresh world, and a fresh body in a fresh world is
what every episode gets anyway, so results do not depend on when rebuilds happen.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import os
import sys
from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from grasp_env.gripper import GripperConfig
from grasp_env.sim import rollout
from grasp_env.sim.bodies import BodyFactory
from grasp_env.sim.display import require_display
from grasp_env.sim.gripper import Gripper
from grasp_env.trial import FAST, TrialProtocol, TrialResult, get_protocol
from grasp_env.validation import positive_int

__all__ = ["World", "ObjectState", "RENDERER_FLAGS", "REBUILD_BUDGET_BYTES"]

RENDERER_FLAGS = {"tiny": pybullet.ER_TINY_RENDERER, "egl": pybullet.ER_BULLET_HARDWARE_OPENGL}
TABLE_HALF_EXTENT = 0.6  # metres; the table top is the square |x|, |y| <= this at z = 0
TABLE_FRICTION = 0.6
# Unfreed body memory (estimated, `grasp_env.sim.bodies`) after which the scene is rebuilt: about
# 80 average objects. Rebuilding costs ~20 ms, plus ~2 ms per object for re-reading its meshes.
REBUILD_BUDGET_BYTES = 4 * 2**20


@contextlib.contextmanager
def _silenced_stdout():
    """Send what C code writes to file descriptor 1 to /dev/null for a moment.

    Keeps a program's stdout clean (a benchmark's JSON, a CLI's table). Does nothing when
    stdout has no file descriptor (some notebooks).
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _held_still(pose, anchor, position_tolerance: float, angle_tolerance: float) -> bool:
    """Whether a (position, quaternion) pose lies within the tolerances of an anchor pose."""
    (pos, quat), (anchor_pos, anchor_quat) = pose, anchor
    moved = math.dist(pos, anchor_pos)
    dot = abs(sum(a * b for a, b in zip(quat, anchor_quat, strict=True)))
    turned = 2.0 * math.acos(min(1.0, dot))
    return moved < position_tolerance and turned < angle_tolerance


def _on_table(com) -> bool:
    """Whether a centre of mass lies above the table top and within its edges."""
    return com[2] > 0.0 and max(abs(com[0]), abs(com[1])) < TABLE_HALF_EXTENT


@dataclass(frozen=True)
class ObjectState:
    """Where the object is.

    Attributes:
        position: (3,) origin of the object frame in the world, metres.
        quaternion: (4,) orientation of the object frame, xyzw.
        com: (3,) centre of mass in the world, metres.
    """

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    com: tuple[float, float, float]


class World:
    """A table, one object and a free-floating gripper in their own pybullet connection.

    Args:
        protocol: The default trial protocol (its time step and solver iterations are set on
            the connection when a trial runs).
        gripper: The gripper's configuration. Defaults to `GripperConfig()`.
        gui: Open pybullet's GUI instead of a headless (DIRECT) connection.
        renderer: "tiny" (CPU TinyRenderer, always available) or "egl" (pybullet's EGL plugin,
            GPU-accelerated where a GPU and its EGL driver exist). The EGL plugin only draws
            bodies created after it is loaded, so it is loaded here, before anything else.
        rebuild_budget_bytes: Rebuild the scene (`rebuild`) when loading the next object would
            leave more than this much unfreed pybullet memory, bytes. Defaults to
            `REBUILD_BUDGET_BYTES` (4 MiB).

    Raises:
        TypeError: `gripper` is not a `GripperConfig`.
        DisplayUnavailableError: `gui=True` without a usable display (checked before pybullet
            is asked for a window: its GUI connect hangs without one).
    """

    def __init__(
        self,
        protocol: str | TrialProtocol = FAST,
        gripper: GripperConfig | None = None,
        gui: bool = False,
        renderer: str = "tiny",
        rebuild_budget_bytes: int = REBUILD_BUDGET_BYTES,
    ) -> None:
        if renderer not in RENDERER_FLAGS:
            raise ValueError(
                f"unknown renderer {renderer!r}; expected one of {sorted(RENDERER_FLAGS)}"
            )
        rebuild_budget_bytes = positive_int("rebuild_budget_bytes", rebuild_budget_bytes, 0)
        if gripper is not None and not isinstance(gripper, GripperConfig):
            raise TypeError(f"gripper must be a GripperConfig, got {type(gripper).__name__}")
        self.protocol = get_protocol(protocol)
        self.renderer = renderer
        self.rebuild_budget_bytes = rebuild_budget_bytes
        self.rebuilds = 0
        self._closed = True  # until connected, so close() and __del__ have nothing to do
        if gui:
            require_display(
                "World(gui=True) opens pybullet's GUI window",
                instead="use World(gui=False) (headless; World.render() still draws images)",
            )
        with _silenced_stdout():  # the C library prints "argv[0]=" on connect
            self._p = BulletClient(pybullet.GUI if gui else pybullet.DIRECT)
        cid = self._p._client
        self._step = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._contacts = functools.partial(pybullet.getContactPoints, physicsClientId=cid)
        self._closest = functools.partial(pybullet.getClosestPoints, physicsClientId=cid)
        self._base_pose = functools.partial(
            pybullet.getBasePositionAndOrientation, physicsClientId=cid
        )
        self._base_velocity = functools.partial(pybullet.getBaseVelocity, physicsClientId=cid)
        self._closed = False
        self._egl_plugin: int | None = None
        if renderer == "egl":
            self._load_egl()
        self._gripper_config = gripper or GripperConfig()
        self._bodies = BodyFactory(self._p)
        self.object_id: int | None = None
        self._object_inertial_offset = np.zeros(3)
        self._snapshot: int | None = None
        self._build_scene()

    # -- setup ------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        """Physics parameters, gravity, table and gripper in the (empty) connection."""
        self._physics_key: tuple[float, int] | None = None
        self._set_physics(self.protocol)
        self._p.setGravity(0.0, 0.0, -9.81)
        self.table = self._make_table()
        self.gripper = Gripper(self._p, self._gripper_config)

    def rebuild(self) -> None:
        """Start the scene afresh: reset the simulation, then recreate the table and gripper.

        Frees what bodies created since the last rebuild left behind (`grasp_env.sim.bodies`)
        and removes the current object; `load_object` calls this itself when the unfreed
        memory would pass `rebuild_budget_bytes`. Body ids start again from the beginning, so
        do not keep ids across a rebuild (`object_id`, `table` and `gripper` are replaced).
        """
        self._require_open()
        self._p.resetSimulation()
        self._bodies.forget_shapes()
        self.object_id = None
        self._snapshot = None
        self._build_scene()
        self.rebuilds += 1

    @property
    def unfreed_bytes(self) -> int:
        """Estimated pybullet memory held by bodies created since the last rebuild, bytes."""
        return self._bodies.unfreed_bytes

    def _set_physics(self, protocol: TrialProtocol) -> None:
        key = (protocol.time_step, int(protocol.solver_iterations))
        if key == self._physics_key:
            return
        self._p.setPhysicsEngineParameter(
            fixedTimeStep=protocol.time_step,
            numSolverIterations=int(protocol.solver_iterations),
            deterministicOverlappingPairs=1,
            numSubSteps=0,
        )
        self._physics_key = key

    def _make_table(self) -> int:
        p = self._p
        collision = p.createCollisionShape(pybullet.GEOM_PLANE)
        visual = p.createVisualShape(
            pybullet.GEOM_BOX,
            halfExtents=[TABLE_HALF_EXTENT, TABLE_HALF_EXTENT, 0.005],
            visualFramePosition=[0, 0, -0.005],
            rgbaColor=[0.78, 0.7, 0.58, 1.0],
        )
        body = p.createMultiBody(0.0, collision, visual, [0, 0, 0])
        p.changeDynamics(body, -1, lateralFriction=TABLE_FRICTION)
        return body

    # -- the object -------------------------------------------------------------------------
    def load_object(
        self,
        urdf_path: str,
        position: tuple[float, float, float],
        quaternion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
    ) -> int:
        """Replace the current object by the one in `urdf_path`, placed with its frame at a pose.

        Args:
            urdf_path: Path of the object's URDF.
            position: (3,) where the object frame's origin goes, world, metres.
            quaternion: (4,) object orientation, xyzw.

        A new body is created every time: reusing a loaded body through saveState /
        restoreState left contact caches behind that changed the settled pose in the 5th
        decimal, and a seed must mean the same scene whatever came before. The meshes are
        parsed once per connection (`grasp_env.sim.bodies`), so this costs well under 1 ms;
        every so often the scene is rebuilt first to free what old bodies left (`rebuild`).

        Returns:
            The pybullet body id.
        """
        self._require_open()
        self.remove_object()
        held = self._bodies.unfreed_bytes
        if held and held + self._bodies.unfreed_bytes_of(urdf_path) > self.rebuild_budget_bytes:
            self.rebuild()
        body = self._bodies.create(urdf_path, tuple(position), tuple(quaternion))
        self.object_id = body
        self._object_inertial_offset = np.asarray(
            self._p.getDynamicsInfo(body, -1)[3], dtype=np.float64
        )
        return body

    def remove_object(self) -> None:
        """Take the current object out of the world (no-op without one)."""
        if self.object_id is not None:
            self._p.removeBody(self.object_id)
            self.object_id = None
        self._drop_snapshot()

    def _drop_snapshot(self) -> None:
        if self._snapshot is not None:
            self._p.removeState(self._snapshot)
            self._snapshot = None

    def object_state(self) -> ObjectState:
        """The current pose of the object frame and its centre of mass."""
        self._require_object()
        com, quat = self._base_pose(self.object_id)
        rot = np.asarray(self._p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        origin = np.asarray(com) - rot @ self._object_inertial_offset
        return ObjectState(tuple(origin.tolist()), tuple(quat), tuple(com))

    def settle(
        self,
        max_time: float = 1.5,
        window: float = 0.1,
        position_tolerance: float = 1e-4,
        angle_tolerance: float = 1e-3,
    ) -> bool:
        """Let the object come to rest on the table, then save the state trials start from.

        At rest means it moved less than the tolerances over `window` seconds. Displacement,
        not velocity, is tested: a resting contact can report a small steady solver velocity
        (a mug measured 3e-3 rad/s) while its pose changes by less than a micrometre.

        Args:
            max_time: Longest simulated time to wait, seconds.
            window: The span over which the pose must hold still, seconds.
            position_tolerance: Largest centre-of-mass movement over the window, metres.
            angle_tolerance: Largest rotation over the window, radians.

        Returns:
            True if the object came to rest on the table within `max_time`.
        """
        self._require_object()
        self._set_physics(self.protocol)
        self.gripper.park()
        bodies = self._object_bodies()
        dt = self.protocol.time_step
        every = 4  # steps between checks: a check costs more Python than a resting step
        quiet_needed = max(1, int(round(window / (dt * every))))
        quiet = 0
        at_rest = False
        anchors = [self._base_pose(body) for body in bodies]
        for k in range(max(1, int(round(max_time / dt)))):
            self._step()
            if (k + 1) % every:
                continue
            poses = [self._base_pose(body) for body in bodies]
            if all(
                _held_still(pose, anchor, position_tolerance, angle_tolerance)
                for pose, anchor in zip(poses, anchors, strict=True)
            ):
                quiet += 1
                if quiet >= quiet_needed:
                    at_rest = True
                    break
            else:
                quiet = 0
                anchors = poses
        on_table = all(_on_table(self._base_pose(body)[0]) for body in bodies)
        self._drop_snapshot()
        self._snapshot = self._p.saveState()
        return at_rest and on_table

    def _object_bodies(self) -> list[int]:
        """The bodies `settle` waits for and trials must not collide with: the object."""
        return [self.object_id]

    def restore(self) -> None:
        """Return the world to the state saved by the last `settle` (object at rest)."""
        self._require_open()
        if self._snapshot is None:
            raise RuntimeError("World.restore() needs a settled object: call settle() first")
        self._p.restoreState(self._snapshot)

    def _require_open(self) -> None:
        if self._closed:
            raise RuntimeError("this World is closed (close() was called); create a new World")

    def _require_object(self) -> None:
        self._require_open()
        if self.object_id is None:
            raise RuntimeError("no object in the world: call load_object() first")

    # -- the grasp trial --------------------------------------------------------------------
    def pregrasp_distance(self) -> float:
        """Smallest signed distance between the gripper and the object or table, metres."""
        best = math.inf
        for other in (*self._object_bodies(), self.table):
            for point in self._closest(self.gripper.body, other, 0.002):
                best = min(best, point[8])
        return best

    def preshape(
        self, position: np.ndarray, quaternion: np.ndarray, protocol: TrialProtocol | None = None
    ) -> tuple[float | None, float]:
        """The widest opening at which the open gripper fits the scene at a pose.

        Searches from the full opening down in `protocol.preshape_step` steps; an opening fits
        if the gripper at the pose, and backed off along its approach axis by half and all of
        `protocol.approach_clearance`, touches neither object nor table (penetration under
        `collision_tolerance`). Leaves the gripper teleported at the last pose checked.

        Args:
            position: (3,) gripper position, world, metres.
            quaternion: (4,) xyzw.
            protocol: Defaults to the world's protocol.

        Returns:
            (opening, distance): the opening in metres, or None if none fits; and the signed
            distance to the scene at the pose with the full opening, metres.
        """
        proto = self.protocol if protocol is None else protocol
        gripper = self.gripper
        position = np.asarray(position, dtype=np.float64)
        quaternion = np.asarray(quaternion, dtype=np.float64)
        rot = np.asarray(self._p.getMatrixFromQuaternion(list(quaternion))).reshape(3, 3)
        approach = rot[:, 2]
        backoffs = (0.0, 0.5 * proto.approach_clearance, proto.approach_clearance)
        if proto.approach_clearance <= 0:
            backoffs = (0.0,)
        tol = proto.collision_tolerance
        opening = gripper.config.max_opening
        full_distance = None
        while opening >= proto.min_preshape - 1e-9:
            fits = True
            for back in backoffs:
                gripper.teleport(position - back * approach, quaternion, opening)
                distance = self.pregrasp_distance()
                if full_distance is None:
                    full_distance = distance
                if distance < -tol:
                    fits = False
                    break
            if fits:
                return opening, full_distance
            opening -= proto.preshape_step
        return None, full_distance

    def pregrasp_collides(
        self, position: np.ndarray, quaternion: np.ndarray, protocol: TrialProtocol | None = None
    ) -> bool:
        """Whether a trial at this pose would end in `collision` (no opening fits).

        A geometric query on the settled scene (no dynamics); the world is left as it was.

        Args:
            position: (3,) gripper position, world, metres.
            quaternion: (4,) xyzw.
            protocol: Defaults to the world's protocol.

        Returns:
            True if the open gripper cannot be put at the pose at any opening.
        """
        self.restore()
        opening, _ = self.preshape(position, quaternion, protocol)
        self.restore()
        return opening is None

    def finger_contacts(self) -> tuple[int, int]:
        """Contact points between (left finger, object) and (right finger, object)."""
        body, obj = self.gripper.body, self.object_id
        left = len(self._contacts(body, obj, 0, -1))
        right = len(self._contacts(body, obj, 1, -1))
        return left, right

    def step(self) -> None:
        """Advance the physics by one time step."""
        self._step()

    def object_com(self) -> tuple[float, float, float]:
        """The object's centre of mass, world, metres."""
        return self._base_pose(self.object_id)[0]

    def lift_start(self) -> float:
        """The object's centre-of-mass height before a trial, metres (for `lift_since`)."""
        return self.object_com()[2]

    def lift_since(self, start: float) -> float:
        """How far the object's centre of mass rose since `lift_start` returned `start`, metres."""
        return self.object_com()[2] - start

    def run_trial(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        protocol: str | TrialProtocol | None = None,
    ) -> TrialResult:
        """Attempt one grasp from the settled state (see `grasp_env.sim.rollout`).

        Args:
            position: (3,) pre-grasp position of the gripper frame (between the pads), world,
                metres.
            quaternion: (4,) pre-grasp orientation, xyzw, world frame.
            protocol: Overrides the world's protocol for this trial.

        Returns:
            The outcome and its measurements.
        """
        self._require_open()
        proto = self.protocol if protocol is None else get_protocol(protocol)
        self._set_physics(proto)
        self.restore()
        return rollout.run_trial(
            self,
            np.asarray(position, dtype=np.float64),
            np.asarray(quaternion, dtype=np.float64),
            proto,
        )

    # -- rendering --------------------------------------------------------------------------
    def render(
        self,
        view_matrix: np.ndarray,
        projection_matrix: np.ndarray,
        width: int,
        height: int,
        renderer: str | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render the scene through a camera.

        Args:
            view_matrix: (16,) pybullet/OpenGL view matrix, column-major.
            projection_matrix: (16,) pybullet/OpenGL projection matrix, column-major.
            width: Image width, pixels.
            height: Image height, pixels.
            renderer: "tiny" or "egl"; defaults to the world's. "egl" needs a world created
                with `renderer="egl"`.

        Returns:
            rgb (H, W, 3) uint8, zbuffer (H, W) float32 in [0, 1] (non-linear OpenGL depth), and
            segmentation (H, W) int32 holding the body id under each pixel (-1: background).
        """
        self._require_open()
        renderer = self.renderer if renderer is None else renderer
        if renderer not in RENDERER_FLAGS:
            raise ValueError(
                f"unknown renderer {renderer!r}; expected one of {sorted(RENDERER_FLAGS)}"
            )
        if renderer == "egl" and self._egl_plugin is None:
            raise ValueError("renderer='egl' needs a World created with renderer='egl'")
        _, _, rgba, zbuffer, seg = self._p.getCameraImage(
            int(width),
            int(height),
            viewMatrix=[float(v) for v in view_matrix],
            projectionMatrix=[float(v) for v in projection_matrix],
            renderer=RENDERER_FLAGS[renderer],
            shadow=0,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        zbuffer = np.asarray(zbuffer, dtype=np.float32).reshape(height, width)
        seg = np.asarray(seg, dtype=np.int32).reshape(height, width)
        return np.ascontiguousarray(rgba[..., :3]), zbuffer, seg

    def _load_egl(self) -> None:
        if self._egl_plugin is not None:
            return
        # The plugin ships in the pybullet wheel as the extension module `eglRenderer`.
        # (pkgutil.get_loader, pybullet's own recipe, is deprecated since Python 3.12.)
        spec = importlib.util.find_spec("eglRenderer")
        path = spec.origin if spec is not None else None
        with _silenced_stdout():  # the plugin reports its GL vendor on stdout
            plugin = self._p.loadPlugin(path, "_eglRendererPlugin") if path else -1
        if plugin < 0:
            raise RuntimeError(
                "renderer='egl' needs pybullet's EGL plugin and a GPU with EGL drivers; "
                "it could not be loaded here. Use renderer='tiny' (the CPU TinyRenderer)."
            )
        self._egl_plugin = plugin

    # -- lifetime ---------------------------------------------------------------------------
    @property
    def client(self) -> BulletClient:
        """The connection (for inspection; other modules must not call pybullet through it)."""
        return self._p

    @property
    def closed(self) -> bool:
        """Whether `close` was called (a closed world refuses every simulation call)."""
        return self._closed

    def close(self) -> None:
        """Disconnect; calling it again is a no-op."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        try:
            if self._egl_plugin is not None:
                self._p.unloadPlugin(self._egl_plugin)
            self._p.disconnect()
        except pybullet.error:
            pass

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self.close()
        except Exception:
            pass
