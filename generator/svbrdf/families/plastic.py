"""Plastic with wear or stains: a dyed polymer, optionally grained (moulded texture), scuffed and stained.

Sources: the polymer (one of PhysicallyBased's plastics, "Plastic (PP)", "(PVC)", "(PC)", "(PET)", "(Acrylic)":
its IOR gives F0, 0.039 .. 0.051; their colours are clear, 1) and the dye (a PIGMENTS entry, the diffuse
colour); stains take the colour and IOR of "Coffee", "Asphalt (Fresh)", "Chocolate" or "Sand".

Sampled ranges (map units):
    roughness U[0.05, 0.5]; grain (p 0.6) slope U[0.02, 0.12] over U[24, 96] .. 2x cycles per map, else a
    smooth moulding slope U[0.003, 0.01]; scratches U{0..30}, length U[0.03, 0.25], width U[0.001, 0.003], depth
    U[0.0003, 0.0015], roughness + U[0.1, 0.4]; scuffs (blotchy roughness) + U[0, 0.25]; stain coverage U[0, 0.3],
    strength U[0.2, 0.7]; brightness U[0.85, 1.1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform
from generator.svbrdf.measured import PIGMENTS

NAME = "plastic"
POLYMERS = ("Plastic (PP)", "Plastic (PVC)", "Plastic (PC)", "Plastic (PET)", "Plastic (Acrylic)")
STAINS = ("Coffee", "Asphalt (Fresh)", "Chocolate", "Sand")


@dataclass(frozen=True)
class Params:
    seed: int
    polymer: str
    dye: str
    stain: str
    roughness: float
    grain_slope: float
    grain_f: float
    scratches: int
    scratch_length: float
    scratch_width: float
    scratch_depth: float
    scratch_roughness: float
    scuff: float
    stain_coverage: float
    stain_strength: float
    brightness: float


def sample(rng: np.random.Generator) -> Params:
    grained = rng.uniform() < 0.6
    return Params(
        seed=new_seed(rng),
        polymer=choice(rng, POLYMERS),
        dye=choice(rng, PIGMENTS),
        stain=choice(rng, STAINS),
        roughness=uniform(rng, 0.05, 0.5),
        grain_slope=uniform(rng, 0.02, 0.12) if grained else uniform(rng, 0.003, 0.01),
        grain_f=uniform(rng, 24.0, 96.0) if grained else 4.0,
        scratches=integer(rng, 0, 30),
        scratch_length=uniform(rng, 0.03, 0.25),
        scratch_width=uniform(rng, 0.001, 0.003),
        scratch_depth=uniform(rng, 0.0003, 0.0015),
        scratch_roughness=uniform(rng, 0.1, 0.4),
        scuff=uniform(rng, 0.0, 0.25),
        stain_coverage=uniform(rng, 0.0, 0.3),
        stain_strength=uniform(rng, 0.2, 0.7),
        brightness=uniform(rng, 0.85, 1.1),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.polymer, p.dye, p.stain)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    grain = noise.spectral_noise(rng, n, f_min=p.grain_f, f_max=min(2 * p.grain_f, n / 2), slope=0.5)
    start = rng.uniform(0.0, 1.0, size=(p.scratches, 2))
    ang = rng.uniform(0.0, np.pi, size=p.scratches)
    length = p.scratch_length * rng.uniform(0.4, 1.0, size=p.scratches)
    end = start + length[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    scratch = noise.segments_mask(n, start, end, p.scratch_width)
    scuff = noise.smoothstep(0.0, 1.5, noise.spectral_noise(rng, n, f_min=2, f_max=16, slope=1.2))
    stain_n = noise.spectral_noise(rng, n, f_min=1, f_max=8, slope=1.5)
    cover = np.zeros((n, n))
    if p.stain_coverage > 0:
        t = float(np.quantile(stain_n, 1.0 - p.stain_coverage))
        cover = noise.smoothstep(t, t + 0.3, stain_n) * p.stain_strength
    height = noise.with_slope(grain, p.grain_slope) - p.scratch_depth * scratch
    base = lerp(rgb(table, p.dye) * p.brightness, rgb(table, p.stain), cover)
    rough = p.roughness + p.scratch_roughness * scratch + p.scuff * scuff
    f0_map = (1.0 - cover) * f0(table, p.polymer) + cover * f0(table, p.stain)
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0_map)
