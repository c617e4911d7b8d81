"""Helpers shared by the family modules: sampling with JSON-stable floats, measured colours, layer assembly."""

from __future__ import annotations

import numpy as np

from generator.svbrdf.maps import Layer
from generator.svbrdf.measured import MeasuredEntry, f0_from_ior

__all__ = ["choice", "f0", "integer", "layer", "lerp", "new_seed", "rgb", "round9", "uniform"]


def round9(x: float) -> float:
    """Round a sampled float to 1e-9 so that specs' JSON is byte-stable across platforms' last-ulp differences;
    -0.0 -> 0.0. (The generator's one rounding rule: generator.svbrdf.materials and the samplers use it too.)

    Example:
        >>> round9(0.1234567891234), round9(-0.0)
        (0.123456789, 0.0)
    """
    return round(float(x), 9) + 0.0


_r = round9


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """U[lo, hi], rounded to 1e-9."""
    return _r(rng.uniform(lo, hi))


def integer(rng: np.random.Generator, lo: int, hi: int) -> int:
    """Uniform integer in [lo, hi] (both included)."""
    return int(rng.integers(lo, hi + 1))


def choice(rng: np.random.Generator, options):
    """One of ``options`` (a tuple), uniformly."""
    return options[int(rng.integers(len(options)))]


def new_seed(rng: np.random.Generator) -> int:
    """The seed (in [0, 2^31)) of the generator a family's maps draw their noise from."""
    return int(rng.integers(0, 2**31 - 1))


def rgb(table, name: str) -> np.ndarray:
    """(3,) linear colour of a measured entry."""
    return np.asarray(table[name].color, dtype=np.float64)


def f0(table, name: str) -> float:
    """Dielectric F0 of a measured entry, ((ior - 1) / (ior + 1))^2 (a metal's entry has no IOR: error)."""
    e: MeasuredEntry = table[name]
    if e.ior is None:
        raise ValueError(f"measured entry {name!r} is a metal: it has no dielectric F0")
    return f0_from_ior(e.ior)


def lerp(a, b, t: np.ndarray) -> np.ndarray:
    """(1 - t) a + t b with t (H, W) broadcast against colours (3,) or (H, W, 3) -> (H, W, 3)."""
    t3 = t[..., None]
    return (1.0 - t3) * np.asarray(a, dtype=np.float64) + t3 * np.asarray(b, dtype=np.float64)


def layer(n: int, *, height, base_color, roughness, metallic=0.0, f0_dielectric=0.04) -> Layer:
    """A Layer with scalars / (3,) colours broadcast to (n, n) / (n, n, 3), float64 copies."""
    full = lambda x: np.array(np.broadcast_to(np.asarray(x, dtype=np.float64), (n, n)))
    return Layer(
        height=full(height),
        base_color=np.array(np.broadcast_to(np.asarray(base_color, dtype=np.float64), (n, n, 3))),
        metallic=full(metallic),
        f0_dielectric=full(f0_dielectric),
        roughness=full(roughness),
    )
