"""Files room: writing a file so that a reader never sees half of it (standard library only).

Every writer in the package that must survive a crash (shards, manifests, checkpoints, weights
and their cards, scene parts, the grasp prior, RL run records) writes through `atomic_path`:
the data goes to a temporary sibling, is flushed to disk, and replaces the target in one
`os.replace`, so a process killed at any moment leaves either the old file or the new one.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import uuid
from collections.abc import Iterator

__all__ = [
    "TMP_MARK",
    "atomic_path",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
]

TMP_MARK = ".tmp-"
"""Part of every temporary file's name (``.<name>.tmp-<pid>-<random>``), for cleaners."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """A temporary sibling of `path` to write to; it replaces `path` when the block succeeds.

    Args:
        path: The file to (re)place. Its folder is created if needed.

    Yields:
        pathlib.Path: Where to write (``torch.save(obj, tmp)``, ``tmp.write_bytes(...)``).
        On a clean exit the file is fsynced and renamed over `path`; on an exception it is
        removed and `path` is untouched.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to `path` atomically (`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write text (UTF-8) to `path` atomically (`atomic_path`)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, data: object, indent: int | None = 1) -> None:
    """Write JSON (keys sorted, a final newline) to `path` atomically (`atomic_path`)."""
    write_text_atomic(path, json.dumps(data, indent=indent, sort_keys=True) + "\n")
