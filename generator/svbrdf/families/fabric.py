"""Woven fabric: warp threads along v and weft threads along u interlaced in a plain, twill or basket weave.

Sources: the warp and the weft dye, two PIGMENTS entries (the same one with p 0.5); dielectric, F0 from IOR.

Sampled ranges (map units):
    weave plain | twill (2/2) | basket (2x2); threads 4 U{4..16} per side (a multiple of the weave's period 4,
    so the weave repeats exactly across the wrap); yarn relief slope U[0.15, 0.45]; fibre fuzz U[0.03, 0.1];
    per-thread brightness jitter U[0.02, 0.1]; brightness U[0.8, 1.1]; roughness U[0.7, 0.95] on yarn tops,
    + U[0.0, 0.1] in the hollows.
Height: at a crossing the upper yarn is the warp where the weave says so; each yarn's cross-section is
sqrt(sin(pi s)) across its width (s in [0, 1]); the lower yarn is sunk to 0.45 of it; the texel shows the higher
of the two (its colour and height).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, new_seed, rgb, uniform
from generator.svbrdf.measured import PIGMENTS

NAME = "fabric"
WEAVES = ("plain", "twill", "basket")


@dataclass(frozen=True)
class Params:
    seed: int
    warp: str
    weft: str
    weave: str
    threads: int
    relief: float
    fuzz: float
    jitter: float
    brightness: float
    roughness: float
    hollow_roughness: float


def sample(rng: np.random.Generator) -> Params:
    warp = choice(rng, PIGMENTS)
    weft = warp if rng.uniform() < 0.5 else choice(rng, PIGMENTS)
    return Params(
        seed=new_seed(rng),
        warp=warp,
        weft=weft,
        weave=choice(rng, WEAVES),
        threads=4 * integer(rng, 4, 16),
        relief=uniform(rng, 0.15, 0.45),
        fuzz=uniform(rng, 0.03, 0.1),
        jitter=uniform(rng, 0.02, 0.1),
        brightness=uniform(rng, 0.8, 1.1),
        roughness=uniform(rng, 0.7, 0.95),
        hollow_roughness=uniform(rng, 0.0, 0.1),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.warp,) if p.weft == p.warp else (p.warp, p.weft)


def _warp_on_top(weave: str, iu: np.ndarray, iv: np.ndarray) -> np.ndarray:
    if weave == "plain":
        return (iu + iv) % 2 == 0
    if weave == "twill":
        return (iu + iv) % 4 < 2
    return (iu // 2 + iv // 2) % 2 == 0


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    T = p.threads
    u, v = noise.grid(n)
    iu, iv = np.floor(u * T).astype(np.int64), np.floor(v * T).astype(np.int64)
    su, sv = u * T - iu, v * T - iv  # position across the warp (along u) and across the weft (along v)
    top = _warp_on_top(p.weave, iu, iv)
    band = {"f_min": T / 2, "f_max": min(4 * T, n / 2), "slope": 0.2, "stretch": 6.0}
    fuzz_warp = noise.spectral_noise(rng, n, angle=np.pi / 2, **band)  # fibres along the warp (v)
    fuzz_weft = noise.spectral_noise(rng, n, angle=0.0, **band)
    h_warp = np.sqrt(np.sin(np.pi * su)) * np.where(top, 1.0, 0.45) + p.fuzz * fuzz_warp
    h_weft = np.sqrt(np.sin(np.pi * sv)) * np.where(top, 0.45, 1.0) + p.fuzz * fuzz_weft
    show_warp = h_warp >= h_weft
    h = np.maximum(h_warp, h_weft)
    jit_warp = 1.0 + p.jitter * rng.uniform(-1.0, 1.0, size=T)[iu]
    jit_weft = 1.0 + p.jitter * rng.uniform(-1.0, 1.0, size=T)[iv]
    c_warp = rgb(table, p.warp) * (p.brightness * jit_warp)[..., None]
    c_weft = rgb(table, p.weft) * (p.brightness * jit_weft)[..., None]
    shade = (0.75 + 0.25 * np.clip(h, 0.0, 1.0))[..., None]  # self-shadowed hollows hold darker fibres
    base = np.where(show_warp[..., None], c_warp, c_weft) * shade
    rough = p.roughness + p.hollow_roughness * (1.0 - np.clip(h, 0.0, 1.0))
    f0_map = np.where(show_warp, f0(table, p.warp), f0(table, p.weft))
    return layer(n, height=noise.with_slope(h, p.relief), base_color=base, roughness=rough, f0_dielectric=f0_map)
