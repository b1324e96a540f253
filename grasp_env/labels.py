"""How trustworthy the simulated labels are: protocol agreement and label flips under pose noise.

Grasps are drawn the way the dataset draws them: antipodal grasps from the object's mesh,
perturbed by a few millimetres and degrees, so the sample holds clear successes, clear failures
and the uncertain band at the edge of success where a critic's accuracy is decided
(``docs/physics_notes.md``). Used by `benchmarks/label_stability.py` and the protocol tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_env.grasps import GraspSet
from grasp_env.planning import mesh_grasp_candidates
from grasp_env.sim import TrialProtocol, World, get_protocol

__all__ = ["LabelSample", "sample_trial_poses", "perturb_poses", "compare_protocols", "flip_rate"]


@dataclass(frozen=True)
class LabelSample:
    """Poses of trials on one settled object.

    Attributes:
        object_name: The object.
        positions: (N, 3) gripper positions, world, metres.
        quaternions: (N, 4) xyzw.
    """

    object_name: str
    positions: np.ndarray
    quaternions: np.ndarray


def perturb_poses(
    grasps: GraspSet,
    rng: np.random.Generator,
    position_sigma: float,
    angle_sigma_deg: float,
) -> GraspSet:
    """Gaussian position noise (metres) and a random rotation of Gaussian angle (degrees).

    Args:
        grasps: World-frame grasps.
        rng: Randomness.
        position_sigma: Standard deviation of each position coordinate, metres.
        angle_sigma_deg: Standard deviation of the rotation angle, degrees, about a uniformly
            random axis (applied in the gripper frame).

    Returns:
        The perturbed grasps.
    """
    n = len(grasps)
    positions = grasps.positions + rng.normal(0.0, position_sigma, size=(n, 3))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.radians(rng.normal(0.0, angle_sigma_deg, size=n))
    delta = Rotation.from_rotvec(axis * angle[:, None])
    quats = (Rotation.from_quat(grasps.quaternions) * delta).as_quat()
    return GraspSet(positions, quats, grasps.widths.copy())


def sample_trial_poses(
    world: World,
    object_name: str,
    n: int,
    rng: np.random.Generator,
    position_sigma: float = 0.006,
    angle_sigma_deg: float = 6.0,
    skip_collisions: bool = True,
    max_draws: int = 50,
) -> LabelSample:
    """Perturbed mesh grasps on the world's settled object.

    Args:
        world: A world whose object has been loaded and settled.
        object_name: Its name (for the mesh).
        n: Number of poses.
        rng: Randomness.
        position_sigma: Position noise, metres.
        angle_sigma_deg: Orientation noise, degrees.
        skip_collisions: Keep only poses the open gripper can take (a pre-grasp collision is
            labelled by geometry alone, identically under every protocol, so it says nothing
            about the physics).
        max_draws: Give up after this many batches of n draws.

    Returns:
        The poses (fewer than n only if `max_draws` ran out).
    """
    state = world.object_state()
    grasps = mesh_grasp_candidates(
        object_name,
        np.asarray(state.position),
        np.asarray(state.quaternion),
        rng,
        gripper=world.gripper.config,
    )
    if len(grasps) == 0:
        raise ValueError(f"no antipodal grasps found on {object_name!r}")
    if skip_collisions:  # perturb around grasps the open gripper can take
        feasible = []
        for index in rng.permutation(len(grasps))[:3000]:
            if not world.pregrasp_collides(grasps.positions[index], grasps.quaternions[index]):
                feasible.append(index)
                if len(feasible) == 32:
                    break
        if feasible:
            grasps = grasps[np.array(feasible)]
    positions, quaternions = [], []
    for _ in range(max_draws):
        pick = rng.integers(0, len(grasps), size=n)
        noisy = perturb_poses(grasps[pick], rng, position_sigma, angle_sigma_deg)
        for pos, quat in zip(noisy.positions, noisy.quaternions, strict=True):
            if skip_collisions and world.pregrasp_collides(pos, quat):
                continue
            positions.append(pos)
            quaternions.append(quat)
            if len(positions) == n:
                return LabelSample(object_name, np.array(positions), np.array(quaternions))
    return LabelSample(
        object_name, np.array(positions).reshape(-1, 3), np.array(quaternions).reshape(-1, 4)
    )


def compare_protocols(
    world: World,
    sample: LabelSample,
    first: str | TrialProtocol = "fast",
    second: str | TrialProtocol = "reference",
) -> dict:
    """Label every pose with two protocols and count agreement.

    Returns:
        A dict with `n`, `agree`, `n_contact` and `agree_contact` (trials that were not a
        pre-grasp collision, where the two protocols can differ at all), the outcomes of both,
        and per-protocol success counts.
    """
    a_proto, b_proto = get_protocol(first), get_protocol(second)
    first, second = a_proto.name, b_proto.name
    outcomes_a, outcomes_b = [], []
    for pos, quat in zip(sample.positions, sample.quaternions, strict=False):
        outcomes_a.append(world.run_trial(pos, quat, a_proto).outcome)
        outcomes_b.append(world.run_trial(pos, quat, b_proto).outcome)
    success_a = np.array([o == "success" for o in outcomes_a])
    success_b = np.array([o == "success" for o in outcomes_b])
    contact = np.array([o != "collision" for o in outcomes_b])
    return {
        "n": len(outcomes_a),
        "agree": int(np.sum(success_a == success_b)),
        "n_contact": int(contact.sum()),
        "agree_contact": int(np.sum((success_a == success_b) & contact)),
        "successes": {first: int(success_a.sum()), second: int(success_b.sum())},
        "outcomes": {first: outcomes_a, second: outcomes_b},
    }


def flip_rate(
    world: World,
    sample: LabelSample,
    rng: np.random.Generator,
    repeats: int = 4,
    position_noise: float = 0.0005,
    angle_noise_deg: float = 1.0,
    protocol: str | TrialProtocol = "fast",
) -> dict:
    """How often a label changes when the pose moves by +-0.5 mm / +-1 degree.

    Each pose is re-tried `repeats` times with uniform noise of those half-widths on each
    position coordinate and on each rotation-vector coordinate.

    Returns:
        A dict with `n`, `flips` (re-tries whose success differs from the original's),
        `trials`, `flip_rate`, and `flip_rate_contact` (over non-collision originals).
    """
    proto = get_protocol(protocol)
    flips = trials = flips_contact = trials_contact = 0
    for pos, quat in zip(sample.positions, sample.quaternions, strict=False):
        base = world.run_trial(pos, quat, proto)
        for _ in range(repeats):
            dp = rng.uniform(-position_noise, position_noise, size=3)
            dr = Rotation.from_rotvec(np.radians(rng.uniform(-angle_noise_deg, angle_noise_deg, 3)))
            q = (Rotation.from_quat(quat) * dr).as_quat()
            other = world.run_trial(pos + dp, q, proto)
            flipped = other.success != base.success
            flips += flipped
            trials += 1
            if base.outcome != "collision":
                flips_contact += flipped
                trials_contact += 1
    return {
        "n": len(sample.positions),
        "trials": trials,
        "flips": int(flips),
        "flip_rate": flips / max(1, trials),
        "flip_rate_contact": flips_contact / max(1, trials_contact),
    }
