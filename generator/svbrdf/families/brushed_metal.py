"""Brushed metal: fine parallel streaks in roughness, F0 and height, with faint smudges.

Source: a METALS entry, whose measured colour is F0 (metallic 1 everywhere, no diffuse).

Sampled ranges (map units):
    brushing angle U[0, pi) from u; streak stretch U[20, 80]; roughness R0 U[0.15, 0.45] x exp(a s) with streak
    noise s (standard deviation 1) and a U[0.15, 0.4]; F0 streak amplitude U[0.01, 0.04] (relative); groove
    slope U[0.02, 0.08]; smudges: roughness offset U[0, 0.15] in low-frequency blobs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, layer, new_seed, rgb, uniform
from generator.svbrdf.measured import METALS

NAME = "brushed_metal"


@dataclass(frozen=True)
class Params:
    seed: int
    metal: str
    angle: float
    stretch: float
    roughness: float
    streaks: float
    f0_streaks: float
    groove_slope: float
    smudge: float


def sample(rng: np.random.Generator) -> Params:
    return Params(
        seed=new_seed(rng),
        metal=choice(rng, METALS),
        angle=uniform(rng, 0.0, np.pi),
        stretch=uniform(rng, 20.0, 80.0),
        roughness=uniform(rng, 0.15, 0.45),
        streaks=uniform(rng, 0.15, 0.4),
        f0_streaks=uniform(rng, 0.01, 0.04),
        groove_slope=uniform(rng, 0.02, 0.08),
        smudge=uniform(rng, 0.0, 0.15),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.metal,)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    streak = noise.spectral_noise(rng, n, f_min=4, f_max=n / 2, slope=0.3, stretch=p.stretch, angle=p.angle)
    coarse = noise.spectral_noise(rng, n, f_min=2, f_max=24, slope=0.8, stretch=p.stretch / 4, angle=p.angle)
    smudge = noise.smoothstep(0.5, 1.5, noise.spectral_noise(rng, n, f_min=1, f_max=6, slope=1.5))
    s = 0.7 * streak + 0.3 * coarse
    rough = p.roughness * np.exp(p.streaks * s) + p.smudge * smudge
    base = rgb(table, p.metal)[None, None, :] * (1.0 + p.f0_streaks * s)[..., None]
    height = noise.with_slope(streak, p.groove_slope)
    return layer(n, height=height, base_color=base, roughness=rough, metallic=1.0, f0_dielectric=0.04)
