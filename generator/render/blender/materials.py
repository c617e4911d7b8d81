"""Shader node graphs: a spec material (``MaterialSpec``, closed-form textures) or a library material
(``generator.svbrdf`` maps as image textures) → a bpy material, with the Shader AOVs of its passes.

The sockets that feed the Principled BSDF are the ones wired into the AOVs (``channels.AOVS``), so the material
passes are exactly the BSDF's parameters at the shading point. The Principled BSDF uses single-scattering ``GGX``
(``_DISTRIBUTION``), the lobe of the benchmark's BRDF, rather than Blender's default multiscatter GGX. Texture
kinds dispatch on their class through the ``functools.singledispatch`` :func:`texture_factor` (one function per
``TextureSpec`` class); material fields map to Principled
BSDF inputs in one table (``_PRINCIPLED_INPUTS``).
"""

from __future__ import annotations

import functools

import numpy as np

from generator.render.blender import bpy
from generator.render.blender.channels import AOVS
from generator.spec import BandsTexture, CheckerTexture, MaterialSpec, SinesTexture, TextureSpec
from generator.spec.passes import emits
from generator.svbrdf import SVBRDFMaps
from generator.svbrdf.materials import f0_dielectric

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
#: Principled BSDF microfacet distribution: single-scattering GGX, the lobe of the benchmark's BRDF (thesis
#: eq. 14); Blender's default "MULTI_GGX" adds multiple-scattering energy that eq. 14 does not model.
_DISTRIBUTION = "GGX"

UV_LAYER = "UVMap"
"""The UV layer every part's mesh carries: coordinates in metres along the surface (``uv_metres``)."""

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
        is_color = AOVS[name] == "COLOR"
        target = node.inputs["Color" if is_color else "Value"]
        if socket is not None:
            self.links.new(target, socket)
        else:
            target.default_value = (*value, 1.0) if is_color else float(value)


@functools.singledispatch
def texture_factor(tex: TextureSpec, g: _Graph, p):
    """Node graph of the mix factor v(p) of a texture: ``(texture, graph, p socket) -> float socket``, one
    registered function per texture class."""
    raise ValueError(f"no node graph for a {type(tex).__name__}")


@texture_factor.register
def _checker(tex: CheckerTexture, g: _Graph, p):
    """``(floor(s x + φx) + floor(s y + φy) + floor(s z + φz)) mod 2``."""
    s = float(tex.scale)
    cells = [g.math("FLOOR", g.math("MULTIPLY_ADD", c, s, float(phi))) for c, phi in zip(g.xyz(p), tex.phases)]
    return g.math("FLOORED_MODULO", g.math("ADD", g.math("ADD", cells[0], cells[1]), cells[2]), 2.0)


@texture_factor.register
def _bands(tex: BandsTexture, g: _Graph, p):
    """``clamp(0.5 + A0 sin(k0·p + A1 sin(k1·p + φ1) + φ0), 0, 1)``."""
    k, a, phi = tex.wavevectors, tex.amplitudes, tex.phases
    warp = g.math("MULTIPLY", g.math("SINE", g.math("ADD", g.vmath("DOT_PRODUCT", p, k[1]), float(phi[1]))), a[1])
    arg = g.math("ADD", g.math("ADD", g.vmath("DOT_PRODUCT", p, k[0]), warp), float(phi[0]))
    return _clamp01(g, g.math("MULTIPLY_ADD", g.math("SINE", arg), float(a[0]), 0.5))


@texture_factor.register
def _sines(tex: SinesTexture, g: _Graph, p):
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
    so the passes are exactly the BSDF's parameters at the shading point (``generator.svbrdf.materials``):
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
        v = texture_factor(tex, g, coords)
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

