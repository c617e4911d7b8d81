"""Paths of a dataset folder (DESIGN.md "Dataset layout"), relative names with ``/`` separators.

::

    data/<name>/
      dataset.json  manifest.jsonl  frames.csv  SHA256SUMS  README.md (the card)
      scenes/<scene_id>/
        scene.json  meta.json  cameras.json (rooms)  exposure.json (rooms)
        frames/<frame:06d>.exr
        preview/<frame:06d>.png

Paths stored in the records are relative to the dataset folder. **Confinement is checked here, in one
place**: :func:`check_scene_id` (a scene id is one plain name), :func:`check_relpath` (a stored path is
relative, ``/``-separated, without ``..``, ``.`` or empty parts, and names no hidden file) and :func:`resolve`
(which also follows symbolic links and refuses a result outside the folder). The manifest's reader, the
SHA256SUMS reader, the dataset reader and the exports' tar members all go through them.
"""

from __future__ import annotations

import os
import re
from pathlib import Path, PurePosixPath

__all__ = [
    "CAMERAS_JSON",
    "CARD",
    "DATASET_JSON",
    "FRAMES",
    "FRAMES_CSV",
    "MANIFEST",
    "META_JSON",
    "PREVIEW",
    "SCENES",
    "SCENE_JSON",
    "SHA256SUMS",
    "SCENE_ID_PATTERN",
    "cameras_file",
    "check_member_name",
    "check_relpath",
    "check_scene_id",
    "exposure_file",
    "frame_file",
    "frame_name",
    "meta_file",
    "preview_file",
    "preview_name",
    "resolve",
    "scene_dir",
    "scene_file",
]

DATASET_JSON = "dataset.json"
"""Name, resolved definition, generator and bpy versions, created, totals, per-pass render seconds."""
MANIFEST = "manifest.jsonl"
"""One JSON object per finished frame (:mod:`dataformat.manifest`)."""
FRAMES_CSV = "frames.csv"
"""The manifest as a table, written when a build completes."""
SHA256SUMS = "SHA256SUMS"
"""sha256 of every file below the folder, ``sha256sum -c`` compatible (:mod:`dataformat.checksums`)."""
CARD = "README.md"
"""The dataset card (Hugging Face front matter + datasheet)."""
SCENES = "scenes"


SCENE_JSON = "scene.json"
"""A scene folder's spec (every name below is relative to ``scenes/<scene_id>/``)."""
META_JSON = "meta.json"
CAMERAS_JSON = "cameras.json"
FRAMES = "frames"
"""A scene folder's EXRs, one per frame (:func:`frame_name`)."""
PREVIEW = "preview"
"""A scene folder's sRGB previews (:func:`preview_name`)."""


def frame_name(frame: int) -> str:
    """``frames/<frame:06d>.exr``, relative to the scene folder (what the worker writes there).

    Example:
        >>> frame_name(3), preview_name(3)
        ('frames/000003.exr', 'preview/000003.png')
    """
    return f"{FRAMES}/{int(frame):06d}.exr"


def preview_name(frame: int) -> str:
    """``preview/<frame:06d>.png``, relative to the scene folder."""
    return f"{PREVIEW}/{int(frame):06d}.png"


def scene_dir(scene_id: str) -> str:
    """``scenes/<scene_id>``.

    Example:
        >>> frame_file("room_0000", 3), preview_file("room_0000", 3)
        ('scenes/room_0000/frames/000003.exr', 'scenes/room_0000/preview/000003.png')
    """
    return f"{SCENES}/{scene_id}"


def scene_file(scene_id: str) -> str:
    """``scenes/<scene_id>/scene.json``: the scene spec that was rendered."""
    return f"{scene_dir(scene_id)}/{SCENE_JSON}"


def meta_file(scene_id: str) -> str:
    """``scenes/<scene_id>/meta.json``: what the build knows of the scene beyond its spec (split, index)."""
    return f"{scene_dir(scene_id)}/{META_JSON}"


