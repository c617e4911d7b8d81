"""manifest.jsonl: one JSON object per finished frame, appended as frames finish; frames.csv; dataset.json.

``manifest.jsonl`` grows by whole lines: one ``os.write`` of a complete line on an ``O_APPEND``
descriptor, then ``fsync``. A ``kill -9`` can therefore leave at most a torn *last* line (no trailing
newline), which :func:`read_manifest` ignores and :func:`repair_manifest` cuts off before the next
append. That is the one rule for a torn line, for every reader.

Each line is one :class:`dataformat.record.FrameRecord` (its fields, their meaning and their checks live
there); later lines for the same (scene_id, frame) win, see :func:`latest_records`.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from dataformat.atomic import atomic_write_json, atomic_write_text
from dataformat.record import FrameRecord, validate_record

__all__ = [
    "append_manifest",
    "latest_records",
    "read_manifest",
    "repair_manifest",
    "write_dataset_json",
    "write_frames_csv",
    "write_manifest",
]


def read_manifest(path: str | os.PathLike, *, strict: bool = False) -> list[FrameRecord]:
    """Parse manifest.jsonl.

    A last line without its newline (torn by ``kill -9`` mid-write) is ignored. Any other line that is not a
    valid record (:func:`dataformat.record.validate_record`) raises ``ValueError`` naming the file, the line
    number and what is wrong when ``strict`` (readers of a dataset, verify); otherwise it is skipped (the build,
    which re-renders what it cannot trust).

    Returns:
        The records (:class:`~dataformat.record.FrameRecord`) in file order (duplicates kept; see
        :func:`latest_records`); [] if the file is absent.
    """
    path = Path(path)
    if not path.exists():
        return []
    lines = path.read_bytes().split(b"\n")
    out = []
    for i, raw in enumerate(lines[:-1], 1):  # the piece after the last "\n" is b"" or a torn line
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw)
            problems = validate_record(rec)
        except json.JSONDecodeError as e:
            rec, problems = None, [f"invalid JSON ({e.msg})"]
        if problems:
            if strict:
                raise ValueError(f"{path}:{i}: manifest line {'; '.join(problems)}")
            continue
        out.append(FrameRecord.from_json(rec))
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


def append_manifest(path: str | os.PathLike, record: FrameRecord | dict[str, Any]) -> None:
    """Append one record as one whole line (single ``os.write`` on O_APPEND, then fsync).

    A dict is checked as a parsed line is (:meth:`FrameRecord.from_json`); ``ValueError`` naming ``path`` and
    every problem."""
    if not isinstance(record, FrameRecord):
        try:
            record = FrameRecord.from_json(record)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
    line = (json.dumps(record.to_json(), sort_keys=True) + "\n").encode("utf-8")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        n = os.write(fd, line)
        if n != len(line):  # a short write on a regular file means the disk is full
            raise OSError(f"{path}: short write ({n} of {len(line)} bytes)")
        os.fsync(fd)
    finally:
        os.close(fd)


def latest_records(records: Iterable[FrameRecord]) -> dict[tuple[str, int], FrameRecord]:
    """``{(scene_id, frame): record}``, the last line winning (a re-rendered frame appends a new line)."""
    return {r.key: r for r in records}


def write_manifest(path: str | os.PathLike, records: Iterable[FrameRecord]) -> None:
    """Rewrite the manifest atomically, one line per record (used to compact it when a build completes)."""
    atomic_write_text(path, "".join(json.dumps(r.to_json(), sort_keys=True) + "\n" for r in records))


def write_frames_csv(path: str | os.PathLike, records: list[FrameRecord]) -> None:
    """frames.csv: the manifest as a tidy table, one row per frame.

    Columns: scene_id, family, split, frame, file, sha256, bytes, seed, passes ("rgb;depth;..."),
    implied (JSON), seconds_<group> for each pass group, wall_s (their sum: the frame's worker seconds).
    A group a frame lacks is an empty cell.
    """
    rows = []
    for r in records:
        row = {k: getattr(r, k) for k in ("scene_id", "family", "split", "frame", "file", "sha256", "bytes", "seed")}
        row["passes"] = ";".join(r.passes)
        row["implied"] = json.dumps(dict(r.implied), sort_keys=True)
        for g, s in sorted(r.seconds.items()):
            row[f"seconds_{g}"] = float(s)
        row["wall_s"] = float(sum(r.seconds.values()))
        rows.append(row)
    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    columns = [c for c in columns if c != "wall_s"] + ["wall_s"] if rows else []
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    w.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
    atomic_write_text(path, buf.getvalue())


def write_dataset_json(path: str | os.PathLike, info: dict[str, Any]) -> None:
    """dataset.json: sorted keys, indented (its fields: the generator's build)."""
    atomic_write_json(path, info, indent=2)
