"""One line for every OS error a command can meet (read-only, permission, name too long, not a folder, disk full).

The command-line entries (``python -m generator``, ``python -m bench``) print :func:`os_error_line` and exit 1
instead of a traceback.
"""

from __future__ import annotations

import errno

__all__ = ["os_error_line"]
_OS_HINTS = {
    errno.EACCES: "permission denied (choose a folder you can write, or fix its permissions)",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "the file system is read-only (choose a writable folder)",
    errno.ENOSPC: "no space left on the device (free some, then re-run: the work done so far is kept)",
    errno.EDQUOT: "disk quota exceeded (free some, then re-run: the work done so far is kept)",
    errno.ENAMETOOLONG: "a file name is too long (choose a shorter --out)",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOENT: "no such file or folder",
    errno.EEXIST: "already exists",
}


def os_error_line(e: OSError) -> str:
    """One line for an OS error: the file it concerns and what to do (no traceback).

    Example:
        >>> os_error_line(PermissionError(13, "Permission denied", "/data/x"))
        '/data/x: permission denied (choose a folder you can write, or fix its permissions)'
    """
    what = _OS_HINTS.get(e.errno, e.strerror or str(e))
    where = e.filename if e.filename is not None else None
    return f"{where}: {what}" if where is not None else what

