"""The critic's data room: a generated dataset packed into per-scene tensors (numpy, torch).

The critic reads the dataset only through `grasp_env.dataset` (the manifest, `load_shard` with
its checksums). Training draws a scene, encodes one of its views once and scores all of the
scene's grasps (about 29 per training scene, 100 per evaluation scene), and supervises the
shape network with other views of the same scene, so the unit of data is the scene, not the
grasp. `pack_scenes` turns the shards into `SceneSet`: every kept view at 64 x 64 (RGB by 2 x 2
averaging, depth and mask by taking one pixel of each 2 x 2 block, so the projection layer's
rays line up with them exactly: stride 2, offset 1 of the 128 x 128 original) plus the
grasps. The pack is cached beside the dataset under ``critic_cache/``, keyed by the dataset's
content digest and the packing parameters; a cache that does not load is rebuilt.

Memory: about 24 kB per view, 0.6 GB for the 23,490 training views of ``full``.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from critic.checkpoint import config_to_dict, read_torch_dict, save_torch_atomic
from critic.inputs import IMAGE_SIZE, PIXEL_OFFSET, PIXEL_STRIDE, prepare_views
from critic.views import AIMS, to_critic_camera
from grasp_env.camera import CameraConfig
from grasp_env.dataset import load_shard
from grasp_env.dataset.storage import dataset_digest, read_manifest, shard_file
from grasp_env.dataset.units import split_selection
from grasp_env.files import atomic_path, write_json_atomic
from grasp_env.gripper import GripperConfig
from grasp_env.objects import ALL_CATEGORIES, category_index
from grasp_env.validation import is_plain_name, plain_name

__all__ = [
    "ALL_CATEGORIES",
    "category_index",
    "IMAGE_SIZE",
    "PIXEL_OFFSET",
    "PIXEL_STRIDE",
    "SCENE_FOLDER_MANIFEST",
    "SceneSet",
    "add_scene_part",
    "dataset_rig",
    "load_scene_folder",
    "load_scenes",
    "merge_scenes",
    "pack_datasets",
    "pack_scenes",
    "prepare_views",
    "read_torch_dict",
    "save_scenes",
    "scene_folder_parts",
]

PACK_VERSION = 1
SCENE_FOLDER_MANIFEST = "scenes.json"
"""The manifest of a scene folder (`add_scene_part`): its parts, their sha256, its metadata."""


# ALL_CATEGORIES and category_index (the tableware's categories first, then the diverse ones,
# then "custom") are grasp_env.objects', so the dataset reader and the critic count alike.


@dataclass
class SceneSet:
    """Scenes, their views and their grasps, as flat tensors with index arrays.

    Attributes:
        rgb: (V, 3, 64, 64) uint8.
        depth: (V, 64, 64) float16, metres along the optical axis (background: the far plane).
        mask: (V, 64, 64) uint8 in {0, 1}.
        view_matrix: (V, 16) float32, OpenGL, column-major, of the 128 x 128 camera.
        projection_matrix: (V, 16) float32, same.
        view_elevation: (V,) float32, degrees.
        view_scene: (V,) int64, the scene of each view.
        scene_object: (S,) int64 index into `objects`.
        scene_pose: (S, 7) float64, the settled object's pose (ground truth, evaluation only).
        grasp_pose: (G, 7) float32, world xyz metres + quaternion xyzw.
        grasp_success: (G,) float32 in {0, 1}.
        grasp_scene: (G,) int64.
        grasp_outcome: (G,) int64 (index into `grasp_env.outcomes.OUTCOMES`).
        grasp_perturb_m: (G,) float32, position perturbation from the demonstration, metres.
        grasp_perturb_deg: (G,) float32, angular perturbation, degrees.
        objects: object names; categories: their categories.
        width, height: the original camera's image size, pixels.
        digest: sha256 over the packed units' content digests (this split's part of the
            dataset, as `vrgrasp dataset verify` digests all of it); meta: packing parameters.
    """

    rgb: torch.Tensor
    depth: torch.Tensor
    mask: torch.Tensor
    view_matrix: torch.Tensor
    projection_matrix: torch.Tensor
    view_elevation: torch.Tensor
    view_scene: torch.Tensor
    scene_object: torch.Tensor
    scene_pose: torch.Tensor
    grasp_pose: torch.Tensor
    grasp_success: torch.Tensor
    grasp_scene: torch.Tensor
    grasp_outcome: torch.Tensor
    grasp_perturb_m: torch.Tensor
    grasp_perturb_deg: torch.Tensor
    objects: list[str]
    categories: list[str]
    width: int
    height: int
    digest: str
    meta: dict = field(default_factory=dict)
    _scene_views: list | None = field(default=None, repr=False)
    _scene_grasps: list | None = field(default=None, repr=False)

    @property
    def n_scenes(self) -> int:
        """Number of scenes."""
        return len(self.scene_object)

    def scene_category(self) -> np.ndarray:
        """(S,) int64 index into `ALL_CATEGORIES` of each scene's object."""
        cat = np.array([category_index(c) for c in self.categories], np.int64)
        return cat[self.scene_object.numpy()]

    def views_of(self, scene: int, elevations: tuple[float, ...] | None = None) -> np.ndarray:
        """(K,) indices of the scene's views, optionally only those at `elevations` (degrees)."""
        if self._scene_views is None:
            self._scene_views = _group_by(self.view_scene.numpy(), self.n_scenes)
        views = self._scene_views[scene]
        if elevations is not None:
            elev = self.view_elevation.numpy()[views]
            views = views[np.isclose(elev[:, None], np.asarray(elevations)[None]).any(1)]
        return views

    def grasps_of(self, scene: int) -> np.ndarray:
        """(G_s,) indices of the scene's grasps."""
        if self._scene_grasps is None:
            self._scene_grasps = _group_by(self.grasp_scene.numpy(), self.n_scenes)
        return self._scene_grasps[scene]


