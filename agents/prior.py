"""A grasp prior learned from the training data, for planners' proposals.

It holds where successful grasps sit relative to the surface the camera saw. Planners draw
proposals from it, so they search where the critic's training data lives.

Why: proposals built from geometry alone (straight down or from the side) miss narrow modes
such as a plate's rim pinch from part-way off vertical, which a critic rates well but a search
never reaches unless it is proposed; the training set's successes hold them (the figures behind
this: ``python experiments/planner_diagnostics.py``).

How: for every successful training grasp, its *anchor* is the visible object point nearest to
the gripper's origin in one view of its scene (the observation a planner would see). The
grasp is stored in the anchor's frame: x radial (horizontally away from the visible points'
vertical axis), z up, y = z x x; its offset from the anchor and its rotation in that frame,
plus the anchor's place on the object (height and radial distance as fractions of the visible
extent). To propose, a planner picks visible points of its own observation, and for each one a
stored grasp whose anchor had a similar place (same cell of a `bins` x `bins` grid over the two
fractions), and carries it over. The objects are upright and roughly symmetric about a
vertical axis, so the frame transfers across yaw, size and view.

The shipped prior (``agents/data/grasp_prior.npz``, 0.3 MB) comes from ``full``'s training
objects except the critic's validation objects::

    vrgrasp agents prior --data data/full
"""

from __future__ import annotations

import functools
import json
import os
import pathlib
import zipfile
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from agents.geometry import ObjectCloud
from grasp_env.files import atomic_path
from grasp_env.objects import VALIDATION_OBJECTS
from grasp_env.validation import positive_int

__all__ = [
    "PRIOR_PATH",
    "GraspPrior",
    "anchor_frames",
    "fit_prior",
    "load_prior",
    "shipped_prior",
]

PRIOR_PATH = pathlib.Path(__file__).resolve().parent / "data" / "grasp_prior.npz"
"""The shipped prior."""
_FORMAT = "vrgrasp-grasp-prior"
_MIN_EXTENT = 0.01  # metres: a flatter or thinner visible extent is treated as this


