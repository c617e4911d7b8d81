"""The records of a built dataset: manifest.jsonl, frames.csv, SHA256SUMS, dataset.json (DESIGN.md layout).

Every file here is written atomically (temporary name in the same folder, fsync, ``os.replace``), except
``manifest.jsonl``, which grows by whole lines: one ``os.write`` of a complete line on an ``O_APPEND``
descriptor, then ``fsync``. A ``kill -9`` can therefore leave at most a torn *last* line, which
:func:`read_manifest` ignores and :func:`repair_manifest` cuts off before the next append.

Manifest line (one JSON object per finished frame; later lines for the same (scene_id, frame) win)::

    {"scene_id": "room_0000", "family": "room", "split": "train", "index": 0, "frame": 3,
     "file": "scenes/room_0000/frames/000003.exr", "sha256": "...", "bytes": 12345,
     "preview": "scenes/room_0000/preview/000003.png", "preview_sha256": "...",
     "passes": ["rgb", "depth", ...], "implied": {"ior": 1.5, ...},
     "seconds": {"build": s, "beauty": s, "labels": s, "write": s}, "seed": 123, "width": W, "height": H,
     "ranges": {"depth": [min, max], ...}, "spec_sha256": "..."}

``seconds`` are the worker's wall seconds per stage (``build`` only on a shard's first frame);
``ranges`` the finite min/max of each pass over the frame (background included); ``spec_sha256`` the
sha256 of the scene.json the frame was rendered from (a changed spec invalidates the frame on resume).

Paths in the records are relative to the dataset folder, with ``/`` separators.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

MANIFEST = "manifest.jsonl"
FRAMES_CSV = "frames.csv"
SHA256SUMS = "SHA256SUMS"
DATASET_JSON = "dataset.json"
CARD = "README.md"

REQUIRED_KEYS = ("scene_id", "family", "split", "frame", "file", "sha256", "passes", "implied", "seconds", "seed")
"""Keys every manifest line must hold (DESIGN.md + COMMON.md interface 4)."""

TMP_MARK = ".tmp"
"""Our temporary files are named ``.<name>.tmp<pid>`` (the convention of generator.exr.write_exr too)."""


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder, fsync, then ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


def is_temp_name(name: str) -> bool:
    """True for temporaries: every name starting with "." (``.<name>.tmp<pid>`` files, the worker's
    ``.render_*`` scratch folders). No dataset file or folder starts with "."."""
    return name.startswith(".")


def remove_temp_files(root: str | os.PathLike) -> list[Path]:
    """Delete leftover temporaries (from a killed run) under ``root``; return what was removed."""
    import shutil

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


# ---------------------------------------------------------------------------------------------- manifest


def read_manifest(path: str | os.PathLike, *, strict: bool = False) -> list[dict[str, Any]]:
    """Parse manifest.jsonl.

    A last line without its newline (torn by ``kill -9`` mid-write) is ignored. Any other line that is
    not a JSON object with :data:`REQUIRED_KEYS` raises ``ValueError`` naming the file and line number
    when ``strict``; otherwise it is skipped.

    Returns:
        The records in file order (duplicates kept; see :func:`latest_records`).
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    # The piece after the last "\n" is either b"" (clean end) or a torn line.
    complete = lines[:-1]
    out = []
    for i, raw in enumerate(complete, 1):
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw)
            missing = [k for k in REQUIRED_KEYS if k not in rec] if isinstance(rec, dict) else ["(not an object)"]
        except json.JSONDecodeError as e:
            rec, missing = None, [f"(invalid JSON: {e.msg})"]
        if missing:
            if strict:
                raise ValueError(f"{path}:{i}: manifest line lacks {', '.join(missing)}")
            continue
        out.append(rec)
    return out


def repair_manifest(path: str | os.PathLike) -> bool:
    """Cut a torn last line (no trailing newline) off manifest.jsonl. Returns True if it cut something."""
    path = Path(path)
    if not path.exists():
        return False
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return False
    keep = data[: data.rfind(b"\n") + 1]
    with open(path, "r+b") as f:
        f.truncate(len(keep))
        f.flush()
        os.fsync(f.fileno())
    return True


