"""Leather: pebbled grain, rounded cells between creases, with mottled colour and darker, rougher creases.

Source: "Skin I" .. "Skin VI" (PhysicallyBased's measured human skin albedos; leather is tanned hide) — the
entry's colour scaled by the brightness; dielectric, F0 from the entry's IOR (1.4).

Sampled ranges (map units):
    cells U{10..40} per side (jittered-grid Worley, jitter 0.9); crease width U[0.05, 0.2] of a cell; crease
    depth slope U[0.15, 0.45] (the cell relief's RMS slope); fine pebbling slope U[0.01, 0.05]; crease darkening
    U[0.55, 0.9]; mottling U[0.03, 0.12]; brightness U[0.7, 1.1]; roughness on cell tops U[0.3, 0.65],
    + U[0.1, 0.3] in creases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, new_seed, rgb, uniform

NAME = "leather"
SKINS = ("Skin I", "Skin II", "Skin III", "Skin IV", "Skin V", "Skin VI")


@dataclass(frozen=True)
class Params:
    seed: int
    hide: str
    cells: int
    crease_width: float
    crease_slope: float
    pebble_slope: float
    crease_dark: float
    mottling: float
    brightness: float
    roughness: float
    crease_roughness: float


def sample(rng: np.random.Generator) -> Params:
    return Params(
        seed=new_seed(rng),
        hide=choice(rng, SKINS),
        cells=integer(rng, 10, 40),
        crease_width=uniform(rng, 0.05, 0.2),
        crease_slope=uniform(rng, 0.15, 0.45),
        pebble_slope=uniform(rng, 0.01, 0.05),
        crease_dark=uniform(rng, 0.55, 0.9),
        mottling=uniform(rng, 0.03, 0.12),
        brightness=uniform(rng, 0.7, 1.1),
        roughness=uniform(rng, 0.3, 0.65),
        crease_roughness=uniform(rng, 0.1, 0.3),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.hide,)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    f1, f2, _ = noise.cellular(rng, n, p.cells, jitter=0.9)
    edge = (f2 - f1) * p.cells  # 0 on a cell border, in cell units
    cell = noise.smoothstep(0.0, p.crease_width * 3.0, edge)  # 0 in the crease .. 1 on the cell top
    crease = 1.0 - noise.smoothstep(0.0, p.crease_width, edge)
    pebble = noise.spectral_noise(rng, n, f_min=2 * p.cells, f_max=n / 2, slope=0.5)
    mottle = noise.spectral_noise(rng, n, f_min=1, f_max=16, slope=1.0)
    height = noise.with_slope(cell, p.crease_slope) + noise.with_slope(pebble, p.pebble_slope)
    shade = (1.0 - (1.0 - p.crease_dark) * crease) * (1.0 + p.mottling * mottle)
    base = rgb(table, p.hide) * p.brightness * shade[..., None]
    rough = p.roughness + p.crease_roughness * crease + 0.02 * pebble
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0(table, p.hide))
