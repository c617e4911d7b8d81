"""Materials by role: what a part of a piece of furniture is made of (wood top, fabric cushion, metal leg ...).

:func:`material_for` is the one place where a role becomes a material. Today it draws a
``generator.materials.sample_material`` of the role's kind and sets the role's colour and roughness ranges
(below); the SVBRDF library (generator.svbrdf, issue 13) replaces its body with a library family per role
(``LIBRARY_FAMILY`` names the intended family), and no caller changes.

Roles (linear RGB from HSV: h, s, v ranges; roughness R; U = uniform):

    ========== ========== ============================== ============= ======================================
    role       kind       colour (h, s, v)               roughness     texture
    ========== ========== ============================== ============= ======================================
    wood       dielectric h .05-.11, s .45-.75, v .12-.55 U[.35, .7]   bands (wood grain) with p 0.8
    fabric     dielectric h any, s .05-.6, v .08-.65      U[.75, 1]    sines with p 0.4
    leather    dielectric h .03-.1, s .3-.7, v .04-.35     U[.35, .6]   none
    metal      metal      measured F0 (materials.METAL_F0)  U[.2, .5]   none
    chrome     metal      chromium or silver               U[.02, .08]  none
    mirror     metal      silver                           U[0, .02]    none
    ceramic    dielectric h any, s 0-.08, v .7-.9          U[.03, .15]  none
    plastic    dielectric h any, s .1-.8, v .05-.8         U[.2, .55]   none
    paint      dielectric h any, s 0-.25, v .45-.85        U[.6, .95]   none (walls, ceilings, doors)
    stone      dielectric h .05-.15, s 0-.25, v .2-.75     U[.1, .45]   sines with p 0.6
    floor      wood with p 0.55, else tiles: dielectric, checker (grout pattern) at 2-5 cells/m, R U[.1, .5]
    paper      dielectric h any, s .2-.8, v .08-.7         U[.5, .9]    none (books, boxes)
    canvas     dielectric h any, s .2-.9, v .1-.8          U[.6, .95]   sines with p 0.9 (a picture)
    plant      dielectric h .22-.38, s .45-.85, v .04-.3   U[.4, .7]    none
    soil       dielectric h .05-.1, s .4-.7, v .02-.08     U[.85, 1]    none
    shade      dielectric h any, s 0-.3, v .55-.85         U[.8, 1]     none (lamp shades)
    screen     dielectric h 0, s 0, v .005-.02            U[.03, .1]   none (a display that is off)
    glass      glass      (materials.sample_material)                   none
    bulb       emissive when the lamps are on, else ceramic
    ========== ========== ============================== ============= ======================================
"""

from __future__ import annotations

import colorsys
import dataclasses

import numpy as np

from generator.materials import METAL_F0, _r, _rgb, sample_material, sample_texture
from generator.spec import MaterialSpec

__all__ = ["LIBRARY_FAMILY", "ROLES", "material_for"]

