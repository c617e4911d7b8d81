"""Marble and polished stone: turbulent veins over a cloudy ground, optionally cut into slabs with thin joints.

Sources: the stone ("Marble") and the vein colour (one of "Charcoal", "Gray Card", "Toner (Black)",
"Terracotta", "Grass", "Sand"); dielectrics, F0 from their IORs (1.5).

Sampled ranges (map units):
    vein direction (ku, kv) integers in [-3, 3]^2 \\ (0, 0) cycles per map (so the veins wrap); turbulence
    U[1.0, 3.5] rad x noise (1..16 cycles); sharpness U[6, 30] (exponent of 1 - |sin|); vein strength U[0.3, 0.8];
    a second vein set at strength x U[0.2, 0.5]; cloudiness U[0.03, 0.1]; brightness U[0.85, 1.1]; polish
    roughness U[0.04, 0.25], veins + U[0.0, 0.2]; slabs 1 (p 0.4) or U{2..4} per side with joints of width
    U[0.002, 0.005] and slope U[0.2, 0.5]; honing slope U[0.003, 0.02].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf import noise
from generator.svbrdf.families._base import choice, f0, integer, layer, lerp, new_seed, rgb, uniform

NAME = "marble"
STONES = ("Marble",)
VEINS = ("Charcoal", "Gray Card", "Toner (Black)", "Terracotta", "Grass", "Sand")


@dataclass(frozen=True)
class Params:
    seed: int
    stone: str
    vein: str
    ku: int
    kv: int
    turbulence: float
    sharpness: float
    strength: float
    secondary: float
    cloudiness: float
    brightness: float
    roughness: float
    vein_roughness: float
    slabs: int
    joint_width: float
    joint_slope: float
    honing: float


def _direction(rng: np.random.Generator) -> tuple[int, int]:
    while True:
        ku, kv = integer(rng, -3, 3), integer(rng, -3, 3)
        if (ku, kv) != (0, 0):
            return ku, kv


def sample(rng: np.random.Generator) -> Params:
    ku, kv = _direction(rng)
    return Params(
        seed=new_seed(rng),
        stone=choice(rng, STONES),
        vein=choice(rng, VEINS),
        ku=ku,
        kv=kv,
        turbulence=uniform(rng, 1.0, 3.5),
        sharpness=uniform(rng, 6.0, 30.0),
        strength=uniform(rng, 0.3, 0.8),
        secondary=uniform(rng, 0.2, 0.5),
        cloudiness=uniform(rng, 0.03, 0.1),
        brightness=uniform(rng, 0.85, 1.1),
        roughness=uniform(rng, 0.04, 0.25),
        vein_roughness=uniform(rng, 0.0, 0.2),
        slabs=1 if rng.uniform() < 0.4 else integer(rng, 2, 4),
        joint_width=uniform(rng, 0.002, 0.005),
        joint_slope=uniform(rng, 0.2, 0.5),
        honing=uniform(rng, 0.003, 0.02),
    )


def sources(p: Params) -> tuple[str, ...]:
    return (p.stone, p.vein)


def generate(p: Params, n: int, table):
    rng = np.random.default_rng(p.seed)
    u, v = noise.grid(n)
    turb = noise.spectral_noise(rng, n, f_min=1, f_max=16, slope=1.3)
    turb2 = noise.spectral_noise(rng, n, f_min=1, f_max=24, slope=1.1)
    phase = 2 * np.pi * (p.ku * u + p.kv * v) + p.turbulence * turb
    phase2 = 2 * np.pi * (-p.kv * u + p.ku * v) + p.turbulence * turb2
    vein = (1.0 - np.abs(np.sin(phase))) ** p.sharpness
    vein = np.maximum(vein, p.secondary * (1.0 - np.abs(np.sin(phase2))) ** (2 * p.sharpness))
    cloud = noise.spectral_noise(rng, n, f_min=1, f_max=12, slope=1.0)
    ground = rgb(table, p.stone) * p.brightness
    base = lerp(ground, rgb(table, p.vein), p.strength * vein) * (1.0 + p.cloudiness * cloud)[..., None]
    height = noise.with_slope(noise.spectral_noise(rng, n, f_min=2, f_max=32, slope=1.0), p.honing)
    joint = np.zeros((n, n))
    if p.slabs > 1:
        fu, fv = np.mod(u * p.slabs, 1.0), np.mod(v * p.slabs, 1.0)
        d = np.minimum(np.minimum(fu, 1 - fu), np.minimum(fv, 1 - fv)) / p.slabs
        joint = 1.0 - noise.smoothstep(0.0, p.joint_width, d)
        height = height - p.joint_slope * p.joint_width * joint
    rough = p.roughness + p.vein_roughness * vein + 0.5 * joint
    f0_map = (1.0 - p.strength * vein) * f0(table, p.stone) + p.strength * vein * f0(table, p.vein)
    return layer(n, height=height, base_color=base, roughness=rough, f0_dielectric=f0_map)
