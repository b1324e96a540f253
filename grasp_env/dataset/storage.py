"""Shards and the manifest: write atomically, read, validate, digest (h5py + json, no simulator).

One HDF5 shard per work unit, ``shards/unit_{id:05d}_{object}_{style}.h5``::

    /views   rgb (V,H,W,3) u8, depth (V,H,W) f32 metres along the optical axis, mask (V,H,W) u8,
             view_matrix (V,16) f32 and projection_matrix (V,16) f32 (pybullet/OpenGL,
             column-major, the nominal camera), scene (V,) i32, elevation_deg (V,) f32,
             azimuth_deg (V,) f32
    /scenes  object_pose (S,7) f64 (settled object frame, world xyz + quat xyzw),
             placement (S,3) f64 (placement point, z = 0), yaw_deg (S,) f64,
             demo_pose (S,7) f64, attempt (S,) i32 (scene attempt index: `scene_rng`),
             demo_tries (S,) i32 (candidates simulated to find the demonstration),
             demo_relaxed (S,) bool (found by the relaxed style, see the demonstrator)
    /grasps  pose (G,7) f64 world xyz + quat xyzw, success (G,) bool, outcome (G,) u8 (index
             into `grasp_env.outcomes.OUTCOMES`), scene (G,) i32, demo (G,) i32, is_demo (G,) bool,
             perturb_position_m (G,) f32, perturb_angle_deg (G,) f32, perturb_scale (G,) u8
             (index into the preset's scales; `DEMO_SCALE` for a demonstration, `SEARCH_SCALE`
             for a clutter demonstrator's try), lift_m (G,) f32,
             preshape_opening_m (G,) f32

Images are chunked one view per chunk (byte shuffle + deflate level 1); every dataset carries a
fletcher32 checksum, so a flipped byte raises on read. A shard's bytes are a function of its
content alone, so its sha256 is too:

- no object creation or modification times are recorded;
- no LZF: h5py's bundled LZF compressor keeps its hash table in an uninitialised stack array
  (``INIT_HTAB 0`` in ``h5py/lzf/lzf/lzfP.h``, whose own comment says setting it "makes
  compression deterministic/repeatable"), so stale entries left by whatever was compressed
  before in the process become match candidates: the same chunk compresses to different (valid)
  bytes depending on the process's history. Calling h5py's ``lzf_compress`` twice on the same
  48x48 image in the same buffer, after compressing a different image there or elsewhere, gave
  different bytes in 7 of 300 tries. That is why a killed-and-resumed run (its workers had done
  other units before) once wrote a shard whose bytes differed while its content was equal.
  zlib's deflate is deterministic, about as fast here and 20 % smaller;
- the file is built in memory (h5py's ``core`` driver without a backing store) and its image is
  written out in one piece, so nothing depends on how the file system allocates or flushes.

Shards are written under a temporary name in the same folder, fsynced and renamed
(`grasp_env.files`): a reader never sees a partial shard. ``manifest.json`` (written the same
way after every unit) lists every finished unit with its file's sha256, counts and content
digest, the preset, and the gripper and camera the data was made with (``"gripper"``,
``"camera"``: their configs as dicts; manifests written before they were recorded lack them,
and their data was made with the default gripper and a `CameraConfig` at the preset's image
size). Neither enters the dataset's digest, which is over the units' content digests only.
Shards written before the switch from LZF read the same way (HDF5 filters are transparent to
readers).

A shard holds its own data and nothing else: every reader opens it through `open_shard`, which
refuses, before any data is read, a dataset stored in another file (HDF5 external storage,
``h5py``'s ``external=``), a virtual dataset (``h5py.VirtualLayout``: its bytes may come from
any file) and a soft or external link (``h5py.SoftLink``, ``h5py.ExternalLink``), none of which
this module writes. Otherwise a crafted shard would hand another file's bytes to a reader that
skips the content digest (`load_shard` with ``images=False``, the torch reader's lazy views).
The manifest names each unit's file as ``shards/<file name>`` (`shard_file`): a name that
leaves the dataset's folder (``..``, an absolute path, a separator) is refused when the
manifest is read.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pathlib
import uuid

import h5py
import numpy as np

from grasp_env.files import TMP_MARK, write_bytes_atomic, write_json_atomic
from grasp_env.validation import is_plain_name

__all__ = [
    "DEMO_SCALE",
    "FORMAT_VERSION",
    "GENERATOR_VERSION",
    "GROUPS",
    "SEARCH_SCALE",
    "TMP_MARK",
    "CorruptShardError",
    "content_digest",
    "dataset_digest",
    "file_sha256",
    "load_shard",
    "open_shard",
    "read_manifest",
    "shard_file",
    "shard_attrs",
    "shard_image",
    "write_json_atomic",
    "write_shard",
]

FORMAT_VERSION = 1
GENERATOR_VERSION = "1.0"
GROUPS: tuple[str, ...] = ("grasps", "scenes", "views")
IMAGE_KEYS = ("rgb", "depth", "mask")
MANIFEST = "manifest.json"
SHARDS_DIR = "shards"
DEMO_SCALE = 255  # /grasps/perturb_scale of a demonstration
SEARCH_SCALE = 254  # ... of a clutter demonstrator's try that was not the demonstration
"""The folder, inside a dataset's, that holds its shards (the manifest's ``file`` entries)."""
# TMP_MARK and write_json_atomic are re-exported from grasp_env.files for this package's callers.


class CorruptShardError(ValueError):
    """A shard (or the manifest) that is missing, incomplete, or does not match the manifest."""


def content_digest(groups: dict[str, dict[str, np.ndarray]]) -> str:
    """sha256 over every array in canonical order (group, then name; name, dtype, shape, bytes)."""
    h = hashlib.sha256()
    for group in GROUPS:
        for name in sorted(groups[group]):
            array = np.ascontiguousarray(groups[group][name])
            h.update(f"{group}/{name}|{array.dtype.str}|{array.shape}\n".encode())
            h.update(array.tobytes())
    return h.hexdigest()


def dataset_digest(entries: dict[int, dict]) -> str:
    """sha256 over the units' content digests in unit-id order."""
    h = hashlib.sha256()
    for unit_id in sorted(entries):
        h.update(f"{unit_id}:{entries[unit_id]['content_digest']}\n".encode())
    return h.hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    """sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _group(parent: h5py.Group, name: str) -> h5py.Group:
    gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
    gcpl.set_obj_track_times(False)
    return h5py.Group(h5py.h5g.create(parent.id, name.encode(), gcpl=gcpl))


def _dataset(group: h5py.Group, name: str, array: np.ndarray) -> None:
    array = np.ascontiguousarray(array)
    kwargs: dict = {"track_times": False}
    if array.size:
        if name in IMAGE_KEYS:
            # Deflate, not LZF: h5py's LZF output depends on the process's history (module doc).
            kwargs.update(
                chunks=(1, *array.shape[1:]), compression="gzip", compression_opts=1, shuffle=True
            )
        else:
            kwargs.update(chunks=array.shape)  # one chunk: read as fast as contiguous
        kwargs["fletcher32"] = True
    group.create_dataset(name, data=array, **kwargs)


def _full_attrs(groups: dict[str, dict[str, np.ndarray]], attrs: dict) -> dict:
    return {
        **attrs,
        "format_version": FORMAT_VERSION,
        "generator_version": GENERATOR_VERSION,
        "n_grasps": int(len(groups["grasps"]["success"])),
        "n_scenes": int(len(groups["scenes"]["object_pose"])),
        "n_views": int(len(groups["views"]["scene"])),
        "n_success": int(np.count_nonzero(groups["grasps"]["success"])),
        "content_digest": content_digest(groups),
    }


def shard_image(groups: dict[str, dict[str, np.ndarray]], attrs: dict) -> tuple[bytes, dict]:
    """A shard's file, built in memory: its bytes depend on the content and attributes only.

    Args:
        groups: {"grasps": {...}, "scenes": {...}, "views": {...}} arrays (see the module doc).
        attrs: JSON-serialisable shard attributes; counts and the content digest are added.

    Returns:
        (the HDF5 file's bytes, the attributes as written).
    """
    attrs = _full_attrs(groups, attrs)
    # The core driver keeps the whole file in memory; without a backing store nothing touches
    # the disk, and the name only labels the file inside HDF5.
    with h5py.File(
        f"vrgrasp-shard-{uuid.uuid4().hex}.h5",
        "w",
        driver="core",
        backing_store=False,
        libver="earliest",
        track_order=False,
    ) as f:
        for key in sorted(attrs):
            value = attrs[key]
            f.attrs[key] = (
                json.dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else value
            )
        for group in GROUPS:
            g = _group(f, group)
            for name in sorted(groups[group]):
                _dataset(g, name, groups[group][name])
        f.flush()
        image = f.id.get_file_image()
    return image, attrs


def write_shard(
    path: str | os.PathLike, groups: dict[str, dict[str, np.ndarray]], attrs: dict
) -> dict:
    """Write a shard atomically (built in memory, temporary name in the same folder, fsync, rename).

    Args:
        path: Final path of the shard.
        groups: {"grasps": {...}, "scenes": {...}, "views": {...}} arrays (see the module doc).
        attrs: JSON-serialisable shard attributes (unit, object, style, seed, preset, ...);
            counts and the content digest are added.

    Returns:
        The attributes as written (with ``content_digest``, ``n_grasps``, ``n_scenes``,
        ``n_views``, ``n_success``). The same content and attributes give the same bytes
        (`shard_image`), so the file's sha256 is a function of them.
    """
    image, attrs = shard_image(groups, attrs)
    write_bytes_atomic(path, image)
    return attrs


def _check_self_contained(group: h5py.Group, path: str | os.PathLike) -> None:
    """Refuse links and datasets whose data lives outside the file (no data is read).

    Raises:
        CorruptShardError: naming the file and the object.
    """
    for name in group:
        link = group.get(name, getlink=True)
        where = f"{group.name.rstrip('/')}/{name}"
        if isinstance(link, (h5py.SoftLink, h5py.ExternalLink)):
            kind = "an external" if isinstance(link, h5py.ExternalLink) else "a soft"
            raise CorruptShardError(
                f"shard {path} is not a VRGrasp shard: {where} is {kind} link (a shard holds "
                "its own data; links are refused before reading)"
            )
        item = group.get(name)
        if isinstance(item, h5py.Group):
            _check_self_contained(item, path)
        elif isinstance(item, h5py.Dataset):
            if item.is_virtual or item.external:
                kind = "a virtual dataset" if item.is_virtual else "stored in an external file"
                raise CorruptShardError(
                    f"shard {path} is not a VRGrasp shard: {where} is {kind}, its data would "
                    "come from another file (refused before reading)"
                )


def open_shard(path: str | os.PathLike) -> h5py.File:
    """Open a shard for reading, checked to hold its own data only (the one way readers open one).

    Walks the file's groups before anything is read: an external link, a soft link, a virtual
    dataset or a dataset with external storage is refused (module doc). The file is a context
    manager (``with open_shard(path) as f:``); a caller that keeps it open closes it.

    Args:
        path: The shard.

    Returns:
        h5py.File: The open file.

    Raises:
        CorruptShardError: naming the file, if it is missing, not HDF5, or reads other files.
    """
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as err:
        raise CorruptShardError(f"shard {path} is missing or unreadable: {err}") from err
    try:
        _check_self_contained(f, path)
    except CorruptShardError:
        f.close()
        raise
    except (OSError, KeyError, ValueError) as err:
        f.close()
        raise CorruptShardError(f"shard {path} is corrupt: {err}") from err
    return f


def shard_file(entry: object, where: str | os.PathLike = MANIFEST) -> str:
    """A manifest entry's shard file, checked to stay in the dataset's ``shards/`` folder.

    Args:
        entry: A unit's manifest entry (a dict with ``"file"``).
        where: The manifest, for the message.

    Returns:
        The entry's ``"file"``: ``"shards/<file name>"``.

    Raises:
        CorruptShardError: If the entry has no file, or its file is not a plain file name in
            ``shards/`` (an absolute path, ``..``, a further separator).
    """
    file = entry.get("file") if isinstance(entry, dict) else None
    if not isinstance(file, str):
        raise CorruptShardError(f"{where}: a unit entry without a file name: {entry!r}")
    folder, sep, name = file.partition("/")
    if folder != SHARDS_DIR or not sep or not is_plain_name(name):
        raise CorruptShardError(
            f"{where}: unit file {file!r} is not 'shards/<file name>' (a plain name: no "
            "separator, not '..', not absolute); a shard is read only from the dataset's folder"
        )
    return file


def _attr(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, str) and value[:1] in "{[":
        with contextlib.suppress(ValueError):
            return json.loads(value)
    return value


def shard_attrs(path: str | os.PathLike) -> dict:
    """A shard's attributes (cheap: the header only).

    Raises:
        CorruptShardError: if the file is missing or not a readable shard.
    """
    with open_shard(path) as f:
        try:
            attrs = {key: _attr(f.attrs[key]) for key in f.attrs}
        except (OSError, KeyError, ValueError) as err:
            raise CorruptShardError(f"shard {path} is missing or unreadable: {err}") from err
    if attrs.get("format_version") != FORMAT_VERSION or "content_digest" not in attrs:
        raise CorruptShardError(f"shard {path} is incomplete or of another format version")
    return attrs


def load_shard(path: str | os.PathLike, images: bool = True) -> dict:
    """Read a whole shard into numpy arrays, checking its content digest.

    Args:
        path: The shard.
        images: Also read rgb/depth/mask (False skips them and the digest check).

    Returns:
        {"attrs": {...}, "grasps": {...}, "scenes": {...}, "views": {...}}.

    Raises:
        CorruptShardError: naming the file, if it is missing, truncated, fails a checksum or
            its content does not match its recorded digest.
    """
    attrs = shard_attrs(path)
    out: dict = {"attrs": attrs}
    with open_shard(path) as f:
        try:
            for group in GROUPS:
                out[group] = {
                    name: f[group][name][()]
                    for name in f[group]
                    if images or name not in IMAGE_KEYS
                }
        except (OSError, KeyError, ValueError) as err:
            raise CorruptShardError(f"shard {path} is corrupt: {err}") from err
    if images and content_digest(out) != attrs["content_digest"]:
        raise CorruptShardError(f"shard {path} is corrupt: its content digest does not match")
    return out


def read_manifest(root: str | os.PathLike) -> dict:
    """The dataset's manifest.

    Raises:
        CorruptShardError: if it is missing, not valid JSON, or names a shard file outside
            its ``shards/`` folder (`shard_file`).
    """
    path = pathlib.Path(root) / MANIFEST
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as err:
        raise CorruptShardError(f"{path} is missing: not a generated dataset") from err
    except ValueError as err:
        raise CorruptShardError(f"{path} is not valid JSON: {err}") from err
    if not isinstance(data, dict) or data.get("format_version") != FORMAT_VERSION:
        raise CorruptShardError(f"{path} is not a format-{FORMAT_VERSION} manifest")
    units = data.get("units", {})
    if not isinstance(units, dict):
        raise CorruptShardError(f"{path}: its units are not a JSON object")
    for key, entry in units.items():
        if not key.isdigit():
            raise CorruptShardError(f"{path}: unit id {key!r} is not a whole number")
        shard_file(entry, path)  # every shard it names lies in its shards/ folder
    return data
