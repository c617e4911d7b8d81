"""Realise a scene spec in Blender and render it with Cycles (the ONLY module that imports bpy).

The scene is data (``generator.spec``); this module translates it into bpy objects, by type, and
renders. Nothing here is ground truth: the worker exports poses, intrinsics and pass layout from the
spec and only takes *pixels* from Blender.

Two renders per frame (DESIGN.md, measured bpy facts):

* **beauty** — ``render.samples`` spp, ``render.max_bounces``, no caustics, OpenImageDenoise (guides not
  prefiltered) when ``render.denoise``, Blender's default pixel filter; only the Combined pass is used.
* **labels** — ``render.label_samples`` (1) spp, no bounces, no denoising, a box pixel filter
  ``_LABEL_FILTER_PX`` wide, so every label is the first hit of the ray through the pixel centre (no
  edge blending). Depth, world normal, object index and Emission passes, plus Shader AOVs that carry
  the exact BSDF parameters (``diffuse``, ``specular``, ``roughness``, ``ior``, ``emitter``), wired from
  the same node sockets that feed the Principled BSDF.

The Principled BSDF uses single-scattering ``GGX`` (``_DISTRIBUTION``), the lobe of the benchmark's
BRDF, rather than Blender's default multiscatter GGX.

The backend receives the typed spec (``generator.spec`` dataclasses) and translates it by type:
:func:`build_scene` is a ``functools.singledispatch`` over the scene family (``RoomSceneSpec``,
``FlatSceneSpec``); the string-tagged parts of a spec dispatch through :class:`TagDispatch` registries, one
function per tag — part shapes (``PART_MESHES``, meshes from ``generator.meshes``), light types (``LIGHTS``) and
texture types (``TEXTURES``).
An unknown family, shape or type is a clear error naming it and the known ones. Library materials
(``generator.svbrdf``: flat swatches, room surfaces) become image textures (``build_library_material``) looked up
through every mesh's UV layer in metres (``uv_metres``). Name mappings (spec → bpy) live in one table each:
``_PRINCIPLED_INPUTS`` (material fields → Principled BSDF inputs), ``_LIGHT_FIELDS`` (light fields → bpy light
data), ``_AOVS`` (passes → AOV types); Blender pass channels → DESIGN.md channels in
``generator.worker.label_channels``.
"""

from __future__ import annotations

import functools
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dataformat.exr import read_exr
from generator.camera import blender_matrix_world
from generator.materials import f0_dielectric
from generator.meshes import part_mesh, uv_origin
from generator.passes import emits
from generator.shapes import SHAPE_DIMS
from generator.spec import (
    FlatSceneSpec,
    LightSpec,
    MaterialSpec,
    PartSpec,
    RenderSpec,
    RoomSceneSpec,
    SceneSpec,
    TextureSpec,
)
from generator.svbrdf import SVBRDFMaps, generate_maps


def _import_bpy():
    try:
        import bpy
        import mathutils  # ships with bpy
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "generator.blender_backend needs Blender's Python module bpy 5.0.1 (built against numpy 1.x). "
            "Install it with `make setup`, or `.venv/bin/pip install bpy==5.0.1 numpy==1.26.4` "
            f"(Python 3.11 only). Original error: {e}"
        ) from e
    return bpy, mathutils


bpy, mathutils = _import_bpy()


class TagDispatch:
    """One function per value of a spec's string tag (a part's ``shape``, a light's ``type`` …).

    ``@table.register("box")`` adds the function for a tag; ``table(tag, *args)`` calls it, and an unknown
    tag raises ``ValueError`` naming what was looked up, the tag and the known tags.

    Example:
        >>> shapes = TagDispatch("part shape")
        >>> @shapes.register("box")
        ... def _(dims):
        ...     return len(dims)
        >>> shapes("box", (1, 2, 3))
        3
        >>> shapes("torus", (1,))
        Traceback (most recent call last):
        ...
        ValueError: unknown part shape 'torus' (expected one of ['box'])
    """

    def __init__(self, what: str):
        self.what = what
        self.table: dict[str, Callable] = {}

    def register(self, tag: str) -> Callable[[Callable], Callable]:
        def add(fn: Callable) -> Callable:
            self.table[tag] = fn
            return fn

        return add

    def __call__(self, tag: str, *args, where: str = ""):
        fn = self.table.get(tag)
        if fn is None:
            prefix = f"{where}: " if where else ""
            raise ValueError(f"{prefix}unknown {self.what} {tag!r} (expected one of {sorted(self.table)})")
        return fn(*args)

    def __contains__(self, tag: str) -> bool:
        return tag in self.table