def cameras_file(scene_id: str) -> str:
    """``scenes/<scene_id>/cameras.json`` (rooms only; :mod:`dataformat.cameras`)."""
    return f"{scene_dir(scene_id)}/{CAMERAS_JSON}"


def exposure_file(scene_id: str) -> str:
    """``scenes/<scene_id>/exposure.json`` (rooms only; :data:`dataformat.beauty.EXPOSURE_FILE`): the exposure of
    its beauty, metered once."""
    from dataformat.beauty import EXPOSURE_FILE

    return f"{scene_dir(scene_id)}/{EXPOSURE_FILE}"


def frame_file(scene_id: str, frame: int) -> str:
    """``scenes/<scene_id>/frames/<frame:06d>.exr``: every pass of one frame."""
    return f"{scene_dir(scene_id)}/{frame_name(frame)}"


def preview_file(scene_id: str, frame: int) -> str:
    """``scenes/<scene_id>/preview/<frame:06d>.png``: sRGB preview of rgb (of diffuse for swatches)."""
    return f"{scene_dir(scene_id)}/{preview_name(frame)}"


SCENE_ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,127}")
"""A scene id: one plain name of letters, digits, ``_`` and ``-`` (at most 128 characters), e.g. ``room_0000``:
never a path, never hidden, and the same in a file name, a tar member and a Parquet row."""


def check_scene_id(scene_id: object, where: str = "scene_id") -> str:
    """Return ``scene_id`` if it matches :data:`SCENE_ID_PATTERN`; else ``ValueError`` naming ``where``.

    Example:
        >>> check_scene_id("room_0000")
        'room_0000'
        >>> check_scene_id("../scenes/room_0000")
        Traceback (most recent call last):
        ...
        ValueError: scene_id = '../scenes/room_0000': expected one plain name of letters, digits, '_' and '-'
    """
    if not isinstance(scene_id, str) or not SCENE_ID_PATTERN.fullmatch(scene_id):
        raise ValueError(f"{where} = {scene_id!r}: expected one plain name of letters, digits, '_' and '-'")
    return scene_id


def check_relpath(rel: object, where: str = "path") -> str:
    """Return ``rel`` if it is a confined relative path (module docstring); else ``ValueError`` naming ``where``.

    Refused: a non-string, an empty path, an absolute path (``/x``, ``C:x``, ``\\x``), a backslash, a NUL, and any
    part that is empty, ``.``, ``..`` or hidden (starts with ``.``).

    Example:
        >>> check_relpath("scenes/room_0000/frames/000000.exr")
        'scenes/room_0000/frames/000000.exr'
        >>> check_relpath("/etc/passwd", "file")
        Traceback (most recent call last):
        ...
        ValueError: file = '/etc/passwd': expected a relative path that stays inside the dataset
    """
    ok = isinstance(rel, str) and rel and "\\" not in rel and "\x00" not in rel and not re.match(r"[A-Za-z]:", rel)
    if ok:
        parts = rel.split("/")
        ok = all(part and part not in (".", "..") and not part.startswith(".") for part in parts)
    if not ok:
        raise ValueError(f"{where} = {rel!r}: expected a relative path that stays inside the dataset")
    return rel


def check_member_name(name: object) -> str:
    """An archive member name we write or read, with the semantics of PEP 706's ``data`` filter: relative, no
    ``..``, no absolute path or drive, no hidden part (:func:`check_relpath`). ``ValueError`` otherwise."""
    return check_relpath(name, "archive member")


def resolve(root: str | os.PathLike, rel: str) -> Path:
    """``root / rel`` for a record's relative path: ``ValueError`` naming the dataset if ``rel`` is not a confined
    path (:func:`check_relpath`) or if, with symbolic links followed, it lands outside ``root``."""
    check_relpath(rel, f"{root}: path")
    path = Path(root).joinpath(*PurePosixPath(rel).parts)
    real_root = Path(root).resolve()
    if not path.resolve().is_relative_to(real_root):
        raise ValueError(f"{root}: path {rel!r} leads outside the dataset (through a symbolic link)")
    return path
