"""Wood: planks (rows of boards at random offsets) or basket-weave parquet, with growth rings, pores and grooves.

Source: the wood colour. PhysicallyBased has no wood entry; we take its measured albedos of wood-fibre and
wood-toned materials, "Cardboard" (unbleached wood pulp), "Egg Shell (Brown)" and "Chocolate" (dark timber), as
the earlywood colour; latewood is that colour darkened. Dielectric, F0 from the entry's IOR (1.5).

Sampled ranges (map units):
    layout planks (p 0.6): rows U{3..8} of U{1..3} boards each, row offsets U[0, 1) boards; parquet: U{2..4}
    blocks per side, U{3..5} slats per block, slats along u and v alternating like a chequerboard;
    rings U[4, 14] per board width, ring warp U[0.3, 1.5] rings (noise stretched x8 along the grain), latewood
    width U[0.2, 0.5] of a ring, latewood darkness U[0.45, 0.75]; per-board brightness jitter U[0.05, 0.2];
    brightness U[0.8, 1.15]; groove width U[0.002, 0.006], groove slope U[0.2, 0.6]; pore slope U[0.02, 0.08];
    varnish roughness U[0.15, 0.55], latewood roughness offset U[0.0, 0.2].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, new_seed, rgb, uniform

NAME = "wood"
WOODS = ("Cardboard", "Egg Shell (Brown)", "Chocolate")


@dataclass(frozen=True)
class Params:
    seed: int
    wood: str
    layout: str
    """"planks" | "parquet"."""
    rows: int
    """planks: board rows; parquet: blocks per side."""
    per_row: int
    """planks: boards per row; parquet: slats per block."""
    rings: float
    warp: float
    latewood_width: float
    latewood_dark: float
    jitter: float
    brightness: float
    groove_width: float
    groove_slope: float
    pore_slope: float
    roughness: float
    latewood_roughness: float


def sample(rng: np.random.Generator) -> Params:
    planks = rng.uniform() < 0.6
    return Params(
        seed=new_seed(rng),
        wood=choice(rng, WOODS),
        layout="planks" if planks else "parquet",
        rows=integer(rng, 3, 8) if planks else integer(rng, 2, 4),
        per_row=integer(rng, 1, 3) if planks else integer(rng, 3, 5),
        rings=uniform(rng, 4.0, 14.0),
        warp=uniform(rng, 0.3, 1.5),
        latewood_width=uniform(rng, 0.2, 0.5),
        latewood_dark=uniform(rng, 0.45, 0.75),
        jitter=uniform(rng, 0.05, 0.2),
        brightness=uniform(rng, 0.8, 1.15),
        groove_width=uniform(rng, 0.002, 0.006),
        groove_slope=uniform(rng, 0.2, 0.6),
        pore_slope=uniform(rng, 0.02, 0.08),
        roughness=uniform(rng, 0.15, 0.55),
        latewood_roughness=uniform(rng, 0.0, 0.2),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.wood,)


def _boards(p: Params, n: int, rng: np.random.Generator):
    """Per texel: board id, across-grain coordinate t (in board widths), grain along u (bool), edge distance."""
    if p.layout == "planks":
        offsets = rng.uniform(0.0, 1.0, size=p.rows)
        row, col, x, y = noise.bond(n, p.rows, p.per_row, offsets)
        ident = row * p.per_row + col
        edge = np.minimum(np.minimum(y, 1.0 - y) / p.rows, np.minimum(x, 1.0 - x) / p.per_row)
        return ident, y, np.ones((n, n), dtype=bool), edge
    B, S = p.rows, p.per_row
    u, v = noise.grid(n)
    bu, bv = u * B, v * B
    iu, iv = np.floor(bu).astype(np.int64), np.floor(bv).astype(np.int64)
    fu, fv = bu - iu, bv - iv
    along_u = (iu + iv) % 2 == 0  # slats along u are stacked along v
    across = np.where(along_u, fv, fu) * S
    slat = np.floor(across).astype(np.int64)
    t = across - slat
    block_edge = np.minimum(np.minimum(fu, 1 - fu), np.minimum(fv, 1 - fv)) / B
    edge = np.minimum(block_edge, np.minimum(t, 1 - t) / (B * S))
    ident = (iv * B + iu) * S + slat
    return ident, t, along_u, edge


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    ident, t, along_u, edge = _boards(p, n, rng)
    nb = int(ident.max()) + 1
    board_phase = rng.uniform(0.0, 1.0, size=nb)[ident]
    board_jit = 1.0 + p.jitter * rng.uniform(-1.0, 1.0, size=nb)[ident]
    warp_u = noise.spectral_noise(rng, n, f_min=1, f_max=24, slope=1.2, stretch=8.0, angle=0.0)
    warp_v = noise.spectral_noise(rng, n, f_min=1, f_max=24, slope=1.2, stretch=8.0, angle=np.pi / 2)
    fibre_u = noise.spectral_noise(rng, n, f_min=16, f_max=128, slope=0.3, stretch=12.0, angle=0.0)
    fibre_v = noise.spectral_noise(rng, n, f_min=16, f_max=128, slope=0.3, stretch=12.0, angle=np.pi / 2)
    warp = np.where(along_u, warp_u, warp_v)
    fibre = np.where(along_u, fibre_u, fibre_v)
    ring = np.mod(p.rings * t + board_phase * p.rings + p.warp * warp, 1.0)
    lw = p.latewood_width
    late = noise.smoothstep(1.0 - lw, 1.0 - 0.3 * lw, ring)
    shade = (1.0 - (1.0 - p.latewood_dark) * late) * board_jit * (1.0 + 0.06 * fibre)
    base = rgb(table, p.wood) * p.brightness * shade[..., None]
    groove = 1.0 - noise.smoothstep(0.0, p.groove_width, edge)  # 1 at a board edge
    height = -p.groove_slope * p.groove_width * groove + noise.with_slope(fibre, p.pore_slope) * (1.0 - groove)
    rough = p.roughness + p.latewood_roughness * late + 0.03 * fibre + 0.3 * groove
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0(table, p.wood))
