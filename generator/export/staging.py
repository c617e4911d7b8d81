"""Where an export writes: a temporary sibling folder, published by one rename; resumable by units.

An export into ``OUT`` writes everything into ``.<OUT name>.partial`` beside it (a hidden name, so dataset
listings skip it) and renames that folder to ``OUT`` only when every unit is written. A killed or failed
export therefore never leaves a partial ``OUT``.

Resuming: the temporary folder holds ``.export.json`` — the format, its options and the digest of the
frames exported (:func:`generator.export.source.source_digest`). A new run with the same ones
**continues that folder**: each unit of work (a shard, or a TUM scene) is marked done with a small JSON
file under ``.done/`` once all its files are written (each file atomically), and is skipped next time;
a unit not marked is written again from the start. A run with other options or other frames discards the
folder and starts afresh.

``OUT`` itself: absent or an empty folder is fine; a non-empty ``OUT`` is refused before anything is read
or written unless ``overwrite``, in which case it is replaced only at publication (the old folder is moved
aside, the new one renamed into place, then the old one deleted).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dataformat import atomic_write_json
from generator.export.source import ExportError

__all__ = ["Staging", "check_output", "open_staging"]

_PARAMS = ".export.json"
_DONE = ".done"


def check_output(out: str | os.PathLike, overwrite: bool) -> Path:
    """Refuse an ``OUT`` that is a file, or a non-empty folder without ``overwrite``; return it as a Path."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ExportError(f"{out}: exists and is not empty; pass --overwrite to replace it")
    return out


@dataclass
class Staging:
    """The temporary folder of one export (module docstring)."""

    out: Path
    dir: Path
    overwrite: bool
    resumed: bool
    _done: dict[str, Any] = field(default_factory=dict)

    def done(self, unit: str) -> Any | None:
        """The result recorded for a finished unit, or None if it has to be (re)written."""
        if unit not in self._done:
            p = self.dir / _DONE / f"{unit}.json"
            if not p.is_file():
                return None
            try:
                self._done[unit] = json.loads(p.read_text())
            except json.JSONDecodeError:  # cannot happen with atomic writes; re-do the unit
                return None
        return self._done[unit]

    def mark_done(self, unit: str, result: Any) -> None:
        """Record a unit as finished (after all its files are in place)."""
        atomic_write_json(self.dir / _DONE / f"{unit}.json", result)
        self._done[unit] = result

    def write_shards(self, shards: list, bar, write: Callable[[Any], Any]) -> tuple[int, int]:
        """Write every shard (``generator.export.common.Shard``: ``unit``, ``frames``) not yet done: ``write(shard)``
        writes its files (advancing ``bar`` by its frames) and returns the result :meth:`mark_done` records; a done
        shard only advances ``bar``. Returns (frames written, frames skipped)."""
        written = skipped = 0
        for s in shards:
            if self.done(s.unit) is not None:
                skipped += len(s.frames)
                bar.update(len(s.frames))
                continue
            self.mark_done(s.unit, write(s))
            written += len(s.frames)
        return written, skipped

    def publish(self) -> Path:
        """Drop the bookkeeping and rename the folder to ``out`` (replacing it if ``overwrite``)."""
        shutil.rmtree(self.dir / _DONE, ignore_errors=True)
        (self.dir / _PARAMS).unlink(missing_ok=True)
        check_output(self.out, self.overwrite)  # nothing appeared at OUT meanwhile
        old = None
        if self.out.is_dir():
            if any(self.out.iterdir()):
                old = self.out.with_name(f".{self.out.name}.old{os.getpid()}")
                os.replace(self.out, old)
            else:
                self.out.rmdir()
        os.replace(self.dir, self.out)
        if old is not None:
            shutil.rmtree(old)
        return self.out


def open_staging(out: str | os.PathLike, params: dict[str, Any], *, overwrite: bool) -> Staging:
    """Check ``out``, then continue the temporary folder made with the same ``params`` or start a new one.

    Args:
        out: the output folder.
        params: JSON-able description of the export (format, options, source digest); equal params mean
            the same files, so finished units can be kept.
        overwrite: replace a non-empty ``out`` at publication.
    """
    out = check_output(out, overwrite)
    staging = out.with_name(f".{out.name}.partial")
    resumed = False
    if staging.is_dir():
        try:
            resumed = json.loads((staging / _PARAMS).read_text()) == json.loads(json.dumps(params, sort_keys=True))
        except (OSError, json.JSONDecodeError):
            resumed = False
        if not resumed:
            shutil.rmtree(staging)
    elif staging.exists():
        raise ExportError(f"{staging}: exists and is not a folder (remove it)")
    staging.mkdir(parents=True, exist_ok=True)
    atomic_write_json(staging / _PARAMS, params)
    return Staging(out=out, dir=staging, overwrite=overwrite, resumed=resumed)
