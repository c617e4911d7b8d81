"""Brick: a running bond of fired bricks with per-brick colour, rough faces and recessed mortar joints.

Sources: the brick ("Brick" or "Terracotta") and the mortar ("Concrete", "Gray Card", "Office Paper" or "Sand");
dielectrics, F0 from their IORs.

Sampled ranges (map units):
    rows U{6..16} per side; bricks per row round(rows / aspect), aspect U[2, 3.5] (at least 1); bond offset 0.5
    (p 0.7) or 1/3 of a brick per row; mortar width U[0.08, 0.18] of a brick's height; edge rounding
    U[0.05, 0.15] of it; joint slope U[0.3, 0.8]; per-brick brightness jitter U[0.08, 0.25] and hue jitter
    U[0.0, 0.08] (red vs green channel); face relief slope U[0.03, 0.1]; brightness U[0.8, 1.15]; roughness
    bricks U[0.75, 0.95], mortar U[0.85, 1.0].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform

NAME = "brick"
BRICKS = ("Brick", "Terracotta")
MORTARS = ("Concrete", "Gray Card", "Office Paper", "Sand")


@dataclass(frozen=True)
class Params:
    seed: int
    brick: str
    mortar: str
    rows: int
    per_row: int
    offset: float
    mortar_width: float
    rounding: float
    joint_slope: float
    jitter: float
    hue_jitter: float
    face_slope: float
    brightness: float
    roughness: float
    mortar_roughness: float


def sample(rng: np.random.Generator) -> Params:
    rows = integer(rng, 6, 16)
    return Params(
        seed=new_seed(rng),
        brick=choice(rng, BRICKS),
        mortar=choice(rng, MORTARS),
        rows=rows,
        per_row=max(1, round(rows / rng.uniform(2.0, 3.5))),
        offset=0.5 if rng.uniform() < 0.7 else 0.333333333,
        mortar_width=uniform(rng, 0.08, 0.18),
        rounding=uniform(rng, 0.05, 0.15),
        joint_slope=uniform(rng, 0.3, 0.8),
        jitter=uniform(rng, 0.08, 0.25),
        hue_jitter=uniform(rng, 0.0, 0.08),
        face_slope=uniform(rng, 0.03, 0.1),
        brightness=uniform(rng, 0.8, 1.15),
        roughness=uniform(rng, 0.75, 0.95),
        mortar_roughness=uniform(rng, 0.85, 1.0),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.brick, p.mortar)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    offsets = np.mod(np.arange(p.rows) * p.offset, 1.0)
    row, col, x, y = noise.bond(n, p.rows, p.per_row, offsets)
    wu, wv = 1.0 / p.per_row, 1.0 / p.rows
    d = np.minimum(np.minimum(x, 1.0 - x) * wu, np.minimum(y, 1.0 - y) * wv)
    g, b = p.mortar_width * wv / 2.0, p.rounding * wv
    face = noise.smoothstep(g, g + b, d)  # 0 mortar .. 1 brick face
    rough_face = noise.spectral_noise(rng, n, f_min=4, f_max=n / 2, slope=0.7)
    height = p.joint_slope * b * face + noise.with_slope(rough_face, p.face_slope)
    shape = (p.rows, p.per_row)
    jit = 1.0 + p.jitter * rng.uniform(-1.0, 1.0, size=shape)[row, col]
    hue = p.hue_jitter * rng.uniform(-1.0, 1.0, size=shape)[row, col]
    spots = noise.spectral_noise(rng, n, f_min=8, f_max=64, slope=0.6)
    tint = np.stack([1.0 + hue, 1.0 - hue, 1.0 - hue], axis=-1)  # (n, n, 3)
    brick_c = rgb(table, p.brick) * p.brightness * (jit * (1.0 + 0.08 * spots))[..., None] * tint
    mortar_c = rgb(table, p.mortar) * (1.0 + 0.05 * rough_face)[..., None]
    rough = (1.0 - face) * p.mortar_roughness + face * p.roughness + 0.02 * rough_face
    f0_map = (1.0 - face) * f0(table, p.mortar) + face * f0(table, p.brick)
    return layer(n, height=height, base_color=lerp(mortar_c, brick_c, face), roughness=rough, f0_dielectric=f0_map)
