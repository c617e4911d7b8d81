"""Folder locks keyed on the folder itself (its inode), not on how its path is spelled.

A build holds an exclusive lock on its dataset folder, an export a shared lock on the dataset it reads and an
exclusive lock on its staging folder. The lock is a ``flock`` on a descriptor of the folder: two spellings of one
folder (``data/x``, ``./data/x``, a symbolic link to it, ``--out .`` from inside it) are one inode and so one
lock, and nothing is written to take it (no lock file inside or beside the folder). The kernel drops the lock
when the process ends, ``kill -9`` included, so a lock is never stale.

.. note:: ``flock`` is advisory and local: it excludes our own processes on one machine. Two machines sharing a
   network file system do not see each other's locks; a Ray build runs its writes in the driver, on one machine.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["FolderLock", "LockedError", "folder_lock"]


class LockedError(RuntimeError):
    """Another process holds the lock of a folder (the message names the folder and what holds it)."""


class FolderLock:
    """A held lock on an existing folder (module docstring), released by :meth:`release`, or when the object is
    collected or the process ends.

    Args:
        folder: an existing folder.
        what: what takes the lock, for the message ("build", "export").
        shared: a shared (reader's) lock instead of an exclusive one; shared locks coexist, an exclusive one
            excludes both kinds.

    Raises:
        LockedError: the folder is locked in a conflicting way by another process (or another holder here).
        NotADirectoryError / FileNotFoundError: ``folder`` is not an existing folder.
    """

    def __init__(self, folder: str | os.PathLike, what: str, *, shared: bool = False) -> None:
        self.path = Path(folder).resolve()
        self._fd: int | None = None
        fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            kind = "being written by another build or export" if shared else "in use by another build or export"
            raise LockedError(f"{self.path}: {kind}; wait for it to finish (this {what} changed nothing)") from None
        self._fd = fd

    def release(self) -> None:
        """Drop the lock (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __del__(self) -> None:
        self.release()


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, what: str, *, shared: bool = False) -> Iterator[Path]:
    """Hold a :class:`FolderLock` for the ``with`` block; yield the folder's resolved path."""
    lock = FolderLock(folder, what, shared=shared)
    try:
        yield lock.path
    finally:
        lock.release()
