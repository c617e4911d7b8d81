"""The Blender renderer (:class:`BlenderRenderer`, a ``generator.render.Renderer``): Cycles settings, the device,
and the two renders of a frame.

Two renders per frame (DESIGN.md, measured bpy facts):

* **beauty** — ``render.samples`` spp, ``render.max_bounces``, no caustics, OpenImageDenoise (guides not
  prefiltered) when ``render.denoise``, Blender's default pixel filter; only the Combined pass is used.
* **labels** — ``render.label_samples`` (1) spp, no bounces, no denoising, a box pixel filter
  ``_LABEL_FILTER_PX`` wide, so every label is the first hit of the ray through the pixel centre (no
  edge blending). Depth, world normal, object index and Emission passes, plus Shader AOVs that carry
  the exact BSDF parameters (``diffuse``, ``specular``, ``roughness``, ``ior``, ``emitter``), wired from
  the same node sockets that feed the Principled BSDF (:mod:`.materials`).

Blender pass channels → DESIGN.md channels in :mod:`.channels`; the scene itself in :mod:`.scene`.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path
from types import TracebackType

import numpy as np

from generator.render.base import Channels, frame_seed
from generator.render.blender import bpy
from generator.render.blender.channels import (
    VIEW_LAYER,
    beauty_channels,
    instance_channel,
    label_channels,
    render_to_channels,
)
from generator.render.blender.scene import (
    add_ortho_camera,
    add_part,
    build_scene,
    new_scene,
    set_camera_pose,
    set_sky,
)
from generator.spec import FlatSceneSpec, PlanePart, RenderSpec, SceneSpec

#: Box pixel-filter width (pixels) of the label render: Cycles' minimum, so the single sample is within
#: ±0.005 px of the pixel centre.
_LABEL_FILTER_PX = 0.01


def set_device(scene, device: str) -> str:
    """Select the Cycles device: ``"cpu"``, or ``"gpu"`` (OptiX, CUDA, HIP, oneAPI or Metal, first found).

    Returns the device actually used (``"cpu"`` when no GPU backend has a device; a warning is the
    caller's business).
    """
    if device not in ("cpu", "gpu"):
        raise ValueError(f"--device: expected 'cpu' or 'gpu', got {device!r}")
    scene.cycles.device = "CPU"
    if device == "cpu":
        return "cpu"
    prefs = bpy.context.preferences.addons["cycles"].preferences
    for backend in ("OPTIX", "CUDA", "HIP", "ONEAPI", "METAL"):
        try:
            prefs.compute_device_type = backend
        except TypeError:  # backend not compiled in
            continue
        prefs.get_devices()
        gpus = [d for d in prefs.devices if d.type == backend]
        if gpus:
            for d in prefs.devices:
                d.use = d.type == backend
            scene.cycles.device = "GPU"
            return f"gpu:{backend.lower()}"
    return "cpu"


def configure_beauty(scene, render: RenderSpec, seed: int, *, object_index: bool = False) -> None:
    """Beauty settings: ``render.samples``, ``render.denoise``, ``render.max_bounces``; Cycles seed ``seed``.
    ``object_index``: also the ``Object Index`` pass (Cycles writes it from the first sample; exposure metering)."""
    c = scene.cycles
    c.samples = int(render.samples)
    c.use_denoising = bool(render.denoise)
    if c.use_denoising:
        c.denoiser = "OPENIMAGEDENOISE"
        # the albedo and normal guides go to the denoiser as rendered, not denoised first ("ACCURATE", Blender's
        # default, runs OIDN on each of them too): on a furnished room at 160×120 and 16 spp that prefiltering was
        # a large part of a frame's beauty, the denoiser itself a small one
        c.denoising_prefilter = "FAST"
    c.max_bounces = int(render.max_bounces)
    for name in ("diffuse_bounces", "glossy_bounces", "transmission_bounces", "volume_bounces"):
        setattr(c, name, int(render.max_bounces))
    c.transparent_max_bounces = max(8, int(render.max_bounces))
    # no caustics: light that reaches a diffuse surface through a specular bounce (off a mirror, through glass) is
    # not traced; sun and sky still light a room through its window panes, by shadow rays (glass casts no shadow,
    # add_part). At 16 spp such paths are fireflies, and leaving them out also shortens a room frame's beauty.
    c.caustics_reflective = c.caustics_refractive = False
    c.pixel_filter_type = "BLACKMAN_HARRIS"
    c.filter_width = 1.5
    c.seed = int(seed) % (2**31)
    vl = scene.view_layers[VIEW_LAYER]
    vl.use_pass_combined = True
    vl.use_pass_z = vl.use_pass_normal = vl.use_pass_emit = False
    vl.use_pass_object_index = bool(object_index)


def configure_labels(scene, render: RenderSpec, seed: int) -> None:
    """Label settings: ``render.label_samples`` spp, no bounces, no denoising, centre-sampling box filter."""
    c = scene.cycles
    c.samples = int(render.label_samples)
    c.use_denoising = False
    c.max_bounces = 0
    for name in ("diffuse_bounces", "glossy_bounces", "transmission_bounces", "volume_bounces"):
        setattr(c, name, 0)
    c.transparent_max_bounces = 0
    c.pixel_filter_type = "BOX"
    c.filter_width = _LABEL_FILTER_PX
    c.seed = int(seed) % (2**31)
    vl = scene.view_layers[VIEW_LAYER]
    vl.use_pass_combined = True
    vl.use_pass_z = vl.use_pass_normal = vl.use_pass_object_index = vl.use_pass_emit = True



def measure_sky(elevation: float, *, disc: bool, samples: int = 256) -> float:
    """Horizontal irradiance (W/m^2, Blender units) of the sky of ``set_sky`` (air, aerosol, ozone 1, strength 1)
    at a sun elevation (rad), with (``disc``) or without the sun disc: E = pi L of a white Lambertian plane
    (base 1, no specular, direct light only) seen from above, averaged over a 16 x 16 orthographic render."""
    from generator.spec import SkySpec

    scene = new_scene(16, 16)
    sky = SkySpec(time_of_day=12.0, latitude_deg=0.0, day_of_year=80, north_azimuth=0.0, sun_elevation=elevation,
                  sun_azimuth=0.0, air_density=1.0, aerosol_density=1.0, ozone_density=1.0, strength=1.0)
    set_sky(scene, sky)
    scene.world.node_tree.nodes["Sky Texture"].sun_disc = bool(disc)
    mat = bpy.data.materials.new("white")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    bsdf.inputs["Roughness"].default_value = 1.0
    identity = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
    add_part("plane", PlanePart(T_world_part=identity, dims=(1000.0, 1000.0)), mat, 1)
    add_ortho_camera(scene, 1.0)
    c = scene.cycles
    c.samples, c.use_denoising, c.max_bounces = int(samples), False, 0
    with tempfile.TemporaryDirectory() as d:
        ch = render_to_channels(scene, d)
    lum = 0.2126 * ch["Combined.R"] + 0.7152 * ch["Combined.G"] + 0.0722 * ch["Combined.B"]
    return float(math.pi * lum.mean())


class BlenderScene:
    """A scene spec built in this process's Blender session (``BlenderRenderer.open``): a ``generator.render``
    ``OpenScene``. Renders go through EXR files in a temp directory of its own, outside the dataset (nothing is
    left there on kill -9), removed by :meth:`close`."""

    def __init__(self, spec: SceneSpec, device: str = "cpu"):
        self.spec = spec
        self.scene, self.camera = build_scene(spec)
        self.device = set_device(self.scene, device)
        self._work = Path(tempfile.mkdtemp(prefix="generator_render_"))
        try:
            if not isinstance(spec, FlatSceneSpec):
                # Cycles syncs the scene (BVH, shaders, images) on its first render; a throwaway label render (1 spp,
                # no bounces) does that here, so the beauty seconds of each frame are its own. A flat swatch renders
                # once: nothing to warm up.
                configure_labels(self.scene, spec.render, frame_seed(spec, 0))
                render_to_channels(self.scene, self._work)
        except BaseException:
            self.close()
            raise

    def _pose(self, frame: int) -> np.ndarray | None:
        """(4, 4) OpenCV camera-to-world pose of a room's frame, set on the camera; None for a flat swatch."""
        if isinstance(self.spec, FlatSceneSpec):
            if frame != 0:
                raise ValueError(f"{self.spec.scene_id}: frame {frame}: a flat swatch has the single frame 0")
            return None
        T = np.asarray(self.spec.camera.T_world_cam[frame], dtype=np.float64).reshape(4, 4)
        set_camera_pose(self.camera, T)
        return T

    def beauty(self, frame: int, *, instance: bool = False) -> Channels:
        """``R G B`` (+ ``instance.Y``) of a room's frame under ``spec.render`` and the frame's seed."""
        if isinstance(self.spec, FlatSceneSpec):
            raise ValueError(f"{self.spec.scene_id}: a flat swatch has no beauty")
        self._pose(frame)
        configure_beauty(self.scene, self.spec.render, frame_seed(self.spec, frame), object_index=instance)
        raw = render_to_channels(self.scene, self._work)
        out = beauty_channels(raw)
        if instance:
            out["instance.Y"] = instance_channel(raw)
        return out

    def labels(self, frame: int) -> Channels:
        """The label channels of ``spec.passes`` (``channels.label_channels``); a flat swatch's rows run along +y."""
        T = self._pose(frame)
        configure_labels(self.scene, self.spec.render, frame_seed(self.spec, frame))
        raw = render_to_channels(self.scene, self._work)
        if T is None:
            raw = {k: v[::-1] for k, v in raw.items()}  # Blender's top row is +y; swatch rows run along +y
        return label_channels(raw, list(self.spec.passes), T)

    def close(self) -> None:
        shutil.rmtree(self._work, ignore_errors=True)

    def __enter__(self) -> BlenderScene:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class BlenderRenderer:
    """``generator.render.Renderer`` on Blender's Cycles, in this process. bpy's state leaks from scene to scene
    (memory, and crashes after many), so a process opens one room (or a few flat swatches, each in a fresh
    factory-settings session)."""

    def open(self, spec: SceneSpec, *, device: str = "cpu") -> BlenderScene:
        """Build ``spec`` in a fresh Blender session on ``device`` (``"cpu"`` or ``"gpu"``)."""
        return BlenderScene(spec, device)