def _group_by(keys: np.ndarray, n: int) -> list[np.ndarray]:
    order = np.argsort(keys, kind="stable")
    bounds = np.searchsorted(keys[order], np.arange(n + 1))
    return [order[bounds[i] : bounds[i + 1]] for i in range(n)]


def _cache_key(digest: str, split: str, elevations, objects, resample: str | None) -> str:
    spec = {
        "digest": digest,
        "split": split,
        "elevations": None if elevations is None else sorted(float(e) for e in elevations),
        "objects": None if objects is None else sorted(objects),
        "version": PACK_VERSION,
        "image_size": IMAGE_SIZE,
    }
    if resample is not None:  # only then: every pack made before resampling keeps its key
        spec["resampled_aim"] = resample
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def pack_scenes(
    root: str | os.PathLike,
    split: str,
    elevations: tuple[float, ...] | None = None,
    objects: list[str] | None = None,
    cache: bool = True,
    allow_incomplete: bool = False,
    progress: bool = True,
    aim: str = "view",
) -> SceneSet:
    """Pack a dataset's scenes for the critic (cached beside the dataset).

    Views rendered with other cameras than the dataset's own (a preset with `camera_ranges`),
    or any view when ``aim="content"``, are first resampled into the dataset's camera the way
    the critic resamples an observation (`critic.views.to_critic_camera`), so training sees
    what scoring will see.

    Args:
        root: The dataset folder (as written by ``vrgrasp dataset generate``).
        split: ``"train"`` (every training unit: the tableware's training objects and the
            diverse ones, `grasp_env.dataset.units.split_selection`), ``"test"`` (the novel
            tableware objects) or another object split (``"diverse-test"``, ...).
        elevations: Keep only views at these elevations (degrees); None keeps all.
        objects: Keep only these objects; None keeps all of the split.
        cache: Read and write ``root/critic_cache/``.
        allow_incomplete: Pack the finished units of an unfinished dataset.
        progress: Show a progress bar.
        aim: Where the resampled views aim (`critic.views.AIMS`).

    Returns:
        The scenes.

    Raises:
        ValueError: for a bad split, an incomplete dataset (unless allowed), or no scenes.
        grasp_env.dataset.CorruptShardError: naming a shard that fails its checks.
    """
    wanted = split_selection(split)
    root = pathlib.Path(root)
    manifest = read_manifest(root)
    if not manifest.get("complete") and not allow_incomplete:
        raise ValueError(
            f"{root} is incomplete ({len(manifest['units'])}/{manifest['n_units']} units); "
            "finish it (vrgrasp dataset generate resumes) or pass allow_incomplete"
        )
    entries = {
        int(k): e
        for k, e in manifest["units"].items()
        if e["split"] in wanted and (objects is None or e["object"] in objects)
    }
    if not entries:
        raise ValueError(f"{root} holds no {split!r} units for objects={objects}")
    digest = dataset_digest(entries)
    if aim not in AIMS:
        raise ValueError(f"aim must be one of {AIMS}, got {aim!r}")
    rig = dataset_rig(manifest)
    resample = aim if aim != "view" or manifest.get("camera_ranges") else None
    key = _cache_key(digest, split, elevations, objects, resample)
    path = root / "critic_cache" / f"{split}-{key}.pt"
    scenes = None
    if cache and path.is_file():
        try:
            scenes = _from_state(read_torch_dict(path, "scene cache"))
        except ValueError:  # an unreadable, stale or foreign cache is rebuilt from the shards
            path.unlink(missing_ok=True)
    if scenes is None:
        camera = CameraConfig(**rig["camera"]) if resample else None
        scenes = _pack(root, entries, elevations, digest, progress, camera, resample)
        scenes.meta = {"split": split, "elevations": elevations, "units": len(entries)}
        if cache:
            save_torch_atomic(_to_state(scenes), path)
    scenes.meta.update(rig, aim=aim)
    return scenes


