"""Painted plaster or stucco: knockdown plateaus, orange-peel spray, or trowel strokes, painted over.

Source: the paint colour, a PIGMENTS entry; dielectric, F0 from its IOR.

Sampled ranges (map units):
    style knockdown | orange_peel | trowel; feature band up to f_max U[8, 40] cycles per map; relief slope
    U[0.05, 0.3]; knockdown threshold U[-0.2, 0.6] (in noise standard deviations: higher leaves fewer plateaus);
    trowel strokes stretched x U[3, 8] at an angle U[0, pi); dirt U[0, 0.15] (darkening of low areas); mottling
    U[0.01, 0.06]; brightness U[0.85, 1.1]; roughness U[0.55, 0.95], tops U[0.0, 0.15] smoother.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, layer, new_seed, rgb, uniform
from generator.svbrdf.measured import PIGMENTS

NAME = "plaster"
STYLES = ("knockdown", "orange_peel", "trowel")


@dataclass(frozen=True)
class Params:
    seed: int
    paint: str
    style: str
    f_max: float
    relief: float
    threshold: float
    stretch: float
    angle: float
    dirt: float
    mottling: float
    brightness: float
    roughness: float
    top_smoothing: float


def sample(rng: np.random.Generator) -> Params:
    return Params(
        seed=new_seed(rng),
        paint=choice(rng, PIGMENTS),
        style=choice(rng, STYLES),
        f_max=uniform(rng, 8.0, 40.0),
        relief=uniform(rng, 0.05, 0.3),
        threshold=uniform(rng, -0.2, 0.6),
        stretch=uniform(rng, 3.0, 8.0),
        angle=uniform(rng, 0.0, np.pi),
        dirt=uniform(rng, 0.0, 0.15),
        mottling=uniform(rng, 0.01, 0.06),
        brightness=uniform(rng, 0.85, 1.1),
        roughness=uniform(rng, 0.55, 0.95),
        top_smoothing=uniform(rng, 0.0, 0.15),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.paint,)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    if p.style == "knockdown":
        x = noise.spectral_noise(rng, n, f_min=2, f_max=p.f_max, slope=1.0)
        h = noise.smoothstep(p.threshold, p.threshold + 0.35, x)  # flattened splatter plateaus
    elif p.style == "orange_peel":
        h = noise.spectral_noise(rng, n, f_min=p.f_max / 2, f_max=2 * p.f_max, slope=0.5)
    else:
        strokes = noise.spectral_noise(rng, n, f_min=1, f_max=p.f_max, slope=1.2, stretch=p.stretch, angle=p.angle)
        h = noise.smoothstep(p.threshold - 0.5, p.threshold + 0.5, strokes)
    fine = noise.spectral_noise(rng, n, f_min=32, f_max=n / 2, slope=0.3)
    mottle = noise.spectral_noise(rng, n, f_min=1, f_max=8, slope=1.2)
    h01 = (h - h.min()) / max(float(np.ptp(h)), 1e-12)  # 0 in the lowest .. 1 on the highest texel
    height = noise.with_slope(h, p.relief) + noise.with_slope(fine, 0.02)
    shade = (1.0 - p.dirt * (1.0 - h01)) * (1.0 + p.mottling * mottle)
    base = rgb(table, p.paint) * p.brightness * shade[..., None]
    rough = p.roughness - p.top_smoothing * h01 + 0.02 * fine
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0(table, p.paint))
