"""Rubber flooring or mats: raised round studs, ribs or a diamond tread on a rubber sheet, dusty in the recesses.

Sources: the rubber ("Tire", black; or a coloured compound coloured like "Terracotta", "Grass", "Gray Card" or
"Blackboard") and the dust ("Sand" or "Concrete"); dielectrics, F0 from their IORs.

Sampled ranges (map units):
    pattern studs | ribs | diamond; U{4..16} features per side; stud radius U[0.2, 0.35] of a cell, rib width
    U[0.3, 0.6] of a period; feature slope U[0.2, 0.6] over an edge of U[0.03, 0.08] cells; surface grain slope
    U[0.01, 0.04]; dust U[0, 0.3] in the recesses; brightness U[0.8, 1.2]; roughness U[0.55, 0.9], feature tops
    - U[0.05, 0.2].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform

NAME = "rubber"
COMPOUNDS = ("Tire", "Tire", "Terracotta", "Grass", "Gray Card", "Blackboard")
DUSTS = ("Sand", "Concrete")
PATTERNS = ("studs", "ribs", "diamond")


@dataclass(frozen=True)
class Params:
    seed: int
    compound: str
    dust: str
    pattern: str
    count: int
    size: float
    slope: float
    edge: float
    grain_slope: float
    dust_amount: float
    brightness: float
    roughness: float
    top_polish: float


def sample(rng: np.random.Generator) -> Params:
    pattern = choice(rng, PATTERNS)
    return Params(
        seed=new_seed(rng),
        compound=choice(rng, COMPOUNDS),
        dust=choice(rng, DUSTS),
        pattern=pattern,
        count=integer(rng, 4, 16),
        size=uniform(rng, 0.2, 0.35) if pattern != "ribs" else uniform(rng, 0.3, 0.6),
        slope=uniform(rng, 0.2, 0.6),
        edge=uniform(rng, 0.03, 0.08),
        grain_slope=uniform(rng, 0.01, 0.04),
        dust_amount=uniform(rng, 0.0, 0.3),
        brightness=uniform(rng, 0.8, 1.2),
        roughness=uniform(rng, 0.55, 0.9),
        top_polish=uniform(rng, 0.05, 0.2),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.compound, p.dust)


def _raised(p: Params, n: int) -> np.ndarray:
    """0 on the sheet .. 1 on a feature top."""
    u, v = noise.grid(n)
    fu, fv = np.mod(u * p.count, 1.0), np.mod(v * p.count, 1.0)
    if p.pattern == "studs":
        r = np.hypot(fu - 0.5, fv - 0.5)
        return 1.0 - noise.smoothstep(p.size - p.edge, p.size, r)
    if p.pattern == "ribs":
        d = np.abs(fv - 0.5)
        return 1.0 - noise.smoothstep(p.size / 2 - p.edge, p.size / 2, d)
    # diamond tread: elongated bars, alternately along the two diagonals in a chequerboard of cells
    iu, iv = np.floor(u * p.count), np.floor(v * p.count)
    flip = np.mod(iu + iv, 2.0) == 0
    a = np.where(flip, (fu - 0.5) + (fv - 0.5), (fu - 0.5) - (fv - 0.5)) / np.sqrt(2)
    b = np.where(flip, (fu - 0.5) - (fv - 0.5), (fu - 0.5) + (fv - 0.5)) / np.sqrt(2)
    bar = np.maximum(np.abs(a) / 0.3, np.abs(b) / (p.size / 2))  # < 1 inside the bar
    return 1.0 - noise.smoothstep(1.0 - p.edge * 4, 1.0, bar)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    raised = _raised(p, n)
    grain = noise.spectral_noise(rng, n, f_min=16, f_max=n / 2, slope=0.4)
    dust_n = noise.smoothstep(-0.5, 1.5, noise.spectral_noise(rng, n, f_min=1, f_max=12, slope=1.0))
    height = p.slope * (p.edge / p.count) * raised + noise.with_slope(grain, p.grain_slope)  # mean edge slope
    dust = p.dust_amount * (1.0 - raised) * dust_n
    base = lerp(rgb(table, p.compound) * p.brightness, rgb(table, p.dust), dust)
    rough = p.roughness - p.top_polish * raised + 0.2 * dust + 0.02 * grain
    f0_map = (1.0 - dust) * f0(table, p.compound) + dust * f0(table, p.dust)
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0_map)