def anchor_frames(cloud: ObjectCloud, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames and places of anchor points on an observed object.

    Args:
        cloud: The object as the observation shows it.
        points: (N, 3) anchor points (visible object points), world, metres.

    Returns:
        frames: (N, 3, 3) rotation matrices whose columns are the anchor's radial, tangent and
            up axes, world.
        places: (N, 2) the anchor's height above the lowest visible point and its horizontal
            distance from the visible points' vertical axis, each as a fraction in [0, 1] of
            the cloud's visible extent.
    """
    centre = cloud.points[:, :2].mean(axis=0)
    radial = points[:, :2] - centre
    distance = np.linalg.norm(radial, axis=1)
    towards_eye = cloud.eye[:2] - centre
    towards_eye = towards_eye / max(float(np.linalg.norm(towards_eye)), 1e-9)
    direction = np.where(
        (distance > 1e-3)[:, None], radial / np.maximum(distance, 1e-9)[:, None], towards_eye
    )
    x = np.concatenate([direction, np.zeros((len(points), 1))], axis=1)
    z = np.broadcast_to([0.0, 0.0, 1.0], x.shape)
    frames = np.stack([x, np.cross(z, x), z], axis=2)
    max_radius = max(float(np.linalg.norm(cloud.points[:, :2] - centre, axis=1).max()), _MIN_EXTENT)
    low = float(cloud.points[:, 2].min())
    height = max(float(cloud.points[:, 2].max()) - low, _MIN_EXTENT)
    places = np.stack([(points[:, 2] - low) / height, distance / max_radius], axis=1)
    return frames, np.clip(places, 0.0, 1.0)


def _cells(places: np.ndarray, bins: int) -> np.ndarray:
    index = np.minimum((places * bins).astype(np.int64), bins - 1)
    return index[:, 0] * bins + index[:, 1]


@dataclass(frozen=True)
class GraspPrior:
    """Successful training grasps in their anchors' frames (see the module docstring).

    Attributes:
        offsets: (K, 3) float32 gripper origin minus anchor, in the anchor's frame, metres.
        rotations: (K, 4) float32 gripper rotation in the anchor's frame, quaternion xyzw.
        places: (K, 2) float32 the anchors' places on their objects (`anchor_frames`).
        bins: Cells per axis of the grid grasps are matched by place on.
        meta: Where the prior came from (dataset digest, objects, counts).
    """

    offsets: np.ndarray
    rotations: np.ndarray
    places: np.ndarray
    bins: int = 8
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = len(self.offsets)
        if k == 0 or self.offsets.shape != (k, 3) or self.rotations.shape != (k, 4):
            raise ValueError(
                f"a GraspPrior needs (K, 3) offsets and (K, 4) rotations, K >= 1; got "
                f"{self.offsets.shape} and {self.rotations.shape}"
            )
        if self.places.shape != (k, 2) or self.bins < 1:
            raise ValueError(f"places must be (K, 2) and bins >= 1, got {self.places.shape}")
        # Each cell's members; an empty cell borrows those of the nearest non-empty cell.
        cells = _cells(self.places.astype(np.float64), self.bins)
        members = [np.flatnonzero(cells == c) for c in range(self.bins * self.bins)]
        filled = np.array([c for c, m in enumerate(members) if len(m)])
        grid = np.stack(np.divmod(np.arange(self.bins * self.bins), self.bins), axis=1)
        for c, m in enumerate(members):
            if not len(m):
                nearest = filled[np.argmin(np.abs(grid[filled] - grid[c]).sum(axis=1))]
                members[c] = members[nearest]
        object.__setattr__(self, "_members", members)

    def __len__(self) -> int:
        return len(self.offsets)

    def sample(self, cloud: ObjectCloud, n: int, rng: np.random.Generator) -> np.ndarray:
        """Propose grasps on an observed object.

        Draws, in this order: the anchors (visible points), then one stored grasp per anchor
        from its place's cell.

        Args:
            cloud: The object as the observation shows it.
            n: Number of poses, >= 1.
            rng: The only source of randomness.

        Returns:
            (n, 7) float64 world poses, xyz metres + quaternion xyzw.
        """
        positive_int("n", n)
        anchors = cloud.points[rng.integers(len(cloud.points), size=n)]
        frames, places = anchor_frames(cloud, anchors)
        cells = _cells(places, self.bins)
        chosen = np.empty(n, np.int64)
        draws = rng.random(n)
        for c in np.unique(cells):
            where = cells == c
            members = self._members[c]
            chosen[where] = members[(draws[where] * len(members)).astype(np.int64)]
        offsets = self.offsets[chosen].astype(np.float64)
        positions = anchors + np.einsum("nij,nj->ni", frames, offsets)
        rotations = Rotation.from_matrix(frames) * Rotation.from_quat(
            self.rotations[chosen].astype(np.float64)
        )
        return np.concatenate([positions, rotations.as_quat()], axis=1)

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write the prior as a compressed ``.npz`` (float16 arrays, JSON metadata)."""
        path = pathlib.Path(path)
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                offsets=self.offsets.astype(np.float16),
                rotations=self.rotations.astype(np.float16),
                places=self.places.astype(np.float16),
                bins=np.array(self.bins),
                meta=np.array(json.dumps({"format": _FORMAT, **self.meta})),
            )
        return path


