"""Observations room: checking an observation dict and naming its content (numpy only).

VRGrasp-v0's observation (and any dict built the same way) is read by the critic, the planners
and the heuristics. They all check it here, so a malformed observation gets the same clear
error wherever it is passed, and they cache per observation by the same digest
(`observation_key`): a planner asks its scorer about one observation many times. Whatever
reads the object from an observation asks `require_object` why it sees none, so a camera that
shows no object (turned away, or all background) is named the same way everywhere.

A planner that hands one observation to many functions checks it once: `CheckedObservation`
reads as the dict it was made from, and `check_observation` and `observation_key` given one
return its checked arrays and its digest without checking or hashing again.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np

from grasp_env.camera import intrinsic_cv, near_far

__all__ = [
    "GEOMETRY_KEYS",
    "OBSERVATION_KEYS",
    "CheckedObservation",
    "ObjectNotInView",
    "check_observation",
    "observation_key",
    "require_object",
]

GEOMETRY_KEYS: tuple[str, ...] = ("depth", "mask", "view_matrix", "projection_matrix")
"""What the observed geometry depends on (the back-projected points)."""
OBSERVATION_KEYS: tuple[str, ...] = ("rgb", *GEOMETRY_KEYS)
"""Every image and matrix key of VRGrasp-v0's observation."""
_CHECK_ORDER = ("depth", "mask", "rgb", "view_matrix", "projection_matrix")  # as checked


def _image(observation: Mapping, key: str) -> np.ndarray:
    """An (H, W) or (H, W, 1) image as (H, W)."""
    array = np.asarray(observation[key])
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim != 2:
        raise ValueError(
            f"observation[{key!r}] must be (H, W, 1), got shape {np.shape(observation[key])}"
        )
    return array


def check_observation(
    observation: Mapping, keys: Iterable[str] = OBSERVATION_KEYS
) -> dict[str, np.ndarray]:
    """Check an observation dict and return its arrays in one normalized form.

    Args:
        observation: VRGrasp-v0's observation dict.
        keys: The keys the caller reads (`OBSERVATION_KEYS` or `GEOMETRY_KEYS`).

    Returns:
        Those of ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float64 metres along the optical
        axis, ``mask`` (H, W) bool, ``view_matrix`` and ``projection_matrix`` (16,) float64
        (OpenGL, column-major) that `keys` names.

    Raises:
        TypeError: If `observation` is not a mapping.
        ValueError: Naming the key, for a missing key, the wrong shape or dtype, images of
            different sizes, or non-finite depth or matrices.
    """
    keys = tuple(keys)
    if isinstance(observation, CheckedObservation) and set(keys) <= observation.arrays.keys():
        return {key: observation.arrays[key] for key in _CHECK_ORDER if key in keys}
    if not isinstance(observation, Mapping):
        raise TypeError(
            f"observation must be VRGrasp-v0's observation dict, got {type(observation).__name__}"
        )
    missing = [key for key in keys if key not in observation]
    if missing:
        raise ValueError(f"observation lacks {missing}; pass VRGrasp-v0's observation dict")
    out: dict[str, np.ndarray] = {}
    if "depth" in keys:
        depth = _image(observation, "depth")
        if not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"observation['depth'] must be float metres, got {depth.dtype}")
        if not np.isfinite(depth).all():
            raise ValueError("observation['depth'] holds non-finite values")
        out["depth"] = depth.astype(np.float64)
    if "mask" in keys:
        out["mask"] = _image(observation, "mask") != 0
    if "rgb" in keys:
        rgb = np.asarray(observation["rgb"])
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(
                f"observation['rgb'] must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}"
            )
        out["rgb"] = rgb
    sizes = {key: out[key].shape[:2] for key in ("rgb", "depth", "mask") if key in out}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"observation images must share one size, got {sizes}")
    for key in ("view_matrix", "projection_matrix"):
        if key not in keys:
            continue
        matrix = np.asarray(observation[key], dtype=np.float64)
        if matrix.shape != (16,) or not np.isfinite(matrix).all():
            raise ValueError(
                f"observation[{key!r}] must be 16 finite numbers (OpenGL, column-major), "
                f"got shape {matrix.shape}"
            )
        out[key] = matrix
    return out


def observation_key(observation: Mapping, keys: Iterable[str] = OBSERVATION_KEYS) -> bytes:
    """A 16-byte digest of an observation's arrays (for per-observation caches).

    Args:
        observation: An observation dict (unchecked: check it first).
        keys: The keys the cached result depends on.

    Returns:
        The BLAKE2b digest of the keys' array bytes, in order; for a `CheckedObservation`, the
        digest of its checked arrays, computed once per ``keys``.
    """
    if isinstance(observation, CheckedObservation):
        return observation.key(keys)
    h = hashlib.blake2b(digest_size=16)
    for key in keys:
        h.update(np.ascontiguousarray(np.asarray(observation[key])).tobytes())
    return h.digest()


