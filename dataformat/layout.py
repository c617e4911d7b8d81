"""Paths of a dataset folder (DESIGN.md "Dataset layout"), relative names with ``/`` separators.

::

    data/<name>/
      dataset.json  manifest.jsonl  frames.csv  SHA256SUMS  README.md (the card)
      scenes/<scene_id>/
        scene.json  meta.json  cameras.json (rooms)  exposure.json (rooms)
        frames/<frame:06d>.exr
        preview/<frame:06d>.png

Paths stored in the records are relative to the dataset folder; :func:`resolve` joins them and refuses
one that leaves the folder.
"""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

__all__ = [
    "CARD",
    "DATASET_JSON",
    "FRAMES_CSV",
    "MANIFEST",
    "SCENES",
    "SHA256SUMS",
    "cameras_file",
    "exposure_file",
    "frame_file",
    "meta_file",
    "preview_file",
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


def scene_dir(scene_id: str) -> str:
    """``scenes/<scene_id>``.

    Example:
        >>> frame_file("room_0000", 3), preview_file("room_0000", 3)
        ('scenes/room_0000/frames/000003.exr', 'scenes/room_0000/preview/000003.png')
    """
    return f"{SCENES}/{scene_id}"


def scene_file(scene_id: str) -> str:
    """``scenes/<scene_id>/scene.json``: the scene spec that was rendered."""
    return f"{scene_dir(scene_id)}/scene.json"


def meta_file(scene_id: str) -> str:
    """``scenes/<scene_id>/meta.json``: what the build knows of the scene beyond its spec (split, index)."""
    return f"{scene_dir(scene_id)}/meta.json"


def cameras_file(scene_id: str) -> str:
    """``scenes/<scene_id>/cameras.json`` (rooms only; :mod:`dataformat.cameras`)."""
    return f"{scene_dir(scene_id)}/cameras.json"


def exposure_file(scene_id: str) -> str:
    """``scenes/<scene_id>/exposure.json`` (rooms only; :data:`dataformat.beauty.EXPOSURE_FILE`): the exposure of
    its beauty, metered once."""
    from dataformat.beauty import EXPOSURE_FILE

    return f"{scene_dir(scene_id)}/{EXPOSURE_FILE}"


def frame_file(scene_id: str, frame: int) -> str:
    """``scenes/<scene_id>/frames/<frame:06d>.exr``: every pass of one frame."""
    return f"{scene_dir(scene_id)}/frames/{int(frame):06d}.exr"


def preview_file(scene_id: str, frame: int) -> str:
    """``scenes/<scene_id>/preview/<frame:06d>.png``: sRGB preview of rgb (of diffuse for swatches)."""
    return f"{scene_dir(scene_id)}/preview/{int(frame):06d}.png"


def resolve(root: str | os.PathLike, rel: str) -> Path:
    """``root / rel`` for a record's relative path; ``ValueError`` if ``rel`` is absolute or leaves root."""
    p = PurePosixPath(rel)
    if p.is_absolute() or ".." in p.parts:
        raise ValueError(f"{root}: path {rel!r} in the records must be relative and stay inside the dataset")
    return Path(root).joinpath(*p.parts)
