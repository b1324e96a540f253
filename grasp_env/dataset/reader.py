"""Read a generated dataset: a torch `GraspDataset` (torch imported lazily) and numpy helpers.

``import grasp_env.dataset.reader`` never imports torch; the first access to `GraspDataset`
does (the class is created then, as a `torch.utils.data.Dataset`). Only shards the manifest
lists are ever opened, so a temporary or partial shard is invisible. A shard that is missing,
truncated, fails its HDF5 checksum, or does not match the manifest raises `CorruptShardError`
naming the file.

One item is one grasp together with `views_per_sample` views of its scene (drawn without
replacement, with replacement only when the scene has fewer), which is what the critic trains
on: the grasp pose and label, and images plus cameras for the shape network.
"""

from __future__ import annotations

import os
import pathlib
from dataclasses import dataclass

import h5py
import numpy as np

from grasp_env.dataset.storage import (
    CorruptShardError,
    load_shard,
    open_shard,
    read_manifest,
    shard_attrs,
    shard_file,
)
from grasp_env.dataset.units import split_selection
from grasp_env.validation import positive_int

# GraspDataset is created on first access (module __getattr__), so torch loads only then.
__all__ = ["CorruptShardError", "GraspIndex", "build_index", "load_shard", "GraspDataset"]  # noqa: F822


@dataclass(frozen=True)
class GraspIndex:
    """Which grasps a filtered dataset holds.

    Attributes:
        files: (F,) shard paths.
        shard: (N,) index into `files` per grasp.
        row: (N,) row of the grasp in its shard's ``/grasps``.
        views: per shard, {scene: (K,) rows of its views passing the elevation filter}.
        categories: per shard, the category.
    """

    files: list[pathlib.Path]
    shard: np.ndarray
    row: np.ndarray
    views: list[dict[int, np.ndarray]]
    categories: list[str]


def _as_set(value, name: str) -> set | None:
    if value is None:
        return None
    values = {value} if isinstance(value, (str, int, float)) else set(value)
    if not values:
        raise ValueError(f"{name} must be None or non-empty, got {value!r}")
    return values


def build_index(
    root: str | os.PathLike,
    split=None,
    category=None,
    elevations=None,
    allow_incomplete: bool = False,
) -> GraspIndex:
    """Index the grasps of a dataset that pass the filters (reads only small arrays).

    Args:
        root: The dataset folder.
        split: None, an object split (``"train"``, ``"test"``, ``"diverse-train"``, ...) or a
            collection of them; ``"train"`` selects every training unit, the diverse
            training objects' too (`grasp_env.dataset.units.split_selection`).
        category: None, a category (tableware, diverse family, ``"kuka"``) or a collection.
        elevations: None or the elevations (degrees) whose views to use.
        allow_incomplete: Read a dataset whose generation has not finished (the finished
            units only); otherwise that raises ValueError.

    Returns:
        The index (grasps whose scene has no view passing the filter are left out).

    Raises:
        CorruptShardError: naming the file, for a missing, corrupt or mismatching shard.
        ValueError: for an incomplete dataset or bad filters.
    """
    root = pathlib.Path(root)
    manifest = read_manifest(root)
    if not manifest.get("complete") and not allow_incomplete:
        raise ValueError(
            f"{root} is incomplete ({len(manifest['units'])}/"
            f"{manifest['n_units']} units); finish it or pass allow_incomplete"
        )
    splits, categories = _as_set(split, "split"), _as_set(category, "category")
    if splits:
        splits = set().union(*(split_selection(s) for s in splits))
    elev = _as_set(elevations, "elevations")
    elev = None if elev is None else np.asarray(sorted(float(e) for e in elev))
    files, shard_ix, rows, views, cats = [], [], [], [], []
    for key in sorted(manifest["units"], key=int):
        entry = manifest["units"][key]
        if (splits and entry["split"] not in splits) or (
            categories and entry["category"] not in categories
        ):
            continue
        path = root / shard_file(entry)
        if not path.is_file() or path.stat().st_size != entry["size"]:
            raise CorruptShardError(
                f"shard {path} is missing or truncated (size differs from the manifest)"
            )
        attrs = shard_attrs(path)
        if attrs["content_digest"] != entry["content_digest"]:
            raise CorruptShardError(f"shard {path} does not match the manifest")
        with open_shard(path) as f:
            try:
                grasp_scene = f["grasps/scene"][()]
                view_scene = f["views/scene"][()]
                view_elev = f["views/elevation_deg"][()]
            except (OSError, KeyError) as err:
                raise CorruptShardError(f"shard {path} is corrupt: {err}") from err
        ok = (
            np.ones(len(view_scene), bool)
            if elev is None
            else np.isclose(view_elev[:, None], elev[None, :]).any(axis=1)
        )
        per_scene = {int(s): np.flatnonzero(ok & (view_scene == s)) for s in np.unique(view_scene)}
        per_scene = {s: v for s, v in per_scene.items() if len(v)}
        keep = np.flatnonzero(np.isin(grasp_scene, list(per_scene)))
        shard_ix.append(np.full(len(keep), len(files), np.int32))
        rows.append(keep.astype(np.int64))
        files.append(path)
        views.append(per_scene)
        cats.append(entry["category"])
    cat = np.concatenate if files else (lambda _: np.zeros(0, np.int64))
    return GraspIndex(files, cat(shard_ix), cat(rows), views, cats)


_CLASS = None


