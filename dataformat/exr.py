"""Multi-channel EXR files: read every part, write one part atomically (numpy + OpenEXR; no bpy).

Channel names follow :data:`dataformat.channels.PASS_CHANNELS`. Blender 5.0 writes one EXR *part* per
pass; :func:`read_exr` reads every part and merges their channels, so files written by Blender and by
:func:`write_exr` read the same way.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import OpenEXR

from dataformat.atomic import atomic_path

__all__ = ["read_exr", "read_exr_header", "write_exr"]

_STRUCTURAL = {"channels", "compression", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
               "screenWindowCenter", "screenWindowWidth", "type"}
"""Header attributes every EXR has (not metadata of ours)."""


def read_exr(path: str | os.PathLike, *, as_stored: bool = False) -> dict[str, np.ndarray]:
    """Read every channel of every part of an EXR file.

    Args:
        path: the ``.exr`` file.
        as_stored: return each channel in its stored pixel type (float16 for HALF, float32 for FLOAT, uint32 for
            UINT) instead of float32; ``generator verify`` checks the types this way.

    Returns:
        ``{channel_name: array (H, W)}`` (float32 unless ``as_stored``) with the channel names as stored (a
        part's name is not prefixed). Raises ``FileNotFoundError`` for a missing file and ``ValueError`` naming
        the file if its header cannot be read, if any of its pixel data cannot be decoded (the OpenEXR binding
        only warns and returns fewer channels: every channel the header lists must come back), or if a channel
        is not the size of the image.
    """
    path = Path(path)
    want, _ = read_exr_header(path)  # FileNotFoundError / ValueError for a missing file or a damaged header
    out: dict[str, np.ndarray] = {}
    shape = None
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            for part in f.parts:
                (x0, y0), (x1, y1) = np.asarray(part.header["dataWindow"][0]), np.asarray(part.header["dataWindow"][1])
                size = (int(y1 - y0 + 1), int(x1 - x0 + 1))
                for name, chan in part.channels.items():
                    px = np.asarray(chan.pixels)
                    if px.shape != size or (shape is not None and px.shape != shape):
                        raise ValueError(f"{path}: channel {name!r} has shape {px.shape}, the image is {shape or size}")
                    shape = px.shape
                    out[name] = px if as_stored else px.astype(np.float32, copy=False)
    except ValueError:
        raise
    except Exception as e:  # OpenEXR raises bare exceptions for truncated or non-EXR files
        raise ValueError(f"{path}: not a readable EXR file ({e})") from e
    if sorted(out) != want:
        lost = sorted(set(want) - set(out))
        raise ValueError(f"{path}: corrupt pixel data: {len(lost)} of the {len(want)} channels in its header could not "
                         f"be decoded ({', '.join(lost[:4])}{', …' if len(lost) > 4 else ''})")
    return out


def read_exr_header(path: str | os.PathLike) -> tuple[list[str], dict[str, Any]]:
    """Channel names (sorted, every part) and the non-structural header attributes of the first part.

    Reads the header only (no pixels). Raises like :func:`read_exr`.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such EXR file")
    try:
        with OpenEXR.File(str(path), header_only=True) as f:
            channels = sorted(c.name for part in f.parts for c in part.header["channels"])
            attrs = {k: v for k, v in f.parts[0].header.items() if k not in _STRUCTURAL}
    except Exception as e:  # noqa: BLE001 - OpenEXR raises bare exceptions for damaged files
        raise ValueError(f"{path}: not a readable EXR header ({e})") from e
    return channels, attrs


def write_exr(path: str | os.PathLike, channels: dict[str, np.ndarray], *, half: tuple[str, ...] = (),
              attributes: dict[str, Any] | None = None) -> None:
    """Write a single-part, ZIP-compressed EXR atomically (temp file, then rename).

    Args:
        path: destination ``.exr``.
        channels: ``{name: array (H, W)}``; all the same shape. Stored as 32-bit float unless the
            name is in ``half`` (16-bit; only for values known to stay below 65504).
        half: channel names to store as half floats.
        attributes: extra header attributes (a float32 (4, 4) array is stored as M44f, (3, 3) as M33f,
            a float or numpy floating scalar as a (32-bit) float, an int as an int, a str as a string attribute),
            e.g. the camera of :func:`dataformat.cameras.exr_camera_attributes`, or the exposure
            (:data:`dataformat.beauty.EXPOSURE_ATTRIBUTE`).
    """
    path = Path(path)
    if not channels:
        raise ValueError(f"{path}: no channels to write")
    shapes = {np.shape(v) for v in channels.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ValueError(f"{path}: channels must all be 2-D arrays of one shape, got {sorted(shapes)}")
    clash = sorted(set(attributes or {}) & _STRUCTURAL)
    if clash:
        raise ValueError(f"{path}: attributes {clash} are structural EXR header fields")
    data = {}
    for name, arr in channels.items():
        dt = np.float16 if name in half else np.float32
        data[name] = np.ascontiguousarray(arr, dtype=dt)
    # The OpenEXR binding reads an array attribute's buffer in memory order, ignoring strides: a transposed
    # view would be stored untransposed. Copy every array to C order first.
    # numpy scalars (np.float32 ...) are not attribute types of the binding: store them as Python scalars
    attrs = {k: np.ascontiguousarray(v) if isinstance(v, np.ndarray) else v.item() if isinstance(v, np.generic) else v
             for k, v in (attributes or {}).items()}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **attrs}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, data) as f:
            f.write(str(tmp))
