"""The simulated gripper: a free-floating one-degree-of-freedom parallel-jaw hand.

This module lives inside `grasp_env.sim`, the only package that talks to pybullet. It turns the
gripper's geometry (`grasp_env.gripper.GripperConfig`, plain data) into a URDF, and owns how the
gripper is loaded, posed, opened, closed and moved.

The gripper frame: origin between the finger pads, +z the approach direction (from the
palm towards the object), +y the closing direction. The palm sits behind the pads (at negative z),
the two fingers slide along y on prismatic joints coupled by a gear constraint, so they always
close symmetrically about the origin.
"""

from __future__ import annotations

import functools
import os
import tempfile

import numpy as np
import pybullet

from grasp_env.gripper import GripperConfig

# GripperConfig is re-exported for code written before it moved to grasp_env.gripper.
__all__ = ["GripperConfig", "Gripper", "gripper_urdf"]


def _box(size: tuple[float, float, float], xyz: tuple[float, float, float], rgba: str) -> str:
    sx, sy, sz = size
    x, y, z = xyz
    geometry = f'<geometry><box size="{sx:.6f} {sy:.6f} {sz:.6f}"/></geometry>'
    origin = f'<origin xyz="{x:.6f} {y:.6f} {z:.6f}" rpy="0 0 0"/>'
    return (
        f'<visual>{origin}{geometry}<material name="m"><color rgba="{rgba}"/></material>'
        f"</visual><collision>{origin}{geometry}</collision>"
    )


def _inertia(mass: float, size: tuple[float, float, float]) -> str:
    sx, sy, sz = size
    ixx = mass * (sy**2 + sz**2) / 12.0
    iyy = mass * (sx**2 + sz**2) / 12.0
    izz = mass * (sx**2 + sy**2) / 12.0
    return (
        f'<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{mass:.6f}"/>'
        f'<inertia ixx="{ixx:.3e}" iyy="{iyy:.3e}" izz="{izz:.3e}" ixy="0" ixz="0" iyz="0"/>'
        "</inertial>"
    )


def gripper_urdf(config: GripperConfig) -> str:
    """Write the gripper as URDF text.

    The base link's frame *is* the gripper frame, and its inertial origin is put there too:
    pybullet's base-pose calls act on the inertial frame, so with the two frames equal a pose set
    on the base is exactly the gripper pose (``docs/physics_notes.md``). The palm is carried by a
    stiff constraint, so where its centre of mass sits does not change the grasp.

    Args:
        config: The gripper's geometry and masses.

    Returns:
        The URDF document as a string.
    """
    c = config
    half = c.stroke
    palm_size = (c.palm_width, c.max_opening + 2 * c.finger_thickness + 0.004, c.palm_depth)
    palm_z = c.palm_face_z - c.palm_depth / 2.0
    finger_size = (c.finger_width, c.finger_thickness, c.finger_length)
    finger_links = []
    for side, sign in (("left", -1.0), ("right", 1.0)):
        # Joint position 0 is fully open; the joint axis points inwards, so +q closes.
        y_open = sign * (half + c.finger_thickness / 2.0)
        finger_links.append(
            f'<link name="{side}_finger">{_inertia(c.finger_mass, finger_size)}'
            f"{_box(finger_size, (0.0, 0.0, 0.0), '0.25 0.25 0.28 1')}</link>"
            f'<joint name="{side}_joint" type="prismatic"><parent link="palm"/>'
            f'<child link="{side}_finger"/><origin xyz="0 {y_open:.6f} 0" rpy="0 0 0"/>'
            f'<axis xyz="0 {-sign:.1f} 0"/>'
            f'<limit lower="0" upper="{half:.6f}" effort="{c.grip_force:.3f}" velocity="1.0"/>'
            "</joint>"
        )
    return (
        '<?xml version="1.0"?><robot name="vrgrasp_gripper">'
        f'<link name="palm">{_inertia(c.palm_mass, palm_size)}'
        f"{_box(palm_size, (0.0, 0.0, palm_z), '0.55 0.57 0.6 1')}</link>"
        + "".join(finger_links)
        + "</robot>"
    )


