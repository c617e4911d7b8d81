"""The stored beauty (``rgb`` pass) and its exposure: one rule for every reader (numpy + OpenEXR; no bpy).

A room frame's ``R G B`` channels hold the **exposed** beauty: the scene-linear radiance Cycles rendered times
``2**exposure_stops``, one exposure per scene chosen by the generator so that the beauty is neither black nor
clipped (``generator.render.exposure``). ``exposure_stops`` is a float attribute of the frame's EXR header
(:data:`EXPOSURE_ATTRIBUTE`, a multiple of 1/8, exact in float32). The exposed beauty is what 8-bit previews,
exports and cameras show; code that needs radiance (re-rendering the material passes with a BRDF, comparing
light levels across scenes) divides the exposure out with :func:`read_radiance` / :func:`scene_radiance`. Both
scalings are float32 multiplies, so the radiance they return is the rendered one to float32 rounding (relative
error <= 2**-23, two roundings of 2**-24; exact where the stops are whole).

A frame without the attribute (flat swatches, which have no beauty) has 0 stops. The scene's exposure is metered
once and recorded beside its frames (:data:`EXPOSURE_FILE`), so a resumed render reuses it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dataformat.atomic import temp_name
from dataformat.exr import read_exr, read_exr_header

__all__ = [
    "EXPOSURE_ATTRIBUTE",
    "EXPOSURE_FILE",
    "exposure_of",
    "read_radiance",
    "record_exposure",
    "recorded_exposure",
    "scene_radiance",
]

EXPOSURE_ATTRIBUTE = "exposure_stops"
"""EXR header attribute (float) holding the exposure of the stored beauty, in stops."""


def exposure_of(attributes: Mapping[str, Any], *, where: str = "EXR header") -> float:
    """The exposure (stops) recorded in a frame's header attributes (``read_exr_header``); 0 when absent.

    Raises ``ValueError`` naming ``where`` when the attribute is not a finite number (e.g. a string, as frames
    written before the attribute became a float hold: re-render them, ``python -m generator build`` does).

    Example:
        >>> exposure_of({"exposure_stops": 1.25}), exposure_of({})
        (1.25, 0.0)
    """
    value = attributes.get(EXPOSURE_ATTRIBUTE, 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not np.isfinite(value):
        raise ValueError(f"{where}: {EXPOSURE_ATTRIBUTE} = {value!r}: expected a finite float attribute (stops)")
    return float(value)


def scene_radiance(channels: Mapping[str, np.ndarray], attributes: Mapping[str, Any], *,
                   where: str = "frame") -> np.ndarray:
    """Scene-linear radiance (H, W, 3) float32 from a frame's channels (``read_exr``) and header attributes:
    the stored ``R G B`` times ``2**-exposure_stops``.

    Example:
        >>> ch = {c: np.full((1, 2), 0.5, np.float32) for c in "RGB"}
        >>> scene_radiance(ch, {"exposure_stops": 2.0})[0, 0].tolist()
        [0.125, 0.125, 0.125]
    """
    missing = [c for c in "RGB" if c not in channels]
    if missing:
        raise ValueError(f"{where}: no beauty (channels {missing} missing; the rgb pass is R G B)")
    scale = np.float32(2.0 ** -exposure_of(attributes, where=where))
    return np.stack([np.asarray(channels[c], dtype=np.float32) for c in "RGB"], axis=-1) * scale


def read_radiance(path: str | os.PathLike) -> np.ndarray:
    """Scene-linear radiance (H, W, 3) float32 of a frame EXR: :func:`scene_radiance` of its pixels and header."""
    _, attributes = read_exr_header(path)
    return scene_radiance(read_exr(path), attributes, where=str(path))


# ------------------------------------------------------------------------------------------------ the scene's record
EXPOSURE_FILE = "exposure.json"
"""Per room, ``scenes/<id>/exposure.json``: ``{"exposure_stops": float, "key": str}``, the exposure metered once
for the scene whose beauty-relevant spec hashes to ``key``; every later render of that scene (a resumed build, a
retried or parallel shard, another process) reuses it, so all of a scene's frames share one exposure."""


def recorded_exposure(scene_dir: str | os.PathLike, key: str) -> float | None:
    """The stops recorded in ``scene_dir/exposure.json`` for ``key``; None when there is no record, it is for another
    key (a changed scene), or it does not parse."""
    path = Path(scene_dir) / EXPOSURE_FILE
    try:
        rec = json.loads(path.read_text())
        ok = rec.get("key") == key and EXPOSURE_ATTRIBUTE in rec
        stops = exposure_of(rec, where=str(path)) if ok else None
    except (OSError, ValueError, AttributeError):
        return None
    return stops


def record_exposure(scene_dir: str | os.PathLike, key: str, stops: float) -> float:
    """Record ``stops`` for ``key`` in ``scene_dir/exposure.json`` unless a record for ``key`` is there already;
    returns the recorded stops (the first writer's: two processes metering one scene at once agree on the one that
    got there first). Complete or absent at every moment: written to a temporary (``atomic``'s naming), then hard
    linked into place, which fails where a record exists; a stale record (another key, or damaged) is replaced."""
    path = Path(scene_dir) / EXPOSURE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(path)
    try:
        tmp.write_text(json.dumps({"key": key, EXPOSURE_ATTRIBUTE: float(stops)}, sort_keys=True) + "\n")
        try:
            os.link(tmp, path)  # the first writer wins
        except FileExistsError:
            have = recorded_exposure(scene_dir, key)
            if have is not None:
                return have
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return float(stops)