def pack_datasets(
    roots: str | os.PathLike | Sequence[str | os.PathLike],
    split: str,
    elevations: tuple[float, ...] | None = None,
    cache: bool = True,
    allow_incomplete: bool = False,
    progress: bool = True,
    aim: str = "view",
) -> SceneSet:
    """Pack one dataset, or several into their union (e.g. ``data/full`` and ``data/diverse``).

    Each folder is packed (and cached) on its own by `pack_scenes`; several are then merged
    (`merge_scenes`) in the order given: the first folder's scenes come first, so the same
    folders in the same order make the same set. One folder gives exactly `pack_scenes`' set.

    Args:
        roots: A dataset folder, or a sequence of them (no folder twice).
        split: As `pack_scenes` (``"train"``: every training unit of each folder).
        elevations: As `pack_scenes`.
        cache: As `pack_scenes`.
        allow_incomplete: As `pack_scenes`, for every folder.
        progress: Show a progress bar.
        aim: As `pack_scenes`.

    Returns:
        The scenes; for several folders their digest is `merge_scenes`' (over the folders'
        digests, in order), ``meta["folders"]`` lists the folders, ``meta["parts"]`` their
        scene ranges, and the gripper and camera (which every folder must share) are kept.

    Raises:
        ValueError: for no folder, a folder named twice, folders made with different
            grippers or cameras, or any of `pack_scenes`' reasons.
    """
    folders = [roots] if isinstance(roots, (str, os.PathLike)) else list(roots)
    if not folders:
        raise ValueError("pack_datasets needs at least one dataset folder, got none")
    names = [str(pathlib.Path(f)) for f in folders]
    if len(set(names)) != len(names):
        raise ValueError(f"a dataset folder is named twice: {names}")
    sets = [
        pack_scenes(
            f,
            split,
            elevations,
            cache=cache,
            allow_incomplete=allow_incomplete,
            progress=progress,
            aim=aim,
        )
        for f in folders
    ]
    if len(sets) == 1:
        return sets[0]
    for key in ("gripper", "camera"):
        differ = [n for n, s in zip(names, sets, strict=True) if s.meta[key] != sets[0].meta[key]]
        if differ:
            raise ValueError(
                f"datasets made with another {key} than {names[0]}'s cannot be trained on "
                f"together: {differ} (a critic scores for one {key}; see `dataset_rig`)"
            )
    merged = merge_scenes(*sets)
    merged.meta.update(
        folders=names, gripper=sets[0].meta["gripper"], camera=sets[0].meta["camera"], aim=aim
    )
    return merged


def dataset_rig(manifest: dict) -> dict[str, dict]:
    """The gripper and camera a dataset was made with, as its manifest records them.

    Datasets generated before manifests recorded them were made with the default gripper
    and the preset's image size on the default camera, the only ones there were.

    Returns:
        {"gripper": `GripperConfig` fields, "camera": `CameraConfig` fields}.
    """
    preset = manifest.get("preset", {})
    camera = CameraConfig(
        width=preset.get("image_width", 128), height=preset.get("image_height", 128)
    )
    return {
        "gripper": manifest.get("gripper") or config_to_dict(GripperConfig()),
        "camera": manifest.get("camera") or config_to_dict(camera),
    }


