"""Worn, scratched metal: painted metal whose paint has chipped off in patches and along scratches.

Sources: the metal (a METALS entry, F0 = its measured colour) and the paint (a PIGMENTS entry, dielectric F0
from its IOR). Metallic is 1 where the metal shows, 0 on paint, blended over the chip edges.

Sampled ranges (map units):
    bare fraction U[0.15, 0.6] (the quantile of the chip noise below which paint is gone); chip noise band
    1 .. U[6, 24] cycles per map; chip edge softness 0.06 standard deviations; paint thickness slope
    U[0.1, 0.35] (RMS slope of the paint-edge relief); scratches U{5..40}, length U[0.05, 0.3], width
    U[0.001, 0.004], groove depth U[0.0005, 0.002]; roughness metal U[0.15, 0.5], paint U[0.3, 0.8], scratches
    + U[0.05, 0.3]; paint brightness U[0.8, 1.1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform
from generator.svbrdf.measured import METALS, PIGMENTS

NAME = "worn_metal"


@dataclass(frozen=True)
class Params:
    seed: int
    metal: str
    paint: str
    bare: float
    chip_f_max: float
    paint_slope: float
    scratches: int
    scratch_length: float
    scratch_width: float
    scratch_depth: float
    metal_roughness: float
    paint_roughness: float
    scratch_roughness: float
    brightness: float


def sample(rng: np.random.Generator) -> Params:
    return Params(
        seed=new_seed(rng),
        metal=choice(rng, METALS),
        paint=choice(rng, PIGMENTS),
        bare=uniform(rng, 0.15, 0.6),
        chip_f_max=uniform(rng, 6.0, 24.0),
        paint_slope=uniform(rng, 0.1, 0.35),
        scratches=integer(rng, 5, 40),
        scratch_length=uniform(rng, 0.05, 0.3),
        scratch_width=uniform(rng, 0.001, 0.004),
        scratch_depth=uniform(rng, 0.0005, 0.002),
        metal_roughness=uniform(rng, 0.15, 0.5),
        paint_roughness=uniform(rng, 0.3, 0.8),
        scratch_roughness=uniform(rng, 0.05, 0.3),
        brightness=uniform(rng, 0.8, 1.1),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.metal, p.paint)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    chips = noise.spectral_noise(rng, n, f_min=1, f_max=p.chip_f_max, slope=1.3)
    t = float(np.quantile(chips, p.bare))
    paint = noise.smoothstep(t - 0.03, t + 0.03, chips)  # 1 painted .. 0 bare
    start = rng.uniform(0.0, 1.0, size=(p.scratches, 2))
    ang = rng.uniform(0.0, np.pi, size=p.scratches)
    length = p.scratch_length * rng.uniform(0.5, 1.0, size=p.scratches)
    end = start + length[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    scratch = noise.segments_mask(n, start, end, p.scratch_width)
    paint = paint * (1.0 - scratch)
    height = noise.with_slope(paint, p.paint_slope) - p.scratch_depth * scratch
    grain = noise.spectral_noise(rng, n, f_min=16, f_max=n / 2, slope=0.3)
    metal_c, paint_c = rgb(table, p.metal), rgb(table, p.paint) * p.brightness
    base = lerp(metal_c, paint_c, paint)
    rough = (1.0 - paint) * p.metal_roughness + paint * p.paint_roughness + p.scratch_roughness * scratch + 0.02 * grain
    return layer(
        n, height=height, base_color=base, roughness=rough, metallic=1.0 - paint, f0_dielectric=f0(table, p.paint)
    )
