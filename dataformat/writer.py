"""The one way a build writes a dataset folder: :class:`DatasetWriter` (ownership, lock, marker, records, seal).

What a build may write into (anything else is refused with one line, before anything is written):

- a folder that does not exist yet (it is created), or an empty folder;
- a dataset of the **same definition name**: its dataset.json names it, or the unsealed marker of a killed
  first build does (:data:`dataformat.seal.UNSEALED`).

A folder holding anything else — a project, a home folder, another dataset — is never written into, and a
build removes nothing but its own temporaries (:func:`dataformat.atomic.remove_temp_files`, the ``.s2m-tmp``
prefix). While it runs it holds the folder's lock (:func:`dataformat.lock.folder_lock`: by inode, so two
spellings of one folder are one lock) and the folder is unsealed; :meth:`DatasetWriter.seal` seals it.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from dataformat import layout, manifest
from dataformat.atomic import atomic_write_text, is_own_name, remove_temp_files
from dataformat.lock import folder_lock
from dataformat.record import FrameRecord
from dataformat.seal import UNSEALED, mark_unsealed, seal, unsealed_marker

__all__ = ["DatasetFolderError", "DatasetWriter", "check_build_target"]


class DatasetFolderError(ValueError):
    """A folder a build may not write into (the message names it and says why, in one line)."""


def _dataset_name(root: Path) -> str | None:
    """The definition name that a dataset folder belongs to (dataset.json's, else the marker's), or None."""
    for read in (lambda: json.loads((root / layout.DATASET_JSON).read_text()), lambda: unsealed_marker(root)):
        try:
            info = read()
        except (OSError, ValueError):
            continue
        if isinstance(info, dict) and isinstance(info.get("name"), str):
            return info["name"]
    return None


def check_build_target(root: str | os.PathLike, name: str) -> Path:
    """Refuse a folder a build of definition ``name`` may not write into (module docstring); return it as a Path.

    Raises:
        DatasetFolderError: an empty path, a path that is not a folder, or a non-empty folder that is not a
            dataset of ``name``.
    """
    if str(root) == "":
        raise DatasetFolderError("--out is empty: name the dataset folder to write, e.g. data/default")
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DatasetFolderError(f"{root}: exists and is not a folder")
    if root.is_dir():
        entries = sorted(p.name for p in root.iterdir() if not is_own_name(p.name) or p.name == UNSEALED)
        if entries:
            have = _dataset_name(root)
            if have is None:
                shown = ", ".join(entries[:4]) + (", …" if len(entries) > 4 else "")
                raise DatasetFolderError(f"{root}: not empty and not a dataset (holds {shown}); build into a new or "
                                         "empty folder (a build writes only into its own dataset)")
            if have != name:
                raise DatasetFolderError(f"{root}: holds the dataset {have!r}, not {name!r}; build into another folder")
    return root


class DatasetWriter:
    """A dataset folder opened for a build (module docstring).

    Args:
        root: the dataset folder.
        name: the definition's name (dataset.json's ``name``).
        definition: the definition file, recorded in the marker so that a reader can say how to resume.
    """

    def __init__(self, root: str | os.PathLike, *, name: str, definition: str | os.PathLike | None) -> None:
        check_build_target(root, name)  # an empty path is refused before it becomes "."
        self.root = Path(root)
        self.name = name
        self.definition = definition

    @contextlib.contextmanager
    def open(self, *, started: str, scene_ids: Iterator[str] | list[str] = ()) -> Iterator[DatasetWriter]:
        """Check the folder, create it, lock it, mark it unsealed, remove our temporaries, repair a torn manifest.

        Args:
            started: ISO time the build started (the marker's).
            scene_ids: the scenes the definition has: a folder holding others is refused (a dataset of an edited
                definition; nothing is deleted).
        """
        check_build_target(self.root, self.name)
        self.root.mkdir(parents=True, exist_ok=True)
        with folder_lock(self.root, "build"):
            check_build_target(self.root, self.name)  # again, under the lock
            wanted = set(scene_ids)
            scenes = self.root / layout.SCENES
            if wanted and scenes.is_dir():
                foreign = sorted(p.name for p in scenes.iterdir() if p.name not in wanted and not is_own_name(p.name))
                if foreign:
                    raise DatasetFolderError(
                        f"{self.root}: holds scenes the definition {self.definition} does not have ("
                        f"{', '.join(foreign[:5])}{', …' if len(foreign) > 5 else ''}); build into a new --out")
            mark_unsealed(self.root, name=self.name, definition=self.definition, started=started)
            remove_temp_files(self.root)
            manifest.repair_manifest(self.root / layout.MANIFEST)
            yield self

    # -- writing --------------------------------------------------------------------------------------------
    def write_text_if_changed(self, rel: str, text: str) -> bool:
        """Write a small text file (e.g. scene.json) atomically unless it already holds ``text``; True if written."""
        path = layout.resolve(self.root, rel)
        if path.is_file() and path.read_text() == text:
            return False
        atomic_write_text(path, text)
        return True

    def read_records(self) -> dict[tuple[str, int], FrameRecord]:
        """The latest record per (scene_id, frame) of the manifest as it is (invalid lines skipped)."""
        return manifest.latest_records(manifest.read_manifest(self.root / layout.MANIFEST))

    def append_record(self, record: FrameRecord) -> None:
        """Append one finished frame's record to manifest.jsonl (one whole line, fsync)."""
        manifest.append_manifest(self.root / layout.MANIFEST, record)

    def seal(self, records: list[FrameRecord], info: dict[str, Any],
             before_sums: Callable[[Path], object] | None = None) -> None:
        """Compact the manifest to ``records`` (one line per frame), write frames.csv, then seal
        (:func:`dataformat.seal.seal`: dataset.json, ``before_sums`` — the card —, SHA256SUMS, marker removed)."""
        manifest.write_manifest(self.root / layout.MANIFEST, records)
        manifest.write_frames_csv(self.root / layout.FRAMES_CSV, records)
        known = {r.file: r.sha256 for r in records}
        known.update({r.preview: r.preview_sha256 for r in records if r.preview})
        seal(self.root, {**info, "name": self.name}, known=known, before_sums=before_sums)
