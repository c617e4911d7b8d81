"""Where an export writes: a staging folder beside OUT, published by one rename; resumable by units.

An export into ``OUT`` writes everything into ``.s2m-partial-<OUT name>`` beside it (this program's prefix,
:data:`dataformat.atomic.OWN_PREFIX`) and renames that folder to ``OUT`` only when every unit is written. A
killed or failed export therefore never leaves a partial ``OUT``; while it runs it holds the staging folder's
lock (by inode) and a shared lock on the dataset it reads, so a build cannot change the dataset under it.

Resuming: the staging folder holds ``.s2m-export.json`` — the format, its options and the digest of the frames
exported (:func:`dataformat.checksums.source_digest`). A new run with the same ones **continues that
folder** (and says so, naming it): each unit of work (a shard, or a TUM scene) is marked done with a small JSON
file under ``.s2m-done/`` once all its files are written (each file atomically), and is skipped next time; a
unit not marked is written again from the start, and our temporaries a kill left are removed. A run with other
options or other frames empties the folder (naming it) and starts afresh.

``OUT`` itself (:func:`check_output`), checked before anything is read or written:

- it may not equal, contain or lie inside the dataset exported;
- absent or an empty folder is fine; a non-empty ``OUT`` is refused unless ``overwrite``, and ``overwrite``
  replaces only an earlier export (a folder holding ``export.json``), never anything else;
- replacing happens at publication: the old export is renamed to ``.s2m-old-<OUT name>``, the staging folder
  renamed to ``OUT``, then the old one deleted. A kill between those steps leaves ``.s2m-old-…``, which the
  next run deletes (naming it) — it is an export this program wrote.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dataformat import atomic_write_json, remove_temp_files
from dataformat.atomic import OWN_PREFIX
from dataformat.lock import FolderLock
from generator.export.source import ExportError

__all__ = ["Staging", "check_output", "open_staging"]

_PARAMS = OWN_PREFIX + "export.json"
_DONE = OWN_PREFIX + "done"
_SUMMARY = "export.json"
"""What marks a folder as an export of ours (:data:`generator.export.common.SUMMARY`)."""


def _note(message: str) -> None:
    print(f"generator export: {message}", file=sys.stderr)


def _real(path: Path) -> Path:
    """``path`` resolved, also when it does not exist yet (its parent resolved, its name kept)."""
    return path.resolve() if path.exists() else path.parent.resolve() / path.name


def staging_path(out: Path) -> Path:
    """The staging folder of ``out``: ``.s2m-partial-<name>`` beside it."""
    return out.parent / f"{OWN_PREFIX}partial-{out.name}"


def old_path(out: Path) -> Path:
    """Where a replaced export waits to be deleted: ``.s2m-old-<name>`` beside it."""
    return out.parent / f"{OWN_PREFIX}old-{out.name}"


def check_output(out: str | os.PathLike, overwrite: bool, source: str | os.PathLike | None = None) -> Path:
    """Refuse an ``OUT`` an export may not write (module docstring); return it as a Path.

    Args:
        out: the output folder.
        overwrite: allow replacing an earlier export.
        source: the dataset folder exported (OUT may not equal, contain or lie inside it).
    """
    if str(out) in ("", "."):
        raise ExportError(f"--out {str(out)!r}: name a new folder for the export (it is created)")
    out = Path(out)
    if out.name in ("", ".", ".."):
        raise ExportError(f"--out {out}: name a new folder for the export, not {out.name!r}")
    if source is not None:
        real, src = _real(out), Path(source).resolve()
        if real == src or real.is_relative_to(src) or src.is_relative_to(real):
            raise ExportError(f"--out {out}: may not be, contain or lie inside the dataset {source}; choose a folder "
                              "outside it")
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ExportError(f"{out}: exists and is not empty; pass --overwrite to replace an earlier export there")
        if not (out / _SUMMARY).is_file():
            raise ExportError(f"{out}: is not an export (no {_SUMMARY}); --overwrite replaces only an earlier export, "
                              "so choose another folder")
    return out


@dataclass
class Staging:
    """The temporary folder of one export (module docstring)."""

    out: Path
    dir: Path
    overwrite: bool
    resumed: bool
    source: Path | None = None
    lock: FolderLock | None = None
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
        """Rename the folder to ``out`` (replacing an earlier export if ``overwrite``), without its bookkeeping."""
        check_output(self.out, self.overwrite, self.source)  # nothing else appeared at OUT meanwhile
        old = None
        if self.out.is_dir():
            if any(self.out.iterdir()):
                old = old_path(self.out)
                os.replace(self.out, old)
            else:
                self.out.rmdir()
        remove_temp_files(self.dir)
        shutil.rmtree(self.dir / _DONE, ignore_errors=True)
        (self.dir / _PARAMS).unlink(missing_ok=True)
        os.replace(self.dir, self.out)
        if old is not None:
            shutil.rmtree(old)
        if self.lock is not None:
            self.lock.release()
        return self.out


def _clear(folder: Path) -> None:
    """Empty our own staging folder (its content is what an earlier run of ours wrote there)."""
    for child in folder.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()


def open_staging(out: str | os.PathLike, params: dict[str, Any], *, overwrite: bool,
                 source: str | os.PathLike | None = None) -> Staging:
    """Check ``out``, lock its staging folder, then continue the one made with the same ``params`` or start afresh.

    Args:
        out: the output folder.
        params: JSON-able description of the export (format, options, source digest); equal params mean
            the same files, so finished units can be kept.
        overwrite: replace an earlier export at ``out`` at publication.
        source: the dataset folder exported (:func:`check_output`).
    """
    out = check_output(out, overwrite, source)
    staging, old = staging_path(out), old_path(out)
    if old.is_dir() and not old.is_symlink() and (old / _SUMMARY).is_file():
        _note(f"removing {old}, an earlier export a killed --overwrite left beside {out.name}")
        shutil.rmtree(old)
    if staging.exists() and (staging.is_symlink() or not staging.is_dir()):
        raise ExportError(f"{staging}: exists and is not a folder this program made; remove it")
    staging.mkdir(parents=True, exist_ok=True)
    lock = FolderLock(staging, "export")
    resumed = False
    try:
        resumed = json.loads((staging / _PARAMS).read_text()) == json.loads(json.dumps(params, sort_keys=True))
    except (OSError, json.JSONDecodeError):
        resumed = False
    if resumed:
        _note(f"resuming the export in {staging} (a killed run's partial folder)")
        remove_temp_files(staging)
    elif any(staging.iterdir()):
        _note(f"emptying {staging} (a partial export made with other options or frames) and starting afresh")
        _clear(staging)
    atomic_write_json(staging / _PARAMS, params)
    return Staging(out=out, dir=staging, overwrite=overwrite, resumed=resumed,
                   source=None if source is None else Path(source), lock=lock)