def _resampled(views: dict, keep: np.ndarray, camera: CameraConfig, aim: str) -> dict:
    """The kept views, each resampled into `camera` (`critic.views.to_critic_camera`)."""
    h, w = camera.height, camera.width
    if not keep.any():  # a unit that found no demonstration, or no view at these elevations
        return {
            "rgb": np.zeros((0, h, w, 3), np.uint8),
            "depth": np.zeros((0, h, w), np.float32),
            "mask": np.zeros((0, h, w), np.uint8),
            "view": np.zeros((0, 16), np.float32),
            "projection": np.zeros((0, 16), np.float32),
        }
    out: dict[str, list] = {k: [] for k in ("rgb", "depth", "mask", "view", "projection")}
    for i in np.flatnonzero(keep):
        view = to_critic_camera(
            {
                "rgb": views["rgb"][i],
                "depth": views["depth"][i],
                "mask": views["mask"][i],
                "view_matrix": views["view_matrix"][i],
                "projection_matrix": views["projection_matrix"][i],
            },
            camera,
            aim,
        )
        out["rgb"].append(view["rgb"])
        out["depth"].append(np.asarray(view["depth"]).reshape(h, w))
        out["mask"].append(np.asarray(view["mask"]).reshape(h, w))
        out["view"].append(view["view_matrix"])
        out["projection"].append(view["projection_matrix"])
    return {k: np.stack(v) for k, v in out.items()}


def _pack(
    root,
    entries,
    elevations,
    digest,
    progress,
    camera: CameraConfig | None = None,
    aim: str | None = None,
) -> SceneSet:
    lists: dict[str, list] = {k: [] for k in _ARRAYS}
    objects: list[str] = []
    categories: list[str] = []
    n_scenes = 0
    width = height = 0
    for key in tqdm(sorted(entries), desc="packing scenes", disable=not progress, unit="shard"):
        shard = load_shard(root / shard_file(entries[key]))
        name = shard["attrs"]["object"]
        if name not in objects:
            objects.append(name)
            categories.append(shard["attrs"]["category"])
        views, scenes_g, grasps = shard["views"], shard["scenes"], shard["grasps"]
        keep = np.ones(len(views["scene"]), bool)
        if elevations is not None:
            keep = np.isclose(views["elevation_deg"][:, None], np.asarray(elevations)[None]).any(1)
        height, width = views["depth"].shape[1:3]
        if camera is None:
            kept = {
                "rgb": views["rgb"][keep],
                "depth": views["depth"][keep],
                "mask": views["mask"][keep],
                "view": views["view_matrix"][keep],
                "projection": views["projection_matrix"][keep],
            }
        else:
            kept = _resampled(views, keep, camera, aim)
            height, width = camera.height, camera.width
        rgb, depth, mask = prepare_views(kept["rgb"], kept["depth"], kept["mask"])
        lists["rgb"].append(rgb)
        lists["depth"].append(depth)
        lists["mask"].append(mask)
        lists["view_matrix"].append(kept["view"].astype(np.float32))
        lists["projection_matrix"].append(kept["projection"].astype(np.float32))
        lists["view_elevation"].append(views["elevation_deg"][keep].astype(np.float32))
        lists["view_scene"].append(views["scene"][keep].astype(np.int64) + n_scenes)
        s = len(scenes_g["object_pose"])
        lists["scene_object"].append(np.full(s, objects.index(name), np.int64))
        lists["scene_pose"].append(scenes_g["object_pose"].astype(np.float64))
        lists["grasp_pose"].append(grasps["pose"].astype(np.float32))
        lists["grasp_success"].append(grasps["success"].astype(np.float32))
        lists["grasp_scene"].append(grasps["scene"].astype(np.int64) + n_scenes)
        lists["grasp_outcome"].append(grasps["outcome"].astype(np.int64))
        lists["grasp_perturb_m"].append(grasps["perturb_position_m"].astype(np.float32))
        lists["grasp_perturb_deg"].append(grasps["perturb_angle_deg"].astype(np.float32))
        n_scenes += s
    arrays = {k: torch.from_numpy(np.concatenate(v)) for k, v in lists.items()}
    return SceneSet(
        **arrays,
        objects=objects,
        categories=categories,
        width=int(width),
        height=int(height),
        digest=digest,
    )


