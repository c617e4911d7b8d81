"""Terrazzo: irregular stone chips of two to four kinds set in a cement binder, ground and polished.

Sources: the binder ("Concrete", "Porcelain", "Office Paper", "Gray Card" or "Terracotta") and the chip entries
(two to four of "Marble", "Brick", "Terracotta", "Asphalt (Fresh)", "Charcoal", "Porcelain", "Sand",
"Gray Card", "Egg Shell (White)", "Toner (Black)", "Grass"); dielectrics, F0 from their IORs.

Sampled ranges (map units):
    cells U{10..36} per side (one chip per cell, jitter 0.8); chip radius U[0.25, 0.45] cells x U[0.6, 1.2] per
    chip, outline perturbed by 25 % noise; chip brightness jitter U[0.05, 0.2]; binder speckle U[0.02, 0.08];
    brightness U[0.85, 1.1]; polish roughness U[0.08, 0.3], chips - U[0.0, 0.08]; chip relief slope
    U[0.02, 0.1] (chips stand proud after grinding).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform

NAME = "terrazzo"
BINDERS = ("Concrete", "Porcelain", "Office Paper", "Gray Card", "Terracotta")
CHIPS = (
    "Marble",
    "Brick",
    "Terracotta",
    "Asphalt (Fresh)",
    "Charcoal",
    "Porcelain",
    "Sand",
    "Gray Card",
    "Egg Shell (White)",
    "Toner (Black)",
    "Grass",
)


@dataclass(frozen=True)
class Params:
    seed: int
    binder: str
    chips: tuple[str, ...]
    cells: int
    radius: float
    jitter: float
    speckle: float
    brightness: float
    roughness: float
    chip_polish: float
    relief: float


def sample(rng: np.random.Generator) -> Params:
    k = integer(rng, 2, 4)
    chips = tuple(CHIPS[i] for i in sorted(rng.choice(len(CHIPS), size=k, replace=False)))
    return Params(
        seed=new_seed(rng),
        binder=choice(rng, BINDERS),
        chips=chips,
        cells=integer(rng, 10, 36),
        radius=uniform(rng, 0.25, 0.45),
        jitter=uniform(rng, 0.05, 0.2),
        speckle=uniform(rng, 0.02, 0.08),
        brightness=uniform(rng, 0.85, 1.1),
        roughness=uniform(rng, 0.08, 0.3),
        chip_polish=uniform(rng, 0.0, 0.08),
        relief=uniform(rng, 0.02, 0.1),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.binder, *p.chips)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    C = p.cells
    f1, _, ident = noise.cellular(rng, n, C, jitter=0.8)
    size = rng.uniform(0.6, 1.2, size=C * C)[ident]
    kind = rng.integers(0, len(p.chips), size=C * C)[ident]
    jit = 1.0 + p.jitter * rng.uniform(-1.0, 1.0, size=C * C)[ident]
    outline = noise.spectral_noise(rng, n, f_min=C, f_max=min(4 * C, n / 2), slope=0.5)
    r = f1 * C * (1.0 + 0.25 * outline)  # perturbed distance to the chip centre, in cells
    R = p.radius * size
    chip = 1.0 - noise.smoothstep(R - 0.04, R, r)
    chip_c = np.stack([rgb(table, name) for name in p.chips])[kind] * jit[..., None]  # (n, n, 3)
    speck = noise.spectral_noise(rng, n, f_min=32, f_max=n / 2, slope=0.2)
    binder_c = rgb(table, p.binder) * (1.0 + p.speckle * speck)[..., None]
    base = lerp(binder_c, chip_c, chip) * p.brightness
    chip_f0 = np.array([f0(table, name) for name in p.chips])[kind]
    f0_map = (1.0 - chip) * f0(table, p.binder) + chip * chip_f0
    rough = p.roughness - p.chip_polish * chip + 0.02 * speck
    return layer(n, height=noise.with_slope(chip, p.relief), base_color=base, roughness=rough, f0_dielectric=f0_map)
