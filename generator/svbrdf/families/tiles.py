"""Ceramic tiles with grout: a grid of glazed tiles (straight or half-offset rows) with bevelled edges, set in
recessed grout.

Sources: the glaze colour (a PIGMENTS entry or "Porcelain"), the grout ("Concrete", "Gray Card", "Office Paper"
or "Blackboard"); both dielectrics, F0 from their IORs.

Sampled ranges (U = uniform; sizes in map units unless stated):
    tiles_u U{2..8} tiles across; tiles_v = tiles_u (square, p 0.7) or 2 tiles_u (half-height); stagger 0 (p 0.7)
    or 0.5 of a tile between rows; grout width U[0.02, 0.06] and bevel U[0.04, 0.12] of the short tile side;
    bevel slope U[0.15, 0.5]; glaze waviness slope U[0.005, 0.03]; per-tile brightness jitter U[0, 0.12];
    brightness U[0.85, 1.1] x the measured colour; roughness glaze U[0.04, 0.3], grout U[0.75, 0.95].
Height: 0 in the grout, rising through a smoothstep bevel to the tile top (bevel slope x bevel width), plus glaze
waviness. The texel's Principled inputs blend grout and glaze by the same smoothstep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform
from generator.svbrdf.measured import PIGMENTS

NAME = "tiles"
GLAZES = ("Porcelain", *PIGMENTS)
GROUTS = ("Concrete", "Gray Card", "Office Paper", "Blackboard")


@dataclass(frozen=True)
class Params:
    seed: int
    glaze: str
    grout: str
    tiles_u: int
    tiles_v: int
    stagger: float
    grout_width: float
    bevel: float
    bevel_slope: float
    waviness: float
    jitter: float
    brightness: float
    glaze_roughness: float
    grout_roughness: float


def sample(rng: np.random.Generator) -> Params:
    tu = integer(rng, 2, 8)
    return Params(
        seed=new_seed(rng),
        glaze=choice(rng, GLAZES),
        grout=choice(rng, GROUTS),
        tiles_u=tu,
        tiles_v=tu if rng.uniform() < 0.7 else 2 * tu,
        stagger=0.0 if rng.uniform() < 0.7 else 0.5,
        grout_width=uniform(rng, 0.02, 0.06),
        bevel=uniform(rng, 0.04, 0.12),
        bevel_slope=uniform(rng, 0.15, 0.5),
        waviness=uniform(rng, 0.005, 0.03),
        jitter=uniform(rng, 0.0, 0.12),
        brightness=uniform(rng, 0.85, 1.1),
        glaze_roughness=uniform(rng, 0.04, 0.3),
        grout_roughness=uniform(rng, 0.75, 0.95),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.glaze, p.grout)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    offsets = [(r % 2) * p.stagger for r in range(p.tiles_v)]
    row, col, x, y = noise.bond(n, p.tiles_v, p.tiles_u, offsets)
    wu, wv = 1.0 / p.tiles_u, 1.0 / p.tiles_v
    d = np.minimum(np.minimum(x, 1.0 - x) * wu, np.minimum(y, 1.0 - y) * wv)  # distance to the tile edge
    short = min(wu, wv)
    g, b = p.grout_width * short / 2.0, p.bevel * short
    top = noise.smoothstep(g, g + b, d)  # 0 grout .. 1 tile top
    wavy = noise.with_slope(noise.spectral_noise(rng, n, f_min=1, f_max=12, slope=1.5), p.waviness)
    height = p.bevel_slope * b * top + wavy * top
    jit = 1.0 + p.jitter * rng.uniform(-1.0, 1.0, size=(p.tiles_v, p.tiles_u))[row, col]  # per tile
    mottle = 1.0 + 0.05 * noise.spectral_noise(rng, n, f_min=8, f_max=64, slope=0.5)  # grout grain
    glaze = rgb(table, p.glaze) * p.brightness * jit[..., None]
    grout = rgb(table, p.grout) * mottle[..., None]
    rough = (1.0 - top) * p.grout_roughness + top * p.glaze_roughness
    return layer(
        n,
        height=height,
        base_color=lerp(grout, glaze, top),
        roughness=rough,
        f0_dielectric=(1.0 - top) * f0(table, p.grout) + top * f0(table, p.glaze),
    )