def _make_class():
    import torch
    from torch.utils.data import Dataset

    from grasp_env.objects.diverse import category_index

    class GraspDataset(Dataset):
        """One grasp per item, with `views_per_sample` views of its scene, as tensors.

        Args:
            root: The dataset folder.
            split: None, an object split (or a collection); ``"train"`` selects every
                training unit, the diverse training objects' too.
            category: None, a category (or a collection).
            elevations: None (all) or the elevations (degrees) to draw views from, e.g.
                ``(15, 45)`` for training and ``(30, 60)`` for novel views.
            views_per_sample: Views per item (the paper: 4).
            seed: Seed of the view draws; item i in epoch e always draws the same views.
            allow_incomplete: Read an unfinished dataset's finished units.

        An item is a dict: ``rgb`` (V, 3, H, W) uint8; ``depth`` (V, 1, H, W) float32 metres
        along the optical axis; ``mask`` (V, 1, H, W) float32 in {0, 1}; ``view_matrix`` and
        ``projection_matrix`` (V, 16) float32 (pybullet/OpenGL, column-major, nominal);
        ``elevation_deg`` (V,) float32; ``pose`` (7,) float32 world xyz metres + quaternion
        xyzw; ``success`` () float32 in {0, 1}; ``outcome`` () int64 (index into
        `grasp_env.outcomes.OUTCOMES`); ``category`` () int64 (index into
        `grasp_env.objects.ALL_CATEGORIES`: the tableware's first, then the diverse ones);
        ``perturb_scale`` () int64 (255: the demonstration itself).
        Shards are opened lazily, once per process (DataLoader workers included).
        """

        def __init__(
            self,
            root,
            split=None,
            category=None,
            elevations=None,
            views_per_sample: int = 4,
            seed: int = 0,
            allow_incomplete: bool = False,
        ) -> None:
            views_per_sample = positive_int("views_per_sample", views_per_sample)
            self.index = build_index(root, split, category, elevations, allow_incomplete)
            self.views_per_sample = views_per_sample
            self.seed = int(seed)
            self.epoch = 0
            self._files: dict[int, h5py.File] = {}
            self._grasps: dict[int, dict] = {}
            self._pid = os.getpid()

        def __len__(self) -> int:
            return len(self.index.row)

        def set_epoch(self, epoch: int) -> None:
            """Draw other views from the next epoch on."""
            self.epoch = int(epoch)

        def _file(self, s: int) -> h5py.File:
            if self._pid != os.getpid():  # forked into a worker: never share HDF5 handles
                self._files, self._grasps, self._pid = {}, {}, os.getpid()
            if s not in self._files:
                path = self.index.files[s]
                f = open_shard(path)  # refuses data from other files before reading
                try:
                    self._grasps[s] = {
                        k: f["grasps"][k][()]
                        for k in ("pose", "success", "outcome", "scene", "perturb_scale")
                    }
                except (OSError, KeyError) as err:
                    f.close()
                    raise CorruptShardError(f"shard {path} is corrupt: {err}") from err
                self._files[s] = f
            return self._files[s]

        def __getitem__(self, i: int) -> dict:
            if not -len(self) <= i < len(self):
                raise IndexError(f"index {i} out of range for {len(self)} grasps")
            i = i % len(self)
            s, r = int(self.index.shard[i]), int(self.index.row[i])
            f = self._file(s)
            g = self._grasps[s]
            choice = self.index.views[s][int(g["scene"][r])]
            rng = np.random.default_rng([self.seed, self.epoch, i])
            k = self.views_per_sample
            pick = np.sort(rng.choice(choice, size=k, replace=len(choice) < k))
            try:
                v = f["views"]
                rgb = np.stack([v["rgb"][j] for j in pick])
                depth = np.stack([v["depth"][j] for j in pick])
                mask = np.stack([v["mask"][j] for j in pick])
                view = v["view_matrix"][()][pick]
                proj = v["projection_matrix"][()][pick]
                elev = v["elevation_deg"][()][pick]
            except (OSError, KeyError) as err:
                raise CorruptShardError(f"shard {self.index.files[s]} is corrupt: {err}") from err
            return {
                "rgb": torch.from_numpy(np.ascontiguousarray(rgb.transpose(0, 3, 1, 2))),
                "depth": torch.from_numpy(depth[:, None].astype(np.float32)),
                "mask": torch.from_numpy(mask[:, None].astype(np.float32)),
                "view_matrix": torch.from_numpy(view.astype(np.float32)),
                "projection_matrix": torch.from_numpy(proj.astype(np.float32)),
                "elevation_deg": torch.from_numpy(elev.astype(np.float32)),
                "pose": torch.from_numpy(g["pose"][r].astype(np.float32)),
                "success": torch.tensor(float(g["success"][r]), dtype=torch.float32),
                "outcome": torch.tensor(int(g["outcome"][r]), dtype=torch.int64),
                "category": torch.tensor(category_index(self.index.categories[s])),
                "perturb_scale": torch.tensor(int(g["perturb_scale"][r]), dtype=torch.int64),
            }

        def close(self) -> None:
            """Close the open shards."""
            for f in self._files.values():
                f.close()
            self._files, self._grasps = {}, {}

        def __getstate__(self) -> dict:
            state = dict(self.__dict__)
            state["_files"], state["_grasps"] = {}, {}
            return state

    GraspDataset.__module__ = __name__
    GraspDataset.__qualname__ = "GraspDataset"  # pickled by reference: reader.GraspDataset
    return GraspDataset


def __getattr__(name: str):
    global _CLASS
    if name == "GraspDataset":
        if _CLASS is None:
            _CLASS = _make_class()
        return _CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