def append_manifest(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Append one record as one whole line (single ``os.write`` on O_APPEND, then fsync)."""
    missing = [k for k in REQUIRED_KEYS if k not in record]
    if missing:
        raise ValueError(f"manifest record for {record.get('scene_id')}/{record.get('frame')} lacks {missing}")
    line = (json.dumps(record, sort_keys=True) + "\n").encode("utf-8")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        n = os.write(fd, line)
        if n != len(line):  # a short write on a regular file means the disk is full
            raise OSError(f"{path}: short write ({n} of {len(line)} bytes)")
        os.fsync(fd)
    finally:
        os.close(fd)


def latest_records(records: Iterable[dict[str, Any]]) -> dict[tuple[str, int], dict[str, Any]]:
    """``{(scene_id, frame): record}``, the last line winning (a re-rendered frame appends a new line)."""
    out = {}
    for r in records:
        out[(r["scene_id"], int(r["frame"]))] = r
    return out


def write_manifest(path: str | os.PathLike, records: Iterable[dict[str, Any]]) -> None:
    """Rewrite the manifest atomically, one line per record (used to compact it when a build completes)."""
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    atomic_write_text(path, text)


# ---------------------------------------------------------------------------------------------- tables


def write_frames_csv(path: str | os.PathLike, records: list[dict[str, Any]]) -> None:
    """frames.csv: the manifest as a tidy table, one row per frame.

    Columns: scene_id, family, split, frame, file, sha256, bytes, seed, passes ("rgb;depth;..."),
    implied (JSON), seconds_<group> for each pass group, wall_s (their sum: the frame's worker seconds).
    """
    import pandas as pd

    rows = []
    for r in records:
        row = {k: r.get(k) for k in ("scene_id", "family", "split", "frame", "file", "sha256", "bytes", "seed")}
        row["passes"] = ";".join(r["passes"])
        row["implied"] = json.dumps(r["implied"], sort_keys=True)
        for g, s in sorted(r["seconds"].items()):
            row[f"seconds_{g}"] = s
        row["wall_s"] = float(sum(r["seconds"].values()))  # the worker's wall seconds for this frame
        rows.append(row)
    df = pd.DataFrame(rows)
    atomic_write_text(path, df.to_csv(index=False))


def write_sha256sums(root: str | os.PathLike, known: dict[str, str] | None = None) -> dict[str, str]:
    """Write root/SHA256SUMS over every file below root (except itself and temporaries).

    Format: ``<hex>  <relative path>`` per line, sorted by path — what ``sha256sum -c`` reads when run
    inside root. ``known`` ({relpath: hex}) skips re-hashing files just hashed (the frames).

    Returns:
        ``{relpath: hex}`` as written.
    """
    root = Path(root)
    known = known or {}
    sums = {}
    for rel in list_files(root):
        if rel == SHA256SUMS:
            continue
        sums[rel] = known.get(rel) or sha256_file(root / rel)
    atomic_write_text(root / SHA256SUMS, "".join(f"{h}  {rel}\n" for rel, h in sorted(sums.items())))
    return sums


def read_sha256sums(path: str | os.PathLike) -> dict[str, str]:
    """Parse a SHA256SUMS file into ``{relpath: hex}``; raises ValueError naming a malformed line."""
    out = {}
    for i, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        h, sep, rel = line.partition("  ")
        if not sep or len(h) != 64 or any(c not in "0123456789abcdef" for c in h):
            raise ValueError(f"{path}:{i}: expected '<64 hex>  <path>', got {line!r}")
        out[rel] = h
    return out


def list_files(root: str | os.PathLike) -> list[str]:
    """Relative paths ('/'-separated, sorted) of every regular file below root, temporaries excluded."""
    root = Path(root)
    out = []
    for dirpath, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not is_temp_name(d))
        for name in files:
            if not is_temp_name(name):
                out.append((Path(dirpath) / name).relative_to(root).as_posix())
    return sorted(out)


def write_dataset_json(path: str | os.PathLike, info: dict[str, Any]) -> None:
    """dataset.json, sorted keys, indented (see generator.build.dataset_info for its fields)."""
    atomic_write_text(path, json.dumps(info, sort_keys=True, indent=2) + "\n")