#: Box pixel-filter width (pixels) of the label render: Cycles' minimum, so the single sample is within
#: ±0.005 px of the pixel centre.
_LABEL_FILTER_PX = 0.01
#: Shader AOVs: pass name -> AOV type. Only those in spec.passes are created.
_AOVS = {
    "normal": "COLOR",
    "diffuse": "COLOR",
    "specular": "COLOR",
    "roughness": "VALUE",
    "ior": "VALUE",
    "emitter": "VALUE",
}
#: Spec material field -> Principled BSDF input (Blender 5.0 names).
_PRINCIPLED_INPUTS = {
    "metallic": "Metallic",
    "ior": "IOR",
    "specular_ior_level": "Specular IOR Level",
    "specular_tint": "Specular Tint",
    "transmission": "Transmission Weight",
    "emission_color": "Emission Color",
    "emission_strength": "Emission Strength",
}
_VIEW_LAYER = "ViewLayer"
#: Principled BSDF microfacet distribution: single-scattering GGX, the lobe of the benchmark's BRDF (thesis
#: eq. 14); Blender's default "MULTI_GGX" adds multiple-scattering energy that eq. 14 does not model.
_DISTRIBUTION = "GGX"


# ----------------------------------------------------------------------------------------------------
# Scene reset and render settings
# ----------------------------------------------------------------------------------------------------
def new_scene(width: int, height: int):
    """Empty the Blender session and return a Cycles scene of the given size (pixels)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.render.resolution_x = int(width)
    scene.render.resolution_y = int(height)
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"  # Combined is scene-linear regardless; keep it explicit
    scene.cycles.use_adaptive_sampling = False
    # keep Cycles' synced geometry and BVH between renders (only the camera and render settings change between
    # a room's renders); furnished rooms hold hundreds of part objects, whose sync dominated every render
    scene.render.use_persistent_data = True
    scene.cycles.use_animated_seed = False
    im = scene.render.image_settings
    im.media_type = "MULTI_LAYER_IMAGE"
    im.color_depth = "32"
    # the render's EXR is a temp file read back once (render_to_channels): uncompressed, it wrote and read 0.05 s
    # faster a 256² swatch's label render (0.23 s with ZIP; bpy 5.0.1, 2 cores)
    im.exr_codec = "NONE"
    scene.world = bpy.data.worlds.new("world")
    set_world(scene, (0.0, 0.0, 0.0), 0.0)
    return scene


def set_world(scene, color, strength: float) -> None:
    """Uniform background (environment) of linear ``color`` × ``strength``; black by default."""
    bg = scene.world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*[float(c) for c in color], 1.0)
    bg.inputs["Strength"].default_value = float(strength)
    scene.world.color = tuple(float(c) for c in color)


SKY_MAP_RESOLUTION = 256
"""Width (texels) of the world importance map of a sky (the map is that by half). The sky without its disc is smooth
(the sun is a sun light), so 256 samples it as well as Blender's automatic 1024: on a sunlit default room at 160×120
and 16 spp the mean beauty moved 0.1 % (within the noise), and the map's build, paid on the scene's first render and
on every frame, fell from ~2.2 s to ~0.2 s of the first render and ~0.3 s a frame (bpy 5.0.1, 2 cores)."""


def set_sky(scene, sky) -> None:
    """Background = Blender 5.0's physical sky (``MULTIPLE_SCATTERING``) without its sun disc (the sun is a sun
    light of the scene), sun at ``sky.sun_elevation`` / ``sky.sun_azimuth`` (``_SKY_ROTATION``), times
    ``sky.strength``."""
    tree = scene.world.node_tree
    bg = tree.nodes["Background"]
    node = tree.nodes.new("ShaderNodeTexSky")
    node.sky_type = "MULTIPLE_SCATTERING"
    node.sun_disc = False
    node.sun_elevation = float(sky.sun_elevation)
    node.sun_rotation = _SKY_ROTATION(float(sky.sun_azimuth))
    node.air_density = float(sky.air_density)
    node.aerosol_density = float(sky.aerosol_density)
    node.ozone_density = float(sky.ozone_density)
    tree.links.new(bg.inputs["Color"], node.outputs["Color"])
    bg.inputs["Strength"].default_value = float(sky.strength)
    # the importance map Cycles samples the world by: SKY_MAP_RESOLUTION instead of Blender's automatic 1024
    scene.world.cycles.sampling_method = "MANUAL"
    scene.world.cycles.sample_map_resolution = SKY_MAP_RESOLUTION


def _SKY_ROTATION(azimuth: float) -> float:
    """Blender's sky ``sun_rotation`` for a sun at world azimuth ``azimuth`` (rad, counter-clockwise from +x):
    pi/2 - azimuth (measured on bpy 5.0.1: a camera looking along +x sees the sky brightest at rotation 90 deg,
    one looking along +y at rotation 0; test_blender_room.py::test_sky_sun_direction checks it)."""
    return math.pi / 2 - azimuth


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
    add_part("plane", PartSpec(shape="plane", T_world_part=tuple(tuple(float(i == j) for j in range(4))
                                                                 for i in range(4)), dims=(1000.0, 1000.0)), mat, 1)
    add_ortho_camera(scene, 1.0)
    c = scene.cycles
    c.samples, c.use_denoising, c.max_bounces = int(samples), False, 0
    with tempfile.TemporaryDirectory() as d:
        ch = render_to_channels(scene, d)
    lum = 0.2126 * ch["Combined.R"] + 0.7152 * ch["Combined.G"] + 0.0722 * ch["Combined.B"]
    return float(math.pi * lum.mean())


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
        # 1.5 of a frame's 5.5 s of beauty (one core), the denoiser itself ~0.1 s
        c.denoising_prefilter = "FAST"
    c.max_bounces = int(render.max_bounces)
    for name in ("diffuse_bounces", "glossy_bounces", "transmission_bounces", "volume_bounces"):
        setattr(c, name, int(render.max_bounces))
    c.transparent_max_bounces = max(8, int(render.max_bounces))
    # no caustics: light that reaches a diffuse surface through a specular bounce (off a mirror, through glass) is
    # not traced; sun and sky still light a room through its window panes, by shadow rays (glass casts no shadow,
    # add_part). At 16 spp such paths are fireflies, and leaving them out took ~10 % off a room frame's beauty.
    c.caustics_reflective = c.caustics_refractive = False
    c.pixel_filter_type = "BLACKMAN_HARRIS"
    c.filter_width = 1.5
    c.seed = int(seed) % (2**31)
    vl = scene.view_layers[_VIEW_LAYER]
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
    vl = scene.view_layers[_VIEW_LAYER]
    vl.use_pass_combined = True
    vl.use_pass_z = vl.use_pass_normal = vl.use_pass_object_index = vl.use_pass_emit = True


def add_aovs(scene, names: list[str]) -> None:
    """Declare the Shader AOVs ``names`` (keys of ``_AOVS``) on the view layer."""
    vl = scene.view_layers[_VIEW_LAYER]
    for name, kind in _AOVS.items():
        if name in names and name not in vl.aovs:
            aov = vl.aovs.add()
            aov.name, aov.type = name, kind


def render_to_channels(scene, workdir: str | os.PathLike) -> dict[str, np.ndarray]:
    """Render the current settings to a multi-layer EXR in ``workdir`` and read it back.

    Headless Blender keeps no pixels in memory, so this goes through a file (removed afterwards).

    Returns:
        ``{"<Pass>.<chan>": float32 (H, W)}`` with the ``ViewLayer.`` prefix stripped, e.g.
        ``"Combined.R"``, ``"Depth.Z"``, ``"Normal.X"``, ``"Object Index.X"``, ``"Emission.R"``,
        ``"diffuse.R"``, ``"roughness.X"``.
    """
    fd, path = tempfile.mkstemp(suffix=".exr", dir=workdir)
    os.close(fd)
    try:
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        raw = read_exr(path)
    finally:
        Path(path).unlink(missing_ok=True)
    prefix = _VIEW_LAYER + "."
    return {k.removeprefix(prefix): v for k, v in raw.items()}


# ----------------------------------------------------------------------------------------------------
# Node-graph helpers: closed-form textures from Math / Vector Math / Mix nodes only
# ----------------------------------------------------------------------------------------------------
class _Graph:
    """Small expression builder over a shader node tree; operands are sockets or Python numbers."""

    def __init__(self, tree):
        self.tree = tree
        self.nodes = tree.nodes
        self.links = tree.links

    def _feed(self, socket, value) -> None:
        if hasattr(value, "is_output"):  # a node socket
            self.links.new(socket, value)
        else:
            socket.default_value = value

    def math(self, op: str, a, b=None, c=None):
        node = self.nodes.new("ShaderNodeMath")
        node.operation = op
        node.use_clamp = False
        for i, v in enumerate((a, b, c)):
            if v is not None:
                self._feed(node.inputs[i], v)
        return node.outputs[0]

    def vmath(self, op: str, a, b=None):
        node = self.nodes.new("ShaderNodeVectorMath")
        node.operation = op
        for i, v in enumerate((a, b)):
            if v is not None:
                self._feed(node.inputs[i], tuple(v) if isinstance(v, (list, tuple, np.ndarray)) else v)
        return node.outputs["Value" if op in ("DOT_PRODUCT", "LENGTH", "DISTANCE") else "Vector"]

    def xyz(self, vec):
        node = self.nodes.new("ShaderNodeSeparateXYZ")
        self.links.new(node.inputs[0], vec)
        return node.outputs[0], node.outputs[1], node.outputs[2]

    def rgb(self, color):
        node = self.nodes.new("ShaderNodeRGB")
        node.outputs[0].default_value = (*[float(x) for x in color], 1.0)
        return node.outputs[0]

    def value(self, x: float):
        node = self.nodes.new("ShaderNodeValue")
        node.outputs[0].default_value = float(x)
        return node.outputs[0]

    def mix_color(self, factor, a, b):
        """``a·(1−factor) + b·factor`` per channel (Mix node, RGBA, blend MIX, factor unclamped)."""
        node = self.nodes.new("ShaderNodeMix")
        node.data_type = "RGBA"
        node.blend_type = "MIX"
        node.clamp_factor = False
        node.clamp_result = False
        self._feed(node.inputs["Factor"], factor)
        self._feed(node.inputs[6], a)  # A (RGBA)
        self._feed(node.inputs[7], b)  # B (RGBA)
        return node.outputs[2]  # Result (RGBA)

    def mix_value(self, factor, a: float, b: float):
        """``a + (b − a)·factor`` (Math MULTIPLY_ADD)."""
        return self.math("MULTIPLY_ADD", factor, float(b) - float(a), float(a))

    def scale_color(self, color, s: float):
        """``color·s`` per channel."""
        if s == 1.0:
            return color
        return self.mix_color(float(s), self.rgb((0.0, 0.0, 0.0)), color)

    def aov(self, name: str, socket=None, *, value=None) -> None:
        node = self.nodes.new("ShaderNodeOutputAOV")
        node.aov_name = name
        is_color = _AOVS[name] == "COLOR"
        target = node.inputs["Color" if is_color else "Value"]
        if socket is not None:
            self.links.new(target, socket)
        else:
            target.default_value = (*value, 1.0) if is_color else float(value)


TEXTURES = TagDispatch("material texture type")
"""TextureSpec.type -> node graph of the mix factor v(p): ``(graph, texture, p socket) -> float socket``."""


@TEXTURES.register("checker")
def _checker(g: _Graph, tex: TextureSpec, p):
    """``(floor(s x + φx) + floor(s y + φy) + floor(s z + φz)) mod 2``."""
    s = float(tex.scale)
    cells = [g.math("FLOOR", g.math("MULTIPLY_ADD", c, s, float(phi))) for c, phi in zip(g.xyz(p), tex.phases)]
    return g.math("FLOORED_MODULO", g.math("ADD", g.math("ADD", cells[0], cells[1]), cells[2]), 2.0)


@TEXTURES.register("bands")
def _bands(g: _Graph, tex: TextureSpec, p):
    """``clamp(0.5 + A0 sin(k0·p + A1 sin(k1·p + φ1) + φ0), 0, 1)``."""
    k, a, phi = tex.wavevectors, tex.amplitudes, tex.phases
    warp = g.math("MULTIPLY", g.math("SINE", g.math("ADD", g.vmath("DOT_PRODUCT", p, k[1]), float(phi[1]))), a[1])
    arg = g.math("ADD", g.math("ADD", g.vmath("DOT_PRODUCT", p, k[0]), warp), float(phi[0]))
    return _clamp01(g, g.math("MULTIPLY_ADD", g.math("SINE", arg), float(a[0]), 0.5))


@TEXTURES.register("sines")
def _sines(g: _Graph, tex: TextureSpec, p):
    """``clamp(0.5 + Σ_k A_k sin(k_k·p + φ_k), 0, 1)``."""
    v = 0.5
    for a_k, k_k, phi_k in zip(tex.amplitudes, tex.wavevectors, tex.phases):
        term = g.math("SINE", g.math("ADD", g.vmath("DOT_PRODUCT", p, k_k), float(phi_k)))
        v = g.math("MULTIPLY_ADD", term, float(a_k), v)
    return _clamp01(g, v)


def _clamp01(g: _Graph, v):
    return g.math("MINIMUM", g.math("MAXIMUM", v, 0.0), 1.0)


def build_material(key: str, m: MaterialSpec, passes: tuple[str, ...]):
    """A bpy material for spec material ``m``, with AOVs for ``passes``.

    The sockets that feed the Principled BSDF (base colour, roughness) are the ones wired into the AOVs,
    so the passes are exactly the BSDF's parameters at the shading point (``generator.materials``):
    ``diffuse = base·(1−metallic)·(1−transmission)``,
    ``specular = mix(min(((ior−1)/(ior+1))²·2·specular_ior_level, 1)·specular_tint, base, metallic)``
    (base ≤ 1 by spec validation, so materials.py's ``min(base, 1)`` is the identity).
    Texture coordinates are Object coordinates of the shaded part (``T_world_part⁻¹ p_world``).
    """
    mat = bpy.data.materials.new(key)
    tree = mat.node_tree
    tree.nodes.clear()
    g = _Graph(tree)
    bsdf = g.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.distribution = _DISTRIBUTION
    out = g.nodes.new("ShaderNodeOutputMaterial")
    g.links.new(out.inputs["Surface"], bsdf.outputs[0])

    base = g.rgb(m.base_color)
    rough = g.value(m.roughness)
    tex = m.texture
    if tex is not None:
        coords = g.nodes.new("ShaderNodeTexCoord").outputs["Object"]
        v = TEXTURES(tex.type, g, tex, coords, where=f"materials.{key}.texture")
        if tex.target in ("base_color", "both"):
            base = g.mix_color(v, base, g.rgb(tex.color_b))
        if tex.target in ("roughness", "both"):
            rough = g.mix_value(v, m.roughness, tex.roughness_b)
    g.links.new(bsdf.inputs["Base Color"], base)
    g.links.new(bsdf.inputs["Roughness"], rough)
    bsdf.inputs["Diffuse Roughness"].default_value = 0.0  # Lambertian base
    for field, name in _PRINCIPLED_INPUTS.items():
        val = getattr(m, field)
        bsdf.inputs[name].default_value = (*val, 1.0) if isinstance(val, tuple) else val

    metallic, transmission = float(m.metallic), float(m.transmission)
    if "diffuse" in passes:
        g.aov("diffuse", g.scale_color(base, (1.0 - metallic) * (1.0 - transmission)))
    if "specular" in passes:
        f0 = g.rgb(f0_dielectric(m.ior, m.specular_ior_level, m.specular_tint).tolist())
        g.aov("specular", g.mix_color(metallic, f0, base) if metallic else f0)
    if "roughness" in passes:
        g.aov("roughness", rough)
    if "ior" in passes:
        g.aov("ior", value=float(m.ior))
    if "emitter" in passes:
        g.aov("emitter", value=1.0 if emits(float(m.emission_strength), m.emission_color) else 0.0)
    return mat


# ----------------------------------------------------------------------------------------------------
# Library materials (generator.svbrdf): the maps as image textures, looked up through UVs in metres
# ----------------------------------------------------------------------------------------------------
#: Image texture interpolation of library maps: "Closest" returns the texel under the lookup point unchanged, so
#: the material passes hold the library's texel values bit for bit (flat swatches: one texel per pixel centre).
_INTERPOLATION = "Closest"


def _image(name: str, rgb: np.ndarray):
    """A float32 (H, W, 3) map as a Blender float image, colour space Non-Color (no transform), alpha 1.

    Row i of ``rgb`` becomes Blender's image row i, which Blender counts from the bottom (v = (i + 0.5) / H): the
    library's rows run along +v, so UV (u, v) in [0, 1)^2 reads map texel (floor(v H), floor(u W)).
    """
    H, W, _ = rgb.shape
    img = bpy.data.images.new(name, width=W, height=H, alpha=True, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"
    rgba = np.concatenate([np.asarray(rgb, dtype=np.float32), np.ones((H, W, 1), dtype=np.float32)], axis=-1)
    img.pixels.foreach_set(rgba.ravel())
    img.update()
    return img


def _image_node(g: _Graph, img, vector):
    node = g.nodes.new("ShaderNodeTexImage")
    node.image = img
    node.interpolation = _INTERPOLATION
    node.extension = "REPEAT"  # library maps tile
    g.links.new(node.inputs["Vector"], vector)
    return node.outputs["Color"]


def _channels(g: _Graph, color):
    node = g.nodes.new("ShaderNodeSeparateColor")
    node.mode = "RGB"
    g.links.new(node.inputs[0], color)
    return node.outputs[0], node.outputs[1], node.outputs[2]


def build_library_material(
    key: str,
    maps: SVBRDFMaps,
    passes: tuple[str, ...],
    *,
    texels_per_m: float,
    offset=(0.0, 0.0),
    world_normal: bool = False,
):
    """A bpy material realising a library material's maps (``generator.svbrdf.SVBRDFMaps``) as image textures.

    Texture coordinates: the mesh's UV layer (metres along the surface, ``add_part``) times ``texels_per_m / n``
    plus ``offset`` (map units), so one texel spans 1 / texels_per_m metres; the maps repeat (they tile).
    The Principled BSDF gets Base Color, Metallic, Roughness from the textures, IOR = (1 + sqrt F0) / (1 - sqrt F0)
    of the dielectric F0 texture at IOR Level 0.5 (Blender's F0 = ((IOR - 1) / (IOR + 1))^2 is that F0), and the
    normal: with ``world_normal`` (flat swatches, whose swatch frame is the world frame) the normal texture itself,
    otherwise the tangent-space normal map through a Normal Map node on the UV layer (x along +u, y along +v).
    The AOVs are computed from the same texture outputs, one node per operation in the order of
    ``generator.svbrdf.maps.finish`` (float32 each), so they equal the library's maps bit for bit:
    diffuse = base * (1 - metallic), specular = (1 - metallic) * F0 + metallic * base, roughness, normal.
    """
    n = int(maps.roughness.shape[0])
    mat = bpy.data.materials.new(key)
    tree = mat.node_tree
    tree.nodes.clear()
    g = _Graph(tree)
    bsdf = g.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.distribution = _DISTRIBUTION
    out = g.nodes.new("ShaderNodeOutputMaterial")
    g.links.new(out.inputs["Surface"], bsdf.outputs[0])

    uv = g.nodes.new("ShaderNodeUVMap")
    uv.uv_map = UV_LAYER
    scale = float(texels_per_m) / n
    vector = g.vmath("MULTIPLY_ADD", uv.outputs["UV"], (scale, scale, 0.0))
    vector.node.inputs[2].default_value = (float(offset[0]), float(offset[1]), 0.0)
    scalars = np.stack([maps.metallic, maps.roughness, maps.f0_dielectric], axis=-1)
    base = _image_node(g, _image(f"{key}.base", maps.base_color), vector)
    metal, rough, f0 = _channels(g, _image_node(g, _image(f"{key}.scalars", scalars), vector))
    g.links.new(bsdf.inputs["Base Color"], base)
    g.links.new(bsdf.inputs["Metallic"], metal)
    g.links.new(bsdf.inputs["Roughness"], rough)
    root = g.math("SQRT", f0)
    ior = g.math("DIVIDE", g.math("ADD", 1.0, root), g.math("SUBTRACT", 1.0, root))
    g.links.new(bsdf.inputs["IOR"], ior)
    bsdf.inputs["Specular IOR Level"].default_value = 0.5
    bsdf.inputs["Specular Tint"].default_value = (1.0, 1.0, 1.0, 1.0)
    bsdf.inputs["Transmission Weight"].default_value = 0.0
    bsdf.inputs["Emission Strength"].default_value = 0.0
    bsdf.inputs["Diffuse Roughness"].default_value = 0.0  # Lambertian base
    if world_normal:
        normal = _image_node(g, _image(f"{key}.normal", maps.normal), vector)
    else:
        nmap = g.nodes.new("ShaderNodeNormalMap")
        nmap.space = "TANGENT"
        nmap.uv_map = UV_LAYER
        encoded = (maps.normal.astype(np.float32) + np.float32(1.0)) * np.float32(0.5)  # the node decodes 2c - 1
        g.links.new(nmap.inputs["Color"], _image_node(g, _image(f"{key}.normal", encoded), vector))
        normal = nmap.outputs["Normal"]
    g.links.new(bsdf.inputs["Normal"], normal)

    one_m = g.math("SUBTRACT", 1.0, metal)
    if "normal" in passes and world_normal:
        g.aov("normal", normal)
    if "diffuse" in passes:
        g.aov("diffuse", g.vmath("MULTIPLY", base, one_m))
    if "specular" in passes:
        g.aov("specular", g.vmath("ADD", g.vmath("MULTIPLY", one_m, f0), g.vmath("MULTIPLY", metal, base)))
    if "roughness" in passes:
        g.aov("roughness", rough)
    if "ior" in passes:
        g.aov("ior", ior)
    if "emitter" in passes:
        g.aov("emitter", value=0.0)
    return mat


# ----------------------------------------------------------------------------------------------------
# Geometry: one mesh per part (generator.meshes: vertices in the part frame, exact normals, UVs in metres)
# ----------------------------------------------------------------------------------------------------
UV_LAYER = "UVMap"
"""The UV layer every part's mesh carries: coordinates in metres along the surface (``uv_metres``)."""

PART_MESHES = TagDispatch("part shape")
"""PartSpec.shape -> mesh builder ``(dims, profile, origin) -> generator.meshes.Mesh``: one per shape of
``generator.shapes``, all from ``generator.meshes.part_mesh`` (vertices, faces, exact vertex normals, per-corner UVs
in metres). ``origin`` (3,) is the world origin seen from the part, R^T t of T_world_part = [R t]
(``generator.meshes.uv_origin``): every shape's UVs are anchored to it (planar faces take (p_part + origin) =
R^T p_world on their axes), so that the boxes of one wall, or the slats of a shelf, continue each other's texture.
A new shape is a builder in generator.meshes (and its parameters in generator.shapes); it follows the same
contract."""


for _shape in SHAPE_DIMS:
    PART_MESHES.register(_shape)(functools.partial(part_mesh, _shape))


def uv_metres(mesh, uvs) -> None:
    """Give ``mesh`` the UV layer UV_LAYER from per-face corner UVs in metres (the one place every mesh's UVs
    enter Blender; faces in the order of ``mesh.polygons``, corners in each face's vertex order)."""
    layer = mesh.uv_layers.new(name=UV_LAYER)
    flat = [c for face in uvs for corner in face for c in corner]
    if len(flat) != 2 * len(mesh.loops):
        raise ValueError(f"{mesh.name}: {len(flat) // 2} UV corners for {len(mesh.loops)} face corners")
    layer.data.foreach_set("uv", flat)


def add_part(name: str, part: PartSpec, material, instance: int, *, shadow: bool = True):
    """Link a mesh object for one spec part (shape, dims, profile, T_world_part) with ``pass_index = instance``:
    the shape's ``PART_MESHES`` mesh, its analytic vertex normals as custom normals (smooth shading; creases are
    separate vertices in the mesh, so the normals stay exact there) and its UV layer in metres anchored to the world
    origin (``uv_metres``).

    ``shadow`` False: the part does not block shadow rays (Cycles ray visibility); build_room passes it for
    transmissive parts (glass), so sun and sky light reach the room through window panes, while camera, label
    and reflection rays see the glass as it is."""
    m = PART_MESHES(part.shape, part.dims, part.profile, uv_origin(part.T_world_part), where=name)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(m.vertices.tolist(), [], [list(f) for f in m.faces])
    mesh.polygons.foreach_set("use_smooth", [True] * len(m.faces))
    mesh.update()
    mesh.normals_split_custom_set_from_vertices(m.normals.tolist())
    uv_metres(mesh, m.uvs)
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.matrix_world = _matrix(part.T_world_part)
    obj.pass_index = int(instance)
    obj.visible_shadow = bool(shadow)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _matrix(rows):
    return mathutils.Matrix([[float(x) for x in r] for r in np.asarray(rows, dtype=np.float64).reshape(4, 4)])


# ----------------------------------------------------------------------------------------------------
# Lights and camera
# ----------------------------------------------------------------------------------------------------
LIGHTS = TagDispatch("light type")
"""LightSpec.type -> ``name -> bpy light data`` of the matching Blender type, its ``size`` set (the size means
something different per type)."""

#: Spec light field -> bpy light data attribute, for the fields every light type shares.
_LIGHT_FIELDS = {"power": "energy", "color": "color"}


@LIGHTS.register("area")
def _area(name: str, light: LightSpec):
    data = bpy.data.lights.new(name, "AREA")
    data.shape = "SQUARE"
    data.size = float(light.size)  # side of the square
    return data


@LIGHTS.register("point")
def _point(name: str, light: LightSpec):
    data = bpy.data.lights.new(name, "POINT")
    data.shadow_soft_size = float(light.size)  # spec size is the sphere's radius
    return data


@LIGHTS.register("sun")
def _sun(name: str, light: LightSpec):
    data = bpy.data.lights.new(name, "SUN")
    data.angle = float(light.size)  # spec size is the angular diameter (radians) for suns
    return data


def add_light(name: str, light: LightSpec):
    """Link a light (area: square of side ``size`` emitting along its local −z; point: sphere of radius
    ``size``; sun: shining along its local −z, ``size`` = angular diameter in rad). ``power`` is Blender's
    energy (W; irradiance in W/m² for suns). Camera rays see it only when ``visible``."""
    data = LIGHTS(light.type, name, light, where=name)
    for field, attr in _LIGHT_FIELDS.items():
        val = getattr(light, field)
        setattr(data, attr, tuple(float(c) for c in val) if isinstance(val, tuple) else float(val))
    obj = bpy.data.objects.new(name, data)
    obj.matrix_world = _matrix(light.T_world_light)
    obj.visible_camera = bool(light.visible)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_camera(scene, lens_mm: float, sensor_width_mm: float, *, clip=(0.01, 1000.0)):
    """Perspective camera, ``sensor_fit='HORIZONTAL'``, no shift (matches generator.camera.intrinsics)."""
    data = bpy.data.cameras.new("camera")
    data.type = "PERSP"
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = float(sensor_width_mm)
    data.lens = float(lens_mm)
    data.shift_x = data.shift_y = 0.0
    data.clip_start, data.clip_end = clip
    obj = bpy.data.objects.new("camera", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def add_ortho_camera(scene, size_m: float, height_m: float = 1.0):
    """Orthographic camera looking down −z at the origin from ``height_m``, image width = ``size_m`` metres.

    Image columns run along world +x, rows along world −y.
    """
    data = bpy.data.cameras.new("camera")
    data.type = "ORTHO"
    data.sensor_fit = "HORIZONTAL"
    data.ortho_scale = float(size_m)
    data.clip_start, data.clip_end = 0.01, 10.0 * height_m
    obj = bpy.data.objects.new("camera", data)
    obj.location = (0.0, 0.0, float(height_m))
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def set_camera_pose(camera, T_world_cam) -> None:
    """Place the camera at the OpenCV camera-to-world pose ``T_world_cam`` (4, 4)."""
    camera.matrix_world = _matrix(blender_matrix_world(np.asarray(T_world_cam, dtype=np.float64).reshape(4, 4)))


# ----------------------------------------------------------------------------------------------------
# Whole scenes: one builder per scene family
# ----------------------------------------------------------------------------------------------------
@functools.singledispatch
def build_scene(spec: SceneSpec):
    """Build a validated scene spec in a fresh Blender session; returns ``(scene, camera)``.

    Dispatches on the spec's type (one builder per family). Builders read ``spec.passes`` to decide which
    AOVs to create, so a caller that renders other passes than the plan hands in
    ``dataclasses.replace(spec, passes=...)``.
    """
    raise TypeError(f"no Blender builder for a {type(spec).__name__} (known: RoomSceneSpec, FlatSceneSpec)")


@build_scene.register
def build_room(spec: RoomSceneSpec):
    """Room: every object's parts with their materials, the lights, the world, a perspective camera.

    Library surfaces (``spec.surfaces``): their maps (``generate_maps(material, resolution)``) as image textures at
    their texel density, normals through tangent-space normal maps."""
    r = spec.render
    scene = new_scene(r.width, r.height)
    passes = tuple(p for p in spec.passes if p != "normal")  # room normals: Cycles' Normal pass
    add_aovs(scene, list(passes))
    mats = {key: build_material(key, m, spec.passes) for key, m in sorted(spec.materials.items())}
    for key, srf in sorted(spec.surfaces.items()):
        maps = generate_maps(srf.material, srf.resolution)
        mats[key] = build_library_material(key, maps, passes, texels_per_m=srf.texels_per_m)
    for obj in spec.objects:
        for i, part in enumerate(obj.parts):
            key = part.material or obj.material
            glass = key in spec.materials and spec.materials[key].transmission > 0
            add_part(f"{obj.name}.{i}", part, mats[key], obj.instance, shadow=not glass)
    for i, light in enumerate(spec.lights):
        add_light(f"light.{i}", light)
    if spec.world.sky is not None:
        set_sky(scene, spec.world.sky)
    else:
        set_world(scene, spec.world.color, spec.world.strength)
    cam = add_camera(scene, spec.camera.lens_mm, spec.camera.sensor_width_mm)
    return scene, cam


@build_scene.register
def build_flat(spec: FlatSceneSpec):
    """Flat swatch: a ``size_m`` square plane at z = 0 (identity frame = swatch frame) carrying its library
    material's maps (``generate_maps(material, resolution)``) at one texel per pixel, and an orthographic camera
    above it.

    The plane's UVs are (x, y) in metres; texture coordinates x / size_m + 1/2 put texel (row, col) under pixel
    centre (col, row) of the swatch frame. Blender's image has its top row at +y; the worker flips rows so that row r
    lies at ``y = (r + 0.5)/resolution·size_m − size_m/2`` (the spec's convention).
    """
    scene = new_scene(spec.resolution, spec.resolution)
    add_aovs(scene, list(spec.passes))
    size = float(spec.size_m)
    maps = generate_maps(spec.material, spec.resolution)
    mat = build_library_material(
        "swatch", maps, spec.passes, texels_per_m=spec.resolution / size, offset=(0.5, 0.5), world_normal=True
    )
    identity = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
    add_part("swatch", PartSpec(shape="plane", T_world_part=identity, dims=(size, size)), mat, 1)
    cam = add_ortho_camera(scene, size)
    return scene, cam
