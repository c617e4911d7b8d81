"""The seal: a dataset is read only when the build that wrote it finished.

Life of a dataset folder (DESIGN.md "Dataset layout", the seal):

1. Before a build changes anything it writes the marker :data:`UNSEALED` (``.s2m-unsealed``: the definition's
   name and path, when it started). From then on the folder is **unsealed**.
2. Frames, scene files and manifest lines are written (each atomically).
3. When every frame is done, :func:`seal` writes ``dataset.json`` with a ``seal`` entry — the sha256 of
   manifest.jsonl and of every small JSON file under ``scenes/`` (scene.json, meta.json, cameras.json,
   exposure.json) — then the card, then ``SHA256SUMS`` over every file, and last removes the marker.

A reader calls :func:`check_seal` (the exports, ``method.io``'s loaders and ``bench run`` do, through
:class:`dataformat.reader.DatasetReader`). It is cheap — one hash of the manifest, no frame is read — and refuses,
with one line that says how to resume:

- a folder with the marker (a build is running, or was killed: the frames may come from two builds);
- a dataset.json without a seal (built before seals existed), or a manifest whose hash is not the sealed one
  (changed since the build).

The small JSON files are checked against the seal when a reader opens them
(:meth:`dataformat.reader.DatasetReader.read_json`); frame files against their manifest sha256 when read by an
export, and every byte of everything by ``python -m generator verify``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dataformat.atomic import OWN_PREFIX, atomic_write_json
from dataformat.checksums import list_files, sha256_file, write_sha256sums
from dataformat.layout import DATASET_JSON, MANIFEST, SCENES, SHA256SUMS

__all__ = ["SEAL_KEY", "UNSEALED", "UnsealedError", "check_seal", "mark_unsealed", "seal", "seal_digest",
           "unsealed_marker"]

UNSEALED = OWN_PREFIX + "unsealed"
"""The marker a build writes first and removes last (JSON: name, definition, started)."""
SEAL_KEY = "seal"
"""dataset.json's entry: ``{"manifest_sha256": hex, "files": {relpath: hex}}``."""


class UnsealedError(ValueError):
    """A dataset that may not be read: unsealed (a build running or killed), unsealed by an older generator, or
    changed since it was sealed. The message is one line naming the folder and the command that mends it."""


def mark_unsealed(root: str | os.PathLike, *, name: str, definition: str | os.PathLike | None, started: str) -> None:
    """Write the marker into the existing folder ``root`` (atomically): the dataset is unsealed from now on."""
    atomic_write_json(Path(root) / UNSEALED, {
        "name": name, "definition": None if definition is None else str(Path(definition).resolve()),
        "started": started, "pid": os.getpid()})


def unsealed_marker(root: str | os.PathLike) -> dict[str, Any] | None:
    """The marker's content if ``root`` holds one (``{}`` when it is unreadable), else None."""
    path = Path(root) / UNSEALED
    if not path.exists():
        return None
    try:
        marker = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return marker if isinstance(marker, dict) else {}


def seal_digest(root: str | os.PathLike) -> dict[str, Any]:
    """``{"manifest_sha256": hex, "files": {relpath: hex}}`` of the folder as it is now (:data:`SEAL_KEY`)."""
    root = Path(root)
    files = {rel: sha256_file(root / rel) for rel in list_files(root)
             if rel.startswith(SCENES + "/") and rel.endswith(".json")}
    return {"manifest_sha256": sha256_file(root / MANIFEST), "files": files}


def seal(root: str | os.PathLike, info: dict[str, Any], *, known: dict[str, str] | None = None,
         before_sums: Callable[[Path], object] | None = None) -> None:
    """Seal a complete dataset: dataset.json (``info`` + the seal), ``before_sums(root)`` (the card), SHA256SUMS
    (``known``: {relpath: sha256} already computed), then remove the marker. Each step is atomic; a kill before
    the last leaves the folder unsealed, and a re-run of the build seals it."""
    root = Path(root)
    atomic_write_json(root / DATASET_JSON, {**info, SEAL_KEY: seal_digest(root)})
    if before_sums is not None:
        before_sums(root)
    write_sha256sums(root, known)
    (root / UNSEALED).unlink(missing_ok=True)


def _resume_hint(root: Path, name: str | None, definition: str | None) -> str:
    definition = definition or f"manifests/{name or root.name}.toml"
    return f"`python -m generator build {definition} --out {root}`"


def check_seal(root: str | os.PathLike) -> dict[str, Any]:
    """Return dataset.json of a sealed dataset; raise :class:`UnsealedError` (one line) otherwise.

    Checks, cheaply: the folder exists; no :data:`UNSEALED` marker; dataset.json, manifest.jsonl and SHA256SUMS
    exist; dataset.json is an object with a seal whose manifest sha256 is the manifest's.
    """
    root = Path(root)
    if not root.is_dir():
        raise UnsealedError(f"{root}: no such dataset folder")
    marker = unsealed_marker(root)
    if marker is not None:
        raise UnsealedError(
            f"{root}: unsealed — a build started {marker.get('started', 'at an unknown time')} is running or was "
            f"stopped, so its frames may come from two builds; resume it with "
            f"{_resume_hint(root, marker.get('name'), marker.get('definition'))}")
    missing = [n for n in (DATASET_JSON, MANIFEST, SHA256SUMS) if not (root / n).is_file()]
    if missing:
        raise UnsealedError(f"{root}: not a complete dataset ({', '.join(missing)} missing); build or resume it with "
                            f"{_resume_hint(root, None, None)}")
    try:
        info = json.loads((root / DATASET_JSON).read_text())
    except (OSError, ValueError) as e:
        raise UnsealedError(f"{root / DATASET_JSON}: not readable JSON ({e}); re-run the build to rewrite it") from None
    if not isinstance(info, dict):
        raise UnsealedError(f"{root / DATASET_JSON}: expected a JSON object, got {type(info).__name__}")
    name = info.get("name") if isinstance(info.get("name"), str) else None
    sealed = info.get(SEAL_KEY)
    if not isinstance(sealed, dict) or not isinstance(sealed.get("manifest_sha256"), str):
        raise UnsealedError(f"{root}: has no seal (built by an older generator); seal it with "
                            f"{_resume_hint(root, name, None)} (finished frames are kept)")
    if sha256_file(root / MANIFEST) != sealed["manifest_sha256"]:
        raise UnsealedError(f"{root / MANIFEST}: changed since the dataset was sealed; run `python -m generator verify "
                            f"{root}`, then re-run {_resume_hint(root, name, None)}")
    return info