def load_prior(path: str | os.PathLike = PRIOR_PATH) -> GraspPrior:
    """Read a prior written by `GraspPrior.save` (the shipped one by default).

    Raises:
        FileNotFoundError: If there is no file.
        ValueError: Naming the file, if it is corrupt or not a grasp prior.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no grasp prior at {path} (make one: vrgrasp agents prior)")
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k].astype(np.float32) for k in ("offsets", "rotations", "places")}
            bins = int(data["bins"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"grasp prior {path} is corrupt or unreadable: {err}") from err
    if meta.pop("format", None) != _FORMAT:
        raise ValueError(f"{path} is not a VRGrasp grasp prior")
    norms = np.linalg.norm(arrays["rotations"], axis=1, keepdims=True)
    arrays["rotations"] = arrays["rotations"] / np.maximum(norms, 1e-6)  # float16 rounding
    return GraspPrior(**arrays, bins=bins, meta=meta)


@functools.lru_cache(maxsize=1)
def shipped_prior() -> GraspPrior:
    """The shipped prior (`PRIOR_PATH`), read once per process."""
    return load_prior(PRIOR_PATH)


def fit_prior(
    data: str | os.PathLike,
    max_grasps: int = 20_000,
    exclude_objects: tuple[str, ...] | None = None,
    elevations_deg: tuple[float, ...] = (15.0, 45.0),
    max_anchor_distance: float = 0.08,
    bins: int = 8,
    seed: int = 0,
    progress: bool = True,
) -> GraspPrior:
    """Fit a prior on a generated dataset's successful training grasps.

    Args:
        data: The dataset folder (``vrgrasp dataset generate``); read through
            `grasp_env.dataset.load_shard` with its checksums.
        max_grasps: Keep at most this many grasps (a seeded draw).
        exclude_objects: Objects left out; defaults to the critic's validation objects.
        elevations_deg: The view of each scene is its first at one of these elevations.
        max_anchor_distance: Grasps whose origin is further than this from every visible
            point are left out, metres.
        bins: Cells per axis of the place grid.
        seed: Seeds the draw.
        progress: Show a progress bar over the dataset's units.

    Returns:
        The prior.
    """
    from tqdm import tqdm

    from grasp_env.dataset import load_shard
    from grasp_env.dataset.storage import dataset_digest, read_manifest

    if exclude_objects is None:
        exclude_objects = VALIDATION_OBJECTS
    root = pathlib.Path(data)
    manifest = read_manifest(root)
    units = {
        k: e
        for k, e in manifest["units"].items()
        if e["split"] == "train" and e["object"] not in exclude_objects
    }
    if not units:
        raise ValueError(f"{root} holds no training units outside {exclude_objects}")
    offsets, rotations, places = [], [], []
    for key in tqdm(sorted(units, key=int), desc="grasp prior", disable=not progress):
        shard = load_shard(root / units[key]["file"])
        views, grasps = shard["views"], shard["grasps"]
        keep = np.isclose(views["elevation_deg"][:, None], np.asarray(elevations_deg)).any(1)
        for scene in np.unique(grasps["scene"]):
            view = np.flatnonzero(keep & (views["scene"] == scene))
            ok = (grasps["scene"] == scene) & grasps["success"]
            if not len(view) or not ok.any():
                continue
            v = view[0]
            obs = {k: views[k][v] for k in ("depth", "mask", "view_matrix", "projection_matrix")}
            try:
                cloud = ObjectCloud.from_observation(obs)
            except ValueError:
                continue  # the object is out of view
            pose = grasps["pose"][ok]
            gaps = np.linalg.norm(pose[:, None, :3] - cloud.points[None], axis=2)
            nearest = gaps.argmin(axis=1)
            close = gaps[np.arange(len(pose)), nearest] <= max_anchor_distance
            anchors = cloud.points[nearest[close]]
            frames, where = anchor_frames(cloud, anchors)
            local = np.einsum("nji,nj->ni", frames, pose[close, :3] - anchors)
            rotation = Rotation.from_matrix(frames).inv() * Rotation.from_quat(pose[close, 3:])
            offsets.append(local)
            rotations.append(rotation.as_quat())
            places.append(where)
    offsets_all = np.concatenate(offsets)
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.permutation(len(offsets_all))[:max_grasps])
    meta = {
        "data": str(root),
        "data_digest": dataset_digest(units),
        "units": len(units),
        "grasps_available": int(len(offsets_all)),
        "grasps": int(len(pick)),
        "excluded_objects": list(exclude_objects),
        "elevations_deg": list(elevations_deg),
        "max_anchor_distance": max_anchor_distance,
        "seed": seed,
    }
    return GraspPrior(
        offsets=offsets_all[pick].astype(np.float32),
        rotations=np.concatenate(rotations)[pick].astype(np.float32),
        places=np.concatenate(places)[pick].astype(np.float32),
        bins=bins,
        meta=meta,
    )