# role -> (kind, (h lo, h hi), (s lo, s hi), (v lo, v hi), (R lo, R hi), texture type or None, texture probability)
_TABLE = {
    "wood": ("dielectric", (0.05, 0.11), (0.45, 0.75), (0.12, 0.55), (0.35, 0.7), "bands", 0.8),
    "fabric": ("dielectric", (0.0, 1.0), (0.05, 0.6), (0.08, 0.65), (0.75, 1.0), "sines", 0.4),
    "leather": ("dielectric", (0.03, 0.1), (0.3, 0.7), (0.04, 0.35), (0.35, 0.6), None, 0.0),
    "ceramic": ("dielectric", (0.0, 1.0), (0.0, 0.08), (0.7, 0.9), (0.03, 0.15), None, 0.0),
    "plastic": ("dielectric", (0.0, 1.0), (0.1, 0.8), (0.05, 0.8), (0.2, 0.55), None, 0.0),
    "paint": ("dielectric", (0.0, 1.0), (0.0, 0.25), (0.45, 0.85), (0.6, 0.95), None, 0.0),
    "stone": ("dielectric", (0.05, 0.15), (0.0, 0.25), (0.2, 0.75), (0.1, 0.45), "sines", 0.6),
    "paper": ("dielectric", (0.0, 1.0), (0.2, 0.8), (0.08, 0.7), (0.5, 0.9), None, 0.0),
    "canvas": ("dielectric", (0.0, 1.0), (0.2, 0.9), (0.1, 0.8), (0.6, 0.95), "sines", 0.9),
    "plant": ("dielectric", (0.22, 0.38), (0.45, 0.85), (0.04, 0.3), (0.4, 0.7), None, 0.0),
    "soil": ("dielectric", (0.05, 0.1), (0.4, 0.7), (0.02, 0.08), (0.85, 1.0), None, 0.0),
    "shade": ("dielectric", (0.0, 1.0), (0.0, 0.3), (0.55, 0.85), (0.8, 1.0), None, 0.0),
    "screen": ("dielectric", (0.0, 0.0), (0.0, 0.0), (0.005, 0.02), (0.03, 0.1), None, 0.0),
}
ROLES = (*_TABLE, "metal", "chrome", "mirror", "glass", "bulb", "floor")
LIBRARY_FAMILY = {
    "wood": "wood",
    "fabric": "fabric",
    "leather": "leather",
    "metal": "brushed_metal",
    "chrome": "brushed_metal",
    "ceramic": "tiles",
    "plastic": "plastic",
    "paint": "plaster",
    "stone": "marble",
    "floor": "wood",
    "paper": "plastic",
    "canvas": "fabric",
    "soil": "concrete",
    "shade": "fabric",
    "screen": "plastic",
}
"""The library family (generator.svbrdf) each role is meant to take once the library samples room materials;
roles absent here (mirror, glass, bulb, plant) keep a uniform material."""


def _hsv(rng, h, s, v):
    return _rgb(colorsys.hsv_to_rgb(rng.uniform(*h), rng.uniform(*s), rng.uniform(*v)))


def material_for(rng: np.random.Generator, role: str, *, lit: bool = False) -> MaterialSpec:
    """A material for a part of ``role`` (module table); ``lit``: bulbs emit (lamps on)."""
    if role == "bulb":
        if lit:
            return sample_material(rng, "emissive")
        role = "ceramic"
    if role in ("metal", "chrome", "mirror"):
        m = sample_material(rng, "metal", textured=False)
        if role == "metal":
            return dataclasses.replace(m, roughness=_r(rng.uniform(0.2, 0.5)))
        name = "silver" if role == "mirror" or rng.uniform() < 0.5 else "chromium"
        rough = rng.uniform(0.0, 0.02) if role == "mirror" else rng.uniform(0.02, 0.08)
        return dataclasses.replace(m, base_color=_rgb(METAL_F0[name]), roughness=_r(rough))
    if role == "glass":
        return sample_material(rng, "glass")
    if role == "floor":
        if rng.uniform() < 0.55:
            return material_for(rng, "wood")
        base = sample_material(rng, "dielectric", textured=False)
        color = _hsv(rng, (0.0, 1.0), (0.0, 0.3), (0.3, 0.85))
        m = dataclasses.replace(base, base_color=color, roughness=_r(rng.uniform(0.1, 0.5)))
        tex = sample_texture(rng, color, m.roughness, "both")
        while tex.type != "checker":
            tex = sample_texture(rng, color, m.roughness, "both")
        tex = dataclasses.replace(tex, scale=_r(rng.uniform(2.0, 5.0)))
        return dataclasses.replace(m, texture=tex)
    try:
        kind, h, s, v, rough, tex_type, p_tex = _TABLE[role]
    except KeyError:
        raise ValueError(f"material role = {role!r}: expected one of {sorted(ROLES)}") from None
    m = sample_material(rng, kind, textured=False)
    m = dataclasses.replace(m, base_color=_hsv(rng, h, s, v), roughness=_r(rng.uniform(*rough)))
    if tex_type is not None and rng.uniform() < p_tex:
        target = "base_color" if tex_type == "bands" else ("base_color", "roughness", "both")[int(rng.integers(3))]
        tex = sample_texture(rng, m.base_color, m.roughness, target)
        for _ in range(20):
            if tex.type == tex_type:
                break
            tex = sample_texture(rng, m.base_color, m.roughness, target)
        if tex.type == tex_type:
            m = dataclasses.replace(m, texture=tex)
    return m
