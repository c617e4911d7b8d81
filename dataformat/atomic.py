"""Atomic writes: a file is either absent, its previous version or its new version, never half-written.

Every writer of the project goes through :func:`atomic_path`: the content is written to a temporary
name in the destination's folder (``.s2m-tmp<pid>-<name>``, so a library that picks its format from the
suffix still sees it), flushed to disk, then moved into place with ``os.replace`` (atomic on POSIX within
one file system). A ``kill -9`` at any moment leaves at most a temporary, which :func:`remove_temp_files`
deletes and every listing skips (:func:`is_temp_name`).

**Our names.** Everything this program writes that is not part of a dataset or an export — temporaries,
the unsealed marker, an export's staging folder and the folder it replaces — starts with :data:`OWN_PREFIX`
(``.s2m-``), a prefix no other program writes. Only names with that prefix are ever removed by a cleanup;
a user's hidden files (``.git``, ``.ssh``, ``.DS_Store`` …) are never touched.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "OWN_PREFIX",
    "TMP_PREFIX",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "is_own_name",
    "is_temp_name",
    "remove_temp_files",
    "temp_name",
]

OWN_PREFIX = ".s2m-"
"""The prefix of every bookkeeping name this program writes (temporaries, markers, staging folders)."""
TMP_PREFIX = OWN_PREFIX + "tmp"
"""Temporaries are named ``.s2m-tmp<pid>-<name>``: hidden, marked as ours, the destination's suffix kept."""


def temp_name(path: str | os.PathLike) -> Path:
    """The temporary beside ``path`` that this process writes before renaming it into place.

    Example:
        >>> import os
        >>> temp_name("a/b.exr").name == f".s2m-tmp{os.getpid()}-b.exr"
        True
    """
    path = Path(path)
    return path.with_name(f"{TMP_PREFIX}{os.getpid()}-{path.name}")


def _fsync(path: Path) -> None:
    with contextlib.suppress(OSError):  # some file systems refuse fsync on a read-only handle
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on a clean exit it is synced and renamed to ``path``.

    On an exception the temporary is removed and ``path`` keeps its previous content (or stays absent).
    The parent folder is created.

    Example:
        >>> import tempfile
        >>> d = Path(tempfile.mkdtemp())
        >>> with atomic_path(d / "a.txt") as tmp:
        ...     _ = tmp.write_text("done")
        >>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
        ('done', ['a.txt'])
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(path)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{path}: the writer produced no file at {tmp}")
        _fsync(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 2) -> None:
    """Write ``obj`` as JSON (sorted keys, no NaN, trailing newline) atomically.

    Raises ``ValueError`` naming the file if ``obj`` holds NaN or infinity (JSON has neither).
    """
    try:
        text = json.dumps(obj, sort_keys=True, indent=indent, allow_nan=False, default=str)
    except ValueError as e:
        raise ValueError(f"{path}: {e} (JSON has no NaN or infinity; write null)") from e
    atomic_write_text(path, text + "\n")


def is_temp_name(name: str) -> bool:
    """True for a temporary of :func:`atomic_path` (``.s2m-tmp…``), the only names a cleanup removes.

    Example:
        >>> is_temp_name(".s2m-tmp12-000000.exr"), is_temp_name(".git"), is_temp_name("notes.txt")
        (True, False, False)
    """
    return name.startswith(TMP_PREFIX)


def is_own_name(name: str) -> bool:
    """True for any bookkeeping name of this program (:data:`OWN_PREFIX`): skipped by dataset listings."""
    return name.startswith(OWN_PREFIX)


def remove_temp_files(root: str | os.PathLike) -> list[Path]:
    """Delete leftover temporaries of a killed run (:func:`is_temp_name`, nothing else) under ``root``; return
    what was removed. Symbolic links are not followed."""
    removed = []
    for dirpath, dirs, files in os.walk(root):
        for name in [d for d in dirs if is_temp_name(d)]:
            shutil.rmtree(Path(dirpath) / name, ignore_errors=True)
            removed.append(Path(dirpath) / name)
            dirs.remove(name)
        for name in files:
            if is_temp_name(name):
                p = Path(dirpath) / name
                p.unlink(missing_ok=True)
                removed.append(p)
    return removed
