"""Cork: compressed granules of light and dark bark with dark boundaries and pores.

Sources: a light and a dark granule colour. PhysicallyBased has no cork; we take its measured bark-toned
albedos: light "Cardboard", "Sand" or "Egg Shell (Brown)", dark "Chocolate", "Terracotta" or "Egg Shell (Brown)"
(never the same as the light one); dielectrics, F0 from their IORs.

Sampled ranges (map units):
    granules U{8..28} per side (Worley, jitter 1); dark fraction U[0.2, 0.6] of granules; per-granule mix
    U[0, 1] between the two colours within the chosen tone, brightness U[0.8, 1.1]; boundary darkening
    U[0.5, 0.85]; pores U{32..96} cells, fraction U[0.02, 0.12], depth U[0.001, 0.003]; granule relief slope
    U[0.04, 0.15]; roughness U[0.65, 0.95].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, new_seed, rgb, uniform

NAME = "cork"
LIGHT = ("Cardboard", "Sand", "Egg Shell (Brown)")
DARK = ("Chocolate", "Terracotta", "Egg Shell (Brown)")


@dataclass(frozen=True)
class Params:
    seed: int
    light: str
    dark: str
    granules: int
    dark_fraction: float
    brightness: float
    boundary_dark: float
    pore_cells: int
    pore_fraction: float
    pore_depth: float
    relief: float
    roughness: float


def sample(rng: np.random.Generator) -> Params:
    light = choice(rng, LIGHT)
    dark = choice(rng, tuple(d for d in DARK if d != light))
    return Params(
        seed=new_seed(rng),
        light=light,
        dark=dark,
        granules=integer(rng, 8, 28),
        dark_fraction=uniform(rng, 0.2, 0.6),
        brightness=uniform(rng, 0.8, 1.1),
        boundary_dark=uniform(rng, 0.5, 0.85),
        pore_cells=integer(rng, 32, 96),
        pore_fraction=uniform(rng, 0.02, 0.12),
        pore_depth=uniform(rng, 0.001, 0.003),
        relief=uniform(rng, 0.04, 0.15),
        roughness=uniform(rng, 0.65, 0.95),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.light, p.dark)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    G = p.granules
    f1, f2, ident = noise.cellular(rng, n, G, jitter=1.0)
    is_dark = rng.uniform(0.0, 1.0, size=G * G) < p.dark_fraction
    t = rng.uniform(0.0, 1.0, size=G * G)
    # light granules mix 0..0.4 of the dark colour, dark ones 0.6..1
    w = np.where(is_dark, 0.6 + 0.4 * t, 0.4 * t)[ident]
    edge = (f2 - f1) * G
    boundary = 1.0 - noise.smoothstep(0.0, 0.12, edge)
    light_c, dark_c = rgb(table, p.light), rgb(table, p.dark)
    shade = p.brightness * (1.0 - (1.0 - p.boundary_dark) * boundary)
    base = ((1.0 - w)[..., None] * light_c + w[..., None] * dark_c) * shade[..., None]
    pf1, _, _ = noise.cellular(rng, n, p.pore_cells, jitter=1.0)
    r = float(np.quantile(pf1, p.pore_fraction))
    pore = 1.0 - noise.smoothstep(0.5 * r, r, pf1)
    bump = rng.uniform(0.0, 1.0, size=G * G)[ident] * noise.smoothstep(0.0, 0.3, edge)
    height = noise.with_slope(bump, p.relief) - p.pore_depth * pore
    base = base * (1.0 - 0.6 * pore)[..., None]
    rough = p.roughness + 0.05 * boundary + 0.05 * pore
    f0_map = (1.0 - w) * f0(table, p.light) + w * f0(table, p.dark)
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0_map)
