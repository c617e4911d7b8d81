"""Concrete: a cement surface with air pores, faint aggregate, mottling, stains and optional formwork joints.

Sources: "Concrete" and the stain colour (one of "Asphalt (Fresh)", "Coffee", "Charcoal", "Sand"); dielectrics,
F0 from their IORs.

Sampled ranges (map units):
    pore cells U{24..64} per side, pore fraction U[0.04, 0.2] of the texels (the F1 quantile), pore depth
    U[0.001, 0.004]; surface relief slope U[0.03, 0.12]; aggregate visibility U[0.02, 0.08]; mottling
    U[0.03, 0.1]; stain coverage U[0, 0.35] (noise quantile), strength U[0.1, 0.5]; brightness U[0.75, 1.15];
    roughness U[0.7, 0.95], stains - U[0, 0.2]; formwork joints every 1/U{1..3} of the map (p 0.3) along v, width
    U[0.002, 0.006], slope U[0.2, 0.5].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform

NAME = "concrete"
STAINS = ("Asphalt (Fresh)", "Coffee", "Charcoal", "Sand")


@dataclass(frozen=True)
class Params:
    seed: int
    concrete: str
    stain: str
    pore_cells: int
    pore_fraction: float
    pore_depth: float
    relief: float
    aggregate: float
    mottling: float
    stain_coverage: float
    stain_strength: float
    brightness: float
    roughness: float
    stain_smoothing: float
    joints: int
    joint_width: float
    joint_slope: float


def sample(rng: np.random.Generator) -> Params:
    return Params(
        seed=new_seed(rng),
        concrete="Concrete",
        stain=choice(rng, STAINS),
        pore_cells=integer(rng, 24, 64),
        pore_fraction=uniform(rng, 0.04, 0.2),
        pore_depth=uniform(rng, 0.001, 0.004),
        relief=uniform(rng, 0.03, 0.12),
        aggregate=uniform(rng, 0.02, 0.08),
        mottling=uniform(rng, 0.03, 0.1),
        stain_coverage=uniform(rng, 0.0, 0.35),
        stain_strength=uniform(rng, 0.1, 0.5),
        brightness=uniform(rng, 0.75, 1.15),
        roughness=uniform(rng, 0.7, 0.95),
        stain_smoothing=uniform(rng, 0.0, 0.2),
        joints=0 if rng.uniform() < 0.7 else integer(rng, 1, 3),
        joint_width=uniform(rng, 0.002, 0.006),
        joint_slope=uniform(rng, 0.2, 0.5),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.concrete, p.stain)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    f1, _, _ = noise.cellular(rng, n, p.pore_cells, jitter=1.0)
    r = float(np.quantile(f1, p.pore_fraction))
    pore = 1.0 - noise.smoothstep(0.5 * r, r, f1)
    surface = noise.spectral_noise(rng, n, f_min=4, f_max=n / 2, slope=0.8)
    agg_f1, _, agg_id = noise.cellular(rng, n, 16, jitter=1.0)
    agg = rng.uniform(-1.0, 1.0, size=16 * 16)[agg_id] * (1.0 - noise.smoothstep(0.2, 0.35, agg_f1 * 16))
    mottle = noise.spectral_noise(rng, n, f_min=1, f_max=10, slope=1.2)
    stain_n = noise.spectral_noise(rng, n, f_min=1, f_max=8, slope=1.5)
    cover = np.zeros((n, n))
    if p.stain_coverage > 0:
        t = float(np.quantile(stain_n, 1.0 - p.stain_coverage))
        cover = noise.smoothstep(t, t + 0.4, stain_n) * p.stain_strength
    height = noise.with_slope(surface, p.relief) - p.pore_depth * pore
    if p.joints > 0:
        fv = np.mod(noise.grid(n)[1] * p.joints, 1.0)
        joint = 1.0 - noise.smoothstep(0.0, p.joint_width, np.minimum(fv, 1.0 - fv) / p.joints)
        height = height - p.joint_slope * p.joint_width * joint
    shade = (1.0 + p.mottling * mottle + p.aggregate * agg) * (1.0 - 0.5 * pore)
    base = lerp(rgb(table, p.concrete) * p.brightness * shade[..., None], rgb(table, p.stain), cover)
    rough = p.roughness - p.stain_smoothing * cover + 0.03 * surface
    f0_map = (1.0 - cover) * f0(table, p.concrete) + cover * f0(table, p.stain)
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0_map)