_ARRAYS = (
    "rgb",
    "depth",
    "mask",
    "view_matrix",
    "projection_matrix",
    "view_elevation",
    "view_scene",
    "scene_object",
    "scene_pose",
    "grasp_pose",
    "grasp_success",
    "grasp_scene",
    "grasp_outcome",
    "grasp_perturb_m",
    "grasp_perturb_deg",
)


def _to_state(scenes: SceneSet) -> dict:
    state = {k: getattr(scenes, k) for k in _ARRAYS}
    state.update(
        objects=scenes.objects,
        categories=scenes.categories,
        width=scenes.width,
        height=scenes.height,
        digest=scenes.digest,
        meta=scenes.meta,
        version=PACK_VERSION,
    )
    return state


def _from_state(state: dict) -> SceneSet:
    if state.get("version") != PACK_VERSION:
        raise ValueError(f"scenes of pack version {state.get('version')}, this is {PACK_VERSION}")
    state = dict(state)
    state.pop("version")
    expected = {*_ARRAYS, "objects", "categories", "width", "height", "digest", "meta"}
    if set(state) != expected:
        raise ValueError(f"not a scene file: its keys {sorted(state)} are not {sorted(expected)}")
    return SceneSet(**state)


def save_scenes(scenes: SceneSet, path: str | os.PathLike) -> str:
    """Write scenes (e.g. grasps mined by a planner, `agents.mining`) to one file, atomically.

    Args:
        scenes: The scenes.
        path: The ``.pt`` file to write.

    Returns:
        The file's sha256 (hex), for a manifest to check it by (`load_scenes`).
    """
    with atomic_path(path) as tmp:
        torch.save(_to_state(scenes), tmp)
        digest = hashlib.sha256(tmp.read_bytes()).hexdigest()
    return digest


def load_scenes(path: str | os.PathLike, sha256: str | None = None) -> SceneSet:
    """Read scenes written by `save_scenes`.

    Args:
        path: The file.
        sha256: Its expected digest; a file that differs is refused.

    Raises:
        FileNotFoundError: if it does not exist.
        ValueError: naming the file, if it is corrupt, differs from ``sha256`` or is not a
            scene file of this version.
    """
    path = pathlib.Path(path)
    if sha256 is not None and path.is_file():
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if digest != sha256:
            raise ValueError(
                f"scene file {path} is corrupt: sha256 {digest[:12]}... differs from the "
                f"recorded {sha256[:12]}..."
            )
    state = read_torch_dict(path, "scene file")
    missing = [k for k in _ARRAYS if k not in state]
    if missing:
        raise ValueError(f"{path} is not a scene file (missing {missing})")
    if state.get("version") != PACK_VERSION:
        raise ValueError(
            f"{path} holds scenes of pack version {state.get('version')}, this is {PACK_VERSION}"
        )
    return _from_state(state)


def merge_scenes(*sets: SceneSet) -> SceneSet:
    """Concatenate scene sets (the same image size), renumbering scenes and objects.

    Returns:
        One `SceneSet`; its digest is the sha256 over the parts' digests, its ``meta`` lists
        the parts' scene ranges (``meta["parts"]``: (first, end) scene index per part).
    """
    if not sets:
        raise ValueError("merge_scenes needs at least one SceneSet")
    sizes = {(s.width, s.height, tuple(s.rgb.shape[1:])) for s in sets}
    if len(sizes) != 1:
        raise ValueError(f"scene sets of different image sizes cannot merge: {sorted(sizes)}")
    objects: list[str] = []
    categories: list[str] = []
    lists: dict[str, list] = {k: [] for k in _ARRAYS}
    parts, n_scenes = [], 0
    for part in sets:
        for name, category in zip(part.objects, part.categories, strict=True):
            if name not in objects:
                objects.append(name)
                categories.append(category)
        remap = torch.tensor([objects.index(name) for name in part.objects], dtype=torch.int64)
        for k in _ARRAYS:
            value = getattr(part, k)
            if k in ("view_scene", "grasp_scene"):
                value = value + n_scenes
            elif k == "scene_object":
                value = remap[value]
            lists[k].append(value)
        parts.append((n_scenes, n_scenes + part.n_scenes))
        n_scenes += part.n_scenes
    digest = hashlib.sha256("".join(s.digest for s in sets).encode()).hexdigest()
    return SceneSet(
        **{k: torch.cat(v) for k, v in lists.items()},
        objects=objects,
        categories=categories,
        width=sets[0].width,
        height=sets[0].height,
        digest=digest,
        meta={"parts": parts, "part_meta": [s.meta for s in sets]},
    )


