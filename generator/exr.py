"""Reading and writing multi-channel EXR files (pure Python, OpenEXR; no bpy).

Channel names follow DESIGN.md (``R G B``, ``depth.Z``, ``normal.X`` …). Blender 5.0 writes one EXR
*part* per pass; :func:`read_exr` reads every part and merges their channels, so files written by
Blender and by :func:`write_exr` read the same way.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenEXR

PASS_CHANNELS: dict[str, tuple[str, ...]] = {
    "rgb": ("R", "G", "B"),
    "depth": ("depth.Z",),
    "normal": ("normal.X", "normal.Y", "normal.Z"),
    "diffuse": ("diffuse.R", "diffuse.G", "diffuse.B"),
    "specular": ("specular.R", "specular.G", "specular.B"),
    "roughness": ("roughness.Y",),
    "ior": ("ior.Y",),
    "emitter": ("emitter.Y",),
    "instance": ("instance.Y",),
}
"""EXR channel names of every pass (DESIGN.md's table), in channel order: the one copy of that table."""


def read_exr(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read every channel of every part of an EXR file.

    Args:
        path: the ``.exr`` file.

    Returns:
        ``{channel_name: float32 array (H, W)}`` with the channel names as stored (a part's name is
        not prefixed). Raises ``ValueError`` naming the file if it cannot be read or if two parts
        disagree on the image size.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such EXR file")
    out: dict[str, np.ndarray] = {}
    shape = None
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            for part in f.parts:
                for name, chan in part.channels.items():
                    px = np.asarray(chan.pixels, dtype=np.float32)
                    if shape is None:
                        shape = px.shape
                    elif px.shape != shape:
                        raise ValueError(f"{path}: channel {name!r} has shape {px.shape}, others {shape}")
                    out[name] = px
    except ValueError:
        raise
    except Exception as e:  # OpenEXR raises bare exceptions for truncated or non-EXR files
        raise ValueError(f"{path}: not a readable EXR file ({e})") from e
    return out


def write_exr(path: str | os.PathLike, channels: dict[str, np.ndarray], *, half: tuple[str, ...] = ()) -> None:
    """Write a single-part, ZIP-compressed EXR atomically (temp file, then rename).

    Args:
        path: destination ``.exr``.
        channels: ``{name: array (H, W)}``; all the same shape. Stored as 32-bit float unless the
            name is in ``half`` (16-bit; only for values known to stay below 65504).
        half: channel names to store as half floats.
    """
    path = Path(path)
    if not channels:
        raise ValueError(f"{path}: no channels to write")
    shapes = {np.shape(v) for v in channels.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ValueError(f"{path}: channels must all be 2-D arrays of one shape, got {sorted(shapes)}")
    data = {}
    for name, arr in channels.items():
        dt = np.float16 if name in half else np.float32
        data[name] = np.ascontiguousarray(arr, dtype=dt)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with OpenEXR.File(header, data) as f:
            f.write(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
