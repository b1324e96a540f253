"""The grasp trial's motion: pre-shape, close, lift, shake, hold, judge.

Part of `grasp_env.sim` (the pybullet boundary), split from `world.py` so each reads at once.
`World.run_trial` restores the settled state and calls `run_trial` here; the protocol (time
step, phases, early exits) comes from `grasp_env.trial`. This module sits below the world:
it never imports `world.py` (no import cycle) and needs of the world only what `TrialScene`
lists, which `World` provides.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from grasp_env.sim.gripper import Gripper
from grasp_env.trial import TrialProtocol, TrialResult, lift_profile, shake_offset

__all__ = ["TrialScene", "run_trial"]


class TrialScene(Protocol):
    """What a trial needs of the scene it runs in (`grasp_env.sim.World` is one)."""

    gripper: Gripper

    def object_com(self) -> tuple[float, float, float]:
        """The centre of mass of the object the trial is about, world, metres."""

    def lift_start(self) -> object:
        """What `lift_since` measures the lift from (taken before the gripper moves)."""

    def lift_since(self, start: object) -> float:
        """How far the object the fingers hold rose since `lift_start`, metres."""

    def preshape(
        self, position: np.ndarray, quaternion: np.ndarray, protocol: TrialProtocol | None = None
    ) -> tuple[float | None, float]:
        """The widest collision-free opening at a pose (or None) and the distance there."""

    def step(self) -> None:
        """Advance the physics by one time step."""

    def finger_contacts(self) -> tuple[int, int]:
        """Contact points between each finger and the object."""


def run_trial(
    world: TrialScene, position: np.ndarray, quaternion: np.ndarray, protocol: TrialProtocol
) -> TrialResult:
    """Run one trial from the world's current (restored, settled) state.

    Args:
        world: The scene (a `World`), restored to its settled state.
        position: (3,) pre-grasp position of the gripper frame, world, metres.
        quaternion: (4,) pre-grasp orientation, xyzw.
        protocol: How to simulate and judge.

    Returns:
        The outcome and its measurements.
    """
    gripper = world.gripper
    start = world.lift_start()
    preshape, min_distance = world.preshape(position, quaternion, protocol)
    if preshape is None:
        return _result(world, "collision", start, 0.0, 0.0, 0, min_distance)
    gripper.teleport(position, quaternion, preshape)

    steps = 0
    check = protocol.check_every
    # 1. Close until the fingers stall on the object or shut.
    gripper.drive_fingers(protocol.close_speed)
    shut = gripper.config.max_opening * 0.01
    stalled_checks = 0
    for k in range(protocol.steps(protocol.close_time)):
        world.step()
        steps += 1
        if (k + 1) % check:
            continue
        if gripper.opening() <= shut:
            break
        speeds = gripper.finger_speeds()
        if max(abs(speeds[0]), abs(speeds[1])) < 0.05 * protocol.close_speed:
            stalled_checks += 1
            if protocol.early_exit and stalled_checks >= 2:
                break
        else:
            stalled_checks = 0
    for _ in range(protocol.steps(protocol.settle_after_close)):
        world.step()
        steps += 1
    opening_closed = gripper.opening()
    left, right = world.finger_contacts()
    if protocol.early_exit and (opening_closed <= shut or min(left, right) == 0):
        return _result(world, "empty", start, preshape, opening_closed, steps, min_distance)

    # 2. Lift, 3. shake, 4. hold -- the palm follows a target the constraint pulls it to.
    lift_steps = protocol.steps(protocol.lift_time)
    shake_steps = protocol.steps(protocol.shake_time) if protocol.shake_time > 0 else 0
    hold_steps = protocol.steps(protocol.hold_time) if protocol.hold_time > 0 else 0
    up = np.array([0.0, 0.0, protocol.lift_height])
    lost_checks = 0
    total = lift_steps + shake_steps + hold_steps
    for k in range(total):
        if k < lift_steps:
            target = position + up * lift_profile((k + 1) / lift_steps)
        elif k < lift_steps + shake_steps:
            t = (k - lift_steps + 1) * protocol.time_step
            target = position + up + shake_offset(t, protocol)
        else:
            target = position + up
        gripper.move_to(target, quaternion)
        world.step()
        steps += 1
        if protocol.early_exit and (k + 1) % check == 0:
            left, right = world.finger_contacts()
            if min(left, right) == 0:
                lost_checks += 1
                if lost_checks >= 2:
                    return _result(
                        world, "dropped", start, preshape, opening_closed, steps, min_distance
                    )
            else:
                lost_checks = 0
    left, right = world.finger_contacts()
    held = min(left, right) > 0 and world.lift_since(start) >= protocol.success_lift
    if held:
        outcome = "success"
    elif opening_closed <= shut:
        outcome = "empty"
    else:
        outcome = "dropped"
    return _result(world, outcome, start, preshape, opening_closed, steps, min_distance)


def _result(
    world: TrialScene,
    outcome: str,
    start: object,
    preshape: float,
    opening: float,
    steps: int,
    min_distance: float,
) -> TrialResult:
    com = world.object_com()
    left, right = world.finger_contacts()
    return TrialResult(
        outcome=outcome,
        preshape_opening=float(preshape),
        lift=float(world.lift_since(start)),
        opening_closed=float(opening),
        contacts_left=int(left),
        contacts_right=int(right),
        min_distance=float(min_distance) if math.isfinite(min_distance) else 1.0,
        steps=int(steps),
        object_position=tuple(float(v) for v in com),
    )