class CheckedObservation(Mapping):
    """An observation checked once (`check_observation`), to hand down instead of the raw dict.

    It reads as the dict it was made from (the same keys and the caller's own arrays, so any
    scorer takes it), and carries what every checker returns: its checked arrays (`arrays`,
    read-only copies, so later changes to the caller's arrays cannot make them stale) and their
    digest (`key`, computed once per set of keys). `check_observation` and `observation_key`
    given one return those without checking or hashing again; that is how `critic.GraspCritic`
    and `agents.CEMPlanner` check an observation once per call and once per plan.

    Args:
        observation: VRGrasp-v0's observation dict, or a `CheckedObservation` (`of` returns it
            as it is).
        keys: The keys to check (`OBSERVATION_KEYS` or `GEOMETRY_KEYS`); every other key
            present of `OBSERVATION_KEYS` is checked too. Defaults to `GEOMETRY_KEYS`.

    Attributes:
        arrays: The checked arrays (`check_observation`'s output), read-only.

    Raises:
        TypeError: If `observation` is not a mapping.
        ValueError: As `check_observation`, naming the key.
    """

    __slots__ = ("_items", "_keys", "arrays")

    def __init__(self, observation: Mapping, keys: Iterable[str] = GEOMETRY_KEYS) -> None:
        if not isinstance(observation, Mapping):
            raise TypeError(
                "observation must be VRGrasp-v0's observation dict, got "
                f"{type(observation).__name__}"
            )
        wanted = set(keys) | {key for key in OBSERVATION_KEYS if key in observation}
        checked = check_observation(observation, [k for k in OBSERVATION_KEYS if k in wanted])
        arrays = {}
        for key, array in checked.items():
            own = np.array(array, copy=True) if _shares(array, observation[key]) else array
            own.flags.writeable = False
            arrays[key] = own
        object.__setattr__(self, "_items", dict(observation))
        object.__setattr__(self, "_keys", {})
        object.__setattr__(self, "arrays", arrays)

    @classmethod
    def of(cls, observation: Mapping, keys: Iterable[str] = GEOMETRY_KEYS) -> CheckedObservation:
        """`observation` itself if it is already checked for `keys`, else it checked."""
        if isinstance(observation, cls) and set(keys) <= observation.arrays.keys():
            return observation
        return cls(observation, keys)

    def key(self, keys: Iterable[str] = OBSERVATION_KEYS) -> bytes:
        """`observation_key` of the checked arrays (16 bytes), computed once per ``keys``."""
        keys = tuple(keys)
        if keys not in self._keys:
            self._keys[keys] = observation_key(check_observation(self, keys), keys)
        return self._keys[keys]

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"a CheckedObservation is read-only; cannot set {name!r}")

    def __reduce__(self) -> tuple:
        return (type(self), (self._items, tuple(self.arrays)))

    def __repr__(self) -> str:
        shapes = ", ".join(f"{k}: {tuple(v.shape)}" for k, v in self.arrays.items())
        return f"CheckedObservation({shapes})"


def _shares(array: np.ndarray, given: Any) -> bool:
    """Whether a checked array may be the caller's own (so it must be copied)."""
    return not isinstance(given, np.ndarray) or np.shares_memory(array, given)


# Relative margin below `far` under which a depth counts as a reading (as grasp_env.camera).
_FAR_MARGIN = 1e-4


class ObjectNotInView(ValueError):
    """An observation that shows no object: nothing a grasp planner can plan on.

    A `ValueError` (what every caller caught before it existed). An evaluation counts such an
    episode as a failure without a trial (`agents.evaluation.run_episodes`: outcome
    ``"unseen"``): a camera too far for a tiny object, or aimed away from it.
    """


def require_object(observation: Mapping) -> None:
    """Raise `ObjectNotInView` saying why an observation shows no object, if it shows none.

    An object is shown when some pixel under the mask has a depth reading in front of the far
    plane (what every reader of the object's points keeps).

    Args:
        observation: VRGrasp-v0's observation dict (depth, mask, projection_matrix read).

    Raises:
        ObjectNotInView: If the depth has no reading at all ("the observation shows no object:
            its depth has no reading ..."), the mask is empty ("the observation's mask shows
            no object: it is empty, the object is out of view ..."), or no pixel under the
            mask has a reading.
        ValueError: For a malformed observation (`check_observation`) or a projection matrix
            that is no pinhole camera or has singular intrinsics.
    """
    obs = check_observation(observation, ("depth", "mask", "projection_matrix"))
    height, width = obs["depth"].shape
    intrinsic_cv(obs["projection_matrix"], width, height)  # a pinhole camera, K not singular
    _, far = near_far(obs["projection_matrix"])
    reading = (obs["depth"] > 0.0) & (obs["depth"] < far * (1.0 - _FAR_MARGIN))
    if not reading.any():
        raise ObjectNotInView(
            "the observation shows no object: its depth has no reading, every pixel reads the "
            f"far plane ({far:g} m) or 0 (expected the table and the object in front of it: "
            "is the camera pointed at the scene, and is the depth in metres?)"
        )
    if not obs["mask"].any():
        raise ObjectNotInView(
            "the observation's mask shows no object: it is empty, so the object is out of view "
            "(expected the object inside the image: aim the camera at it or widen the view)"
        )
    if not (reading & obs["mask"]).any():
        raise ObjectNotInView(
            "the observation shows no object: no pixel under its mask has a depth reading in "
            f"front of the far plane ({far:g} m) (expected the object's depth under its mask)"
        )