def _folder_manifest(folder: pathlib.Path) -> dict:
    path = folder / SCENE_FOLDER_MANIFEST
    if not path.is_file():
        return {"format": "vrgrasp-scenes", "version": PACK_VERSION, "parts": {}, "meta": {}}
    try:
        manifest = json.loads(path.read_text())
    except ValueError as err:
        raise ValueError(f"{path} is corrupt: {err}") from err
    if not isinstance(manifest, dict) or manifest.get("format") != "vrgrasp-scenes":
        raise ValueError(f"{path} is not a VRGrasp scene-folder manifest")
    parts = manifest.get("parts")
    if not isinstance(parts, dict) or not isinstance(manifest.get("meta", {}), dict):
        raise ValueError(f"{path} is corrupt: its parts and meta must be JSON objects")
    for name, part in parts.items():
        file = part.get("file") if isinstance(part, dict) else None
        if not is_plain_name(name) or not is_plain_name(file):
            raise ValueError(
                f"{path} lists part {name!r} with file {file!r}; a part's name and file must be "
                "plain file names in the folder (no separator, not '..', not absolute)"
            )
    manifest.setdefault("meta", {})
    return manifest


def add_scene_part(
    folder: str | os.PathLike, name: str, scenes: SceneSet, meta: dict | None = None
) -> str:
    """Add one part to a scene folder: the scenes' file, then the manifest, both atomically.

    A scene folder is how scenes made outside the dataset generator (grasps a planner chose
    and the simulator labelled, `agents.mining`) reach training (`OutcomeTrainConfig.
    extra_data`). A part the manifest lists is finished: a process killed between parts loses
    only the part it was writing.

    Args:
        folder: The folder (created if needed).
        name: The part's name (its file is ``name.pt``): a plain file name, no separator, not
            ``..``, not absolute, so the part stays in the folder.
        scenes: The part's scenes.
        meta: Folder metadata to record (merged into the manifest's ``meta``).

    Returns:
        The part file's sha256.

    Raises:
        ValueError: If ``name`` is not a plain file name, or the folder's manifest is corrupt.
    """
    plain_name("add_scene_part's name", name)
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest = _folder_manifest(folder)
    digest = save_scenes(scenes, folder / f"{name}.pt")
    manifest["parts"][name] = {
        "file": f"{name}.pt",
        "sha256": digest,
        "scenes": scenes.n_scenes,
        "grasps": len(scenes.grasp_pose),
    }
    manifest["meta"].update(meta or {})
    write_json_atomic(folder / SCENE_FOLDER_MANIFEST, manifest)
    return digest


def scene_folder_parts(folder: str | os.PathLike) -> dict[str, dict]:
    """The finished parts of a scene folder (empty for a folder without a manifest)."""
    return dict(_folder_manifest(pathlib.Path(folder))["parts"])


def load_scene_folder(folder: str | os.PathLike) -> SceneSet:
    """Every part of a scene folder, checked against its sha256 and merged (in name order).

    Raises:
        FileNotFoundError: for a folder without a manifest.
        ValueError: naming the part, if one is missing, corrupt or of another version, or
            the manifest names a part file outside the folder.
    """
    folder = pathlib.Path(folder)
    if not (folder / SCENE_FOLDER_MANIFEST).is_file():
        raise FileNotFoundError(f"no scene folder at {folder} (no {SCENE_FOLDER_MANIFEST})")
    parts = _folder_manifest(folder)["parts"]
    if not parts:
        raise ValueError(f"scene folder {folder} has no finished parts")
    sets = []
    for name in sorted(parts):
        part = folder / parts[name]["file"]
        if not part.is_file():
            raise ValueError(f"scene folder {folder} lists {part.name}, which is missing")
        sets.append(load_scenes(part, sha256=parts[name]["sha256"]))
    return merge_scenes(*sets)
