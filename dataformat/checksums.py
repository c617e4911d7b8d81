"""sha256 of files and the ``SHA256SUMS`` file (``sha256sum -c`` compatible, run inside the dataset folder).

Format: ``<64 hex>  <relative path>`` per line, sorted by path; every file below the folder except
``SHA256SUMS`` itself and this program's bookkeeping names (:func:`dataformat.atomic.is_own_name`:
temporaries, the unsealed marker).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

from dataformat.atomic import atomic_write_text, is_own_name
from dataformat.layout import SHA256SUMS, check_relpath

__all__ = ["list_files", "read_sha256sums", "sha256_file", "source_digest", "write_sha256sums"]


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def list_files(root: str | os.PathLike) -> list[str]:
    """Relative paths ('/'-separated, sorted) of every file below root, our bookkeeping names excluded."""
    root = Path(root)
    out = []
    for dirpath, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not is_own_name(d))
        for name in files:
            if not is_own_name(name):
                out.append((Path(dirpath) / name).relative_to(root).as_posix())
    return sorted(out)


def write_sha256sums(root: str | os.PathLike, known: dict[str, str] | None = None) -> dict[str, str]:
    """Write root/SHA256SUMS over every file below root (except itself and temporaries).

    ``known`` ({relpath: hex}) skips re-hashing files just hashed (the frames).

    Returns:
        ``{relpath: hex}`` as written.
    """
    root = Path(root)
    known = known or {}
    sums = {rel: known.get(rel) or sha256_file(root / rel) for rel in list_files(root) if rel != SHA256SUMS}
    atomic_write_text(root / SHA256SUMS, "".join(f"{h}  {rel}\n" for rel, h in sorted(sums.items())))
    return sums


def read_sha256sums(path: str | os.PathLike) -> dict[str, str]:
    """Parse a SHA256SUMS file into ``{relpath: hex}``; raises ValueError naming a malformed line, or a path that is
    not a confined relative path (:func:`dataformat.layout.check_relpath`)."""
    out = {}
    for i, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        h, sep, rel = line.partition("  ")
        if not sep or len(h) != 64 or any(c not in "0123456789abcdef" for c in h):
            raise ValueError(f"{path}:{i}: expected '<64 hex>  <path>', got {line!r}")
        try:
            check_relpath(rel, "path")
        except ValueError as e:
            raise ValueError(f"{path}:{i}: {e}") from None
        out[rel] = h
    return out


def source_digest(files: Iterable[tuple[str, str]]) -> str:
    """sha256 over frames' (file, sha256) pairs, in any order: which frames an export (or a card) was made from.

    Example:
        >>> source_digest([("b", "2"), ("a", "1")]) == source_digest([("a", "1"), ("b", "2")])
        True
    """
    text = "".join(f"{f} {h}\n" for f, h in sorted(files))
    return hashlib.sha256(text.encode()).hexdigest()
