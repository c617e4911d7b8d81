"""Atomic writes: a file is either absent, its previous version or its new version, never half-written.

Every writer of the project goes through :func:`atomic_path`: the content is written to a temporary
name in the destination's folder (``.<name>.tmp<pid><suffix>``, so a library that picks its format
from the suffix still sees it), flushed to disk, then moved into place with ``os.replace`` (atomic on
POSIX within one file system). A ``kill -9`` at any moment leaves at most a temporary, which
:func:`remove_temp_files` deletes and every listing skips (:func:`is_temp_name`).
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
    "TMP_MARK",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "is_temp_name",
    "remove_temp_files",
]

TMP_MARK = ".tmp"
"""Temporaries are named ``.<name>.tmp<pid><suffix>``: hidden, and marked."""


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
    tmp = path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}{path.suffix}")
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
    """True for temporaries and scratch folders: every name starting with "." (no dataset file does)."""
    return name.startswith(".")


def remove_temp_files(root: str | os.PathLike) -> list[Path]:
    """Delete leftover temporaries (of a killed run) under ``root``; return what was removed."""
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
