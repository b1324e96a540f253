"""One grasp trial: the protocol that turns a proposed pre-grasp pose into a labelled outcome.

The protocol is data (numpy only, no simulator): `grasp_env.sim` runs it (`World.grasp`,
`grasp_env.sim.rollout`), presets and labels name it. A trial places the open gripper at the pose,
fails with `collision` if it intersects the object or the table there, else closes the fingers
under force control, lifts 15 cm, shakes, holds, and succeeds if the object is still held between
both fingers well above the table.

Two named protocols are provided: `REFERENCE` (careful: small steps in time, many solver
iterations, every phase run to its end) and `FAST` (the default: fewer iterations, shorter
phases, early exit once the outcome is decided). `tests/sim/test_protocol_agreement.py` measures
how often they agree.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from grasp_env.outcomes import OUTCOMES
from grasp_env.validation import positive_int

__all__ = [
    "OUTCOMES",
    "TrialProtocol",
    "TrialResult",
    "REFERENCE",
    "FAST",
    "PROTOCOLS",
    "get_protocol",
]


@dataclass(frozen=True)
class TrialProtocol:
    """How a grasp trial is simulated and judged.

    Attributes:
        name: A label for reports.
        time_step: Physics time step, seconds.
        solver_iterations: Constraint-solver iterations per step.
        close_speed: Finger joint speed while closing, m/s per finger.
        close_time: Longest time the fingers may close, seconds.
        settle_after_close: Time the fingers keep squeezing before the lift, seconds.
        lift_height: How far the palm rises, metres.
        lift_time: Duration of the lift, seconds.
        shake_amplitude: Amplitude of the shake, metres, along a fixed diagonal direction.
        shake_frequency: Shake frequency, Hz.
        shake_time: Duration of the shake, seconds.
        hold_time: Duration of the final still hold, seconds.
        success_lift: The object's centre of mass must rise at least this much, metres.
        collision_tolerance: A pre-grasp penetration deeper than this is a collision, metres
            (a positive number; surfaces closer than the contact margin count as touching, not
            as colliding).
        preshape_step: The pre-grasp opening is the widest collision-free one, searched from the
            gripper's full opening downwards in steps of this size, metres (like a hand that
            pre-shapes to the object; a plate's rim can only be pinched with a narrow opening
            because the lower finger must fit between rim and table).
        min_preshape: The narrowest pre-grasp opening tried, metres.
        approach_clearance: The open gripper must also be collision-free this far back along
            its approach axis (checked at the pose, half way and at the full distance), metres,
            so the pose can be reached from outside: no finger appears inside a closed cavity.
        early_exit: Stop as soon as the outcome is certain (fingers closed on nothing; object
            lost during the lift).
        check_every: Steps between early-exit checks.
    """

    name: str = "custom"
    time_step: float = 1.0 / 240.0
    solver_iterations: int = 100
    close_speed: float = 0.2
    close_time: float = 0.4
    settle_after_close: float = 0.1
    lift_height: float = 0.15
    lift_time: float = 0.5
    shake_amplitude: float = 0.01
    shake_frequency: float = 4.0
    shake_time: float = 0.5
    hold_time: float = 0.25
    success_lift: float = 0.05
    collision_tolerance: float = 0.0005
    preshape_step: float = 0.005
    min_preshape: float = 0.005
    approach_clearance: float = 0.05
    early_exit: bool = False
    check_every: int = 4

    def __post_init__(self) -> None:
        positive = (
            "time_step",
            "close_speed",
            "close_time",
            "lift_height",
            "lift_time",
            "shake_frequency",
            "success_lift",
        )
        for field in positive:
            value = getattr(self, field)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"TrialProtocol.{field} must be positive, got {value!r}")
        for field in ("preshape_step", "min_preshape"):
            value = getattr(self, field)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"TrialProtocol.{field} must be positive, got {value!r}")
        for field in (
            "settle_after_close",
            "shake_amplitude",
            "shake_time",
            "hold_time",
            "approach_clearance",
        ):
            value = getattr(self, field)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"TrialProtocol.{field} must be >= 0, got {value!r}")
        for field in ("solver_iterations", "check_every"):
            object.__setattr__(
                self, field, positive_int(f"TrialProtocol.{field}", getattr(self, field))
            )
        if self.success_lift >= self.lift_height:
            raise ValueError(
                "TrialProtocol.success_lift must be below lift_height, got "
                f"{self.success_lift} >= {self.lift_height}"
            )

    def steps(self, duration: float) -> int:
        """Number of physics steps covering `duration` seconds (at least one)."""
        return max(1, int(round(duration / self.time_step)))

    def with_changes(self, **changes) -> TrialProtocol:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """The protocol as a JSON-serialisable dict."""
        return asdict(self)


REFERENCE = TrialProtocol(
    name="reference",
    time_step=1.0 / 240.0,
    solver_iterations=100,
    close_speed=0.2,
    close_time=0.4,
    settle_after_close=0.1,
    lift_time=0.5,
    shake_time=0.5,
    hold_time=0.25,
    early_exit=False,
)

# FAST keeps the reference time step and most of its solver iterations. With 30 iterations (and
# closing at 0.3 m/s) it agreed with REFERENCE on 96.2 % of the 560 trials of
# `python benchmarks/label_stability.py --fast-changes '{"solver_iterations": 30,
# "close_speed": 0.3, "close_time": 0.25}'` (plates 87.5 %: pinched at the rim, a plate swings
# under the shake); as set here, 97.1 % (plates 92.5 %). The speed comes from shorter phases
# and early exits.
FAST = TrialProtocol(
    name="fast",
    time_step=1.0 / 240.0,
    solver_iterations=70,
    close_speed=0.25,
    close_time=0.3,
    settle_after_close=0.05,
    lift_time=0.3,
    shake_time=0.25,
    hold_time=0.05,
    early_exit=True,
    check_every=4,
)

PROTOCOLS: dict[str, TrialProtocol] = {"reference": REFERENCE, "fast": FAST}


def get_protocol(protocol: str | TrialProtocol) -> TrialProtocol:
    """Resolve a protocol name ("fast", "reference") or pass a `TrialProtocol` through."""
    if isinstance(protocol, TrialProtocol):
        return protocol
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; expected one of {sorted(PROTOCOLS)}")
    return PROTOCOLS[protocol]


@dataclass(frozen=True)
class TrialResult:
    """The outcome of one grasp trial and what was measured on the way.

    Attributes:
        outcome: One of `OUTCOMES` (`grasp_env.outcomes`).
        preshape_opening: The pre-grasp opening the gripper took, metres (0 for a collision).
        lift: Rise of the object's centre of mass at the end, metres.
        opening_closed: Distance between the pads after closing, metres.
        contacts_left: Contact points between the left finger and the object at the end.
        contacts_right: Contact points between the right finger and the object at the end.
        min_distance: Smallest signed distance between the open gripper and the scene at the
            pre-grasp pose (at the widest opening tried), metres (negative: penetration).
        steps: Physics steps simulated.
        object_position: (3,) final centre of mass of the object, world frame, metres.
    """

    outcome: str
    preshape_opening: float
    lift: float
    opening_closed: float
    contacts_left: int
    contacts_right: int
    min_distance: float
    steps: int
    object_position: tuple[float, float, float]

    @property
    def success(self) -> bool:
        """Whether the grasp held the object."""
        return self.outcome == "success"

    def to_dict(self) -> dict:
        """The result as a JSON-serialisable dict (with `success`)."""
        out = asdict(self)
        out["success"] = self.success
        return out


def shake_offset(t: float, protocol: TrialProtocol) -> np.ndarray:
    """Displacement of the palm during the shake at time `t` into it, metres, (3,)."""
    direction = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    phase = 2.0 * math.pi * protocol.shake_frequency * t
    return protocol.shake_amplitude * math.sin(phase) * direction


def lift_profile(s: float) -> float:
    """Smooth 0 -> 1 progress (zero velocity at both ends) for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 0.5 - 0.5 * math.cos(math.pi * s)
