"""Blender's passes and Shader AOVs → the dataset's channels (``dataformat.PASS_CHANNELS``), and the EXR read-back.

The one place Blender's channel names (``Combined.R``, ``Depth.Z``, ``Normal.X``, ``Object Index.X``,
``Emission.R``, the AOVs ``diffuse.R`` … ``roughness.X``) meet the dataset's (``R``, ``depth.Z``, ``normal.X``,
``instance.Y``, ``roughness.Y`` …). The conversions are pure numpy; only :func:`render_to_channels` needs bpy (it
imports it when called), so this module imports without Blender.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from dataformat.exr import read_exr
from generator.spec.camera import normals_world_to_cam

VIEW_LAYER = "ViewLayer"
"""The view layer of every scene (``new_scene``); its name prefixes the channels of a render's EXR."""
AOVS = {
    "normal": "COLOR",
    "diffuse": "COLOR",
    "specular": "COLOR",
    "roughness": "VALUE",
    "ior": "VALUE",
    "emitter": "VALUE",
}
"""Shader AOVs: pass name -> AOV type. Only those in spec.passes are created (:func:`add_aovs`)."""
NO_HIT_DEPTH = 1e9
"""Blender's Depth pass holds 1e10 where the ray hits nothing; DESIGN.md stores 0 there."""


def add_aovs(scene, names: list[str]) -> None:
    """Declare the Shader AOVs ``names`` (keys of ``AOVS``) on the view layer."""
    vl = scene.view_layers[VIEW_LAYER]
    for name, kind in AOVS.items():
        if name in names and name not in vl.aovs:
            aov = vl.aovs.add()
            aov.name, aov.type = name, kind


def set_exr_output(scene) -> None:
    """A render writes one multi-layer 32-bit float EXR, uncompressed (:func:`render_to_channels` reads it back)."""
    im = scene.render.image_settings
    im.media_type = "MULTI_LAYER_IMAGE"
    im.color_depth = "32"
    # the render's EXR is a temp file read back once (render_to_channels): uncompressed, it writes and reads faster
    # than with ZIP (a 256² swatch's label render, bpy 5.0.1)
    im.exr_codec = "NONE"


def render_to_channels(scene, workdir: str | os.PathLike) -> dict[str, np.ndarray]:
    """Render the current settings to a multi-layer EXR in ``workdir`` and read it back.

    Headless Blender keeps no pixels in memory, so this goes through a file (removed afterwards).

    Returns:
        ``{"<Pass>.<chan>": float32 (H, W)}`` with the ``ViewLayer.`` prefix stripped, e.g.
        ``"Combined.R"``, ``"Depth.Z"``, ``"Normal.X"``, ``"Object Index.X"``, ``"Emission.R"``,
        ``"diffuse.R"``, ``"roughness.X"``.
    """
    from generator.render.blender import bpy

    fd, path = tempfile.mkstemp(suffix=".exr", dir=workdir)
    os.close(fd)
    try:
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        raw = read_exr(path)
    finally:
        Path(path).unlink(missing_ok=True)
    prefix = VIEW_LAYER + "."
    return {k.removeprefix(prefix): v for k, v in raw.items()}


# ----------------------------------------------------------------------------------------------------
# Pure conversions (no bpy): Blender pass channels -> DESIGN.md channels
# ----------------------------------------------------------------------------------------------------
def beauty_channels(raw: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``R G B`` (H, W) float32 linear from a beauty render's ``Combined.*`` channels."""
    return {c: raw[f"Combined.{c}"].astype(np.float32) for c in "RGB"}


def instance_channel(raw: dict[str, np.ndarray]) -> np.ndarray:
    """``instance.Y`` (H, W) float32: the object index of a render with the ``Object Index`` pass (0 = background)."""
    return np.rint(raw["Object Index.X"]).astype(np.float32)


def label_channels(raw: dict[str, np.ndarray], passes: list[str], T_world_cam: np.ndarray | None) -> dict:
    """DESIGN.md label channels (H, W) float32 from a label render's channels.

    Args:
        raw: ``render_to_channels`` output of the label render (``Depth.Z``, ``Normal.XYZ`` world space,
            ``Object Index.X``, ``Emission.RGB``, AOVs ``diffuse.RGB``, ``specular.RGB``, ``roughness.X``,
            ``ior.X``, ``emitter.X``).
        passes: the spec's planned passes; only these are returned (``rgb`` is not a label).
        T_world_cam: (4, 4) OpenCV camera-to-world pose used to rotate normals into the camera frame;
            None for flat swatches, whose normal AOV is already in the swatch frame.

    Returns:
        ``depth.Z`` (z along the optical axis, m; 0 = no hit), ``normal.X/Y/Z`` (unit, OpenCV camera frame;
        0 on background), material AOVs as stored, ``emitter.Y`` = 1 where the first hit is an emissive
        surface (emitter AOV > 0) or a light (Emission pass > 0; lights carry no AOV), ``instance.Y`` =
        object index (0 = background).
    """
    out: dict[str, np.ndarray] = {}
    if "depth" in passes:
        z = raw["Depth.Z"]
        out["depth.Z"] = np.where(z < NO_HIT_DEPTH, z, 0.0).astype(np.float32)
    if "normal" in passes:
        if T_world_cam is None:
            # (H, W, 3) swatch frame: the AOV carries the library's unit normal texture as is (no renormalising,
            # which would change last bits)
            n = np.stack([raw[f"normal.{c}"] for c in "RGB"], axis=-1)
        else:
            n = normals_world_to_cam(np.stack([raw[f"Normal.{c}"] for c in "XYZ"], axis=-1), T_world_cam)
        for i, c in enumerate("XYZ"):
            out[f"normal.{c}"] = n[..., i].astype(np.float32)
    for name in ("diffuse", "specular"):
        if name in passes:
            for c in "RGB":
                out[f"{name}.{c}"] = raw[f"{name}.{c}"].astype(np.float32)
    for name in ("roughness", "ior"):
        if name in passes:
            out[f"{name}.Y"] = raw[f"{name}.X"].astype(np.float32)
    if "emitter" in passes:
        emission = raw["Emission.R"] + raw["Emission.G"] + raw["Emission.B"]
        out["emitter.Y"] = ((raw["emitter.X"] > 0) | (emission > 0)).astype(np.float32)
    if "instance" in passes:
        out["instance.Y"] = instance_channel(raw)
    return out