class Gripper:
    """A loaded gripper in one pybullet connection.

    Args:
        client: The connection's `BulletClient`.
        config: Geometry and actuation.
        park_position: Where the gripper waits between trials (world frame, metres), far from
            the table so it never touches anything there.
    """

    def __init__(
        self,
        client,
        config: GripperConfig,
        park_position: tuple[float, float, float] = (0.0, 0.0, 2.0),
    ) -> None:
        self.config = config
        self._p = client
        self.park_position = tuple(park_position)
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="vrgrasp_gripper_")
        try:
            with os.fdopen(fd, "w") as handle:
                handle.write(gripper_urdf(config))
            self.body = client.loadURDF(path, self.park_position, useFixedBase=False)
        finally:
            os.unlink(path)
        self.finger_joints = (0, 1)
        cid = client._client
        self._set_motors = functools.partial(
            pybullet.setJointMotorControlArray, physicsClientId=cid
        )
        self._joint_states = functools.partial(pybullet.getJointStates, physicsClientId=cid)
        for link in (-1, 0, 1):
            client.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0)
        for link in self.finger_joints:
            client.changeDynamics(
                self.body,
                link,
                lateralFriction=config.pad_friction,
                spinningFriction=config.pad_spinning_friction,
                rollingFriction=0.0,
                frictionAnchor=True,
            )
        # Keep the fingers symmetric: q_left == q_right through a gear constraint.
        self._gear = client.createConstraint(
            self.body, 0, self.body, 1, pybullet.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0]
        )
        client.changeConstraint(self._gear, gearRatio=-1, erp=0.2, maxForce=200)
        self._carrier = client.createConstraint(
            self.body, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], self.park_position
        )
        client.changeConstraint(self._carrier, maxForce=config.hold_force)
        # Release the default velocity motors pybullet attaches to every joint.
        self._set_motors(
            self.body,
            self.finger_joints,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=[0, 0],
            forces=[0, 0],
        )

    # -- posing -----------------------------------------------------------------------------
    def teleport(self, position: np.ndarray, quaternion: np.ndarray, opening: float) -> None:
        """Put the gripper at a pose with its fingers at an opening, at rest, instantly.

        Args:
            position: (3,) gripper-frame origin in the world, metres.
            quaternion: (4,) orientation, xyzw.
            opening: Distance between the pads, metres, clipped to [0, max_opening].
        """
        p = self._p
        q = float(np.clip((self.config.max_opening - opening) / 2.0, 0.0, self.config.stroke))
        p.resetBasePositionAndOrientation(self.body, list(position), list(quaternion))
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        for joint in self.finger_joints:
            p.resetJointState(self.body, joint, q, 0.0)
        self.move_to(position, quaternion)

    def move_to(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Set where the carrying constraint pulls the palm (takes effect over the next steps)."""
        self._p.changeConstraint(
            self._carrier,
            jointChildPivot=list(position),
            jointChildFrameOrientation=list(quaternion),
            maxForce=self.config.hold_force,
        )

    def park(self) -> None:
        """Move the gripper out of the way, open."""
        self.teleport(np.asarray(self.park_position), np.array([0.0, 0.0, 0.0, 1.0]), 1.0)

    # -- fingers ----------------------------------------------------------------------------
    def drive_fingers(self, velocity: float, force: float | None = None) -> None:
        """Drive both fingers at a joint velocity (m/s, positive closes) under a force limit."""
        force = self.config.grip_force if force is None else force
        self._set_motors(
            self.body,
            self.finger_joints,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=[velocity, velocity],
            forces=[force, force],
        )

    def finger_positions(self) -> tuple[float, float]:
        """Joint positions of the two fingers, metres from fully open."""
        states = self._joint_states(self.body, self.finger_joints)
        return states[0][0], states[1][0]

    def finger_speeds(self) -> tuple[float, float]:
        """Joint velocities of the two fingers, m/s (positive is closing)."""
        states = self._joint_states(self.body, self.finger_joints)
        return states[0][1], states[1][1]

    def opening(self) -> float:
        """Current distance between the pads, metres."""
        q_left, q_right = self.finger_positions()
        return self.config.max_opening - q_left - q_right
