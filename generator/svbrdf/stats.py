"""The material targets, measured on maps (pure numpy): spatial variation, relief, family shares.

Definitions:
    * spatially varying: the standard deviation over the swatch's texels, per channel, of diffuse, roughness or
      specular reaches VARYING_STD (0.02) in at least one channel of one of them;
    * relief: at least RELIEF_FRACTION (10 %) of the texels have a normal tilted more than RELIEF_DEG (5 deg) from
      the swatch's mean normal (the normalised mean of its unit normals);
    * family shares: the fraction of swatches per family (targets: >= 12 families present, none above 20 %).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

__all__ = ["RELIEF_DEG", "RELIEF_FRACTION", "VARYING_STD", "SwatchStats", "family_shares", "swatch_stats"]

VARYING_STD = 0.02
RELIEF_DEG = 5.0
RELIEF_FRACTION = 0.10


@dataclass(frozen=True)
class SwatchStats:
    max_std: float
    """Largest per-channel standard deviation over the texels among diffuse, roughness and specular."""
    tilted_fraction: float
    """Fraction of texels tilted more than RELIEF_DEG from the mean normal."""

    @property
    def varying(self) -> bool:
        return self.max_std >= VARYING_STD

    @property
    def relief(self) -> bool:
        return self.tilted_fraction >= RELIEF_FRACTION


def swatch_stats(maps: dict[str, np.ndarray]) -> SwatchStats:
    """Variation and relief of one swatch's maps.

    Args:
        maps: "normal" (H, W, 3) unit, "diffuse" (H, W, 3), "roughness" (H, W[, 1]), "specular" (H, W, 3).

    Example:
        >>> flat = {"normal": np.tile([0.0, 0.0, 1.0], (8, 8, 1)), "diffuse": np.full((8, 8, 3), 0.3),
        ...         "roughness": np.full((8, 8, 1), 0.5), "specular": np.full((8, 8, 3), 0.04)}
        >>> s = swatch_stats(flat)
        >>> s.varying, s.relief
        (False, False)
    """
    stds = []
    for name in ("diffuse", "roughness", "specular"):
        x = np.asarray(maps[name], dtype=np.float64)
        x = x.reshape(x.shape[0] * x.shape[1], -1)  # (H W, C)
        stds.append(float(x.std(axis=0).max()))
    n = np.asarray(maps["normal"], dtype=np.float64).reshape(-1, 3)
    mean = n.mean(axis=0)
    mean /= max(float(np.linalg.norm(mean)), 1e-12)
    cos = np.clip(n @ mean / np.maximum(np.linalg.norm(n, axis=1), 1e-12), -1.0, 1.0)
    tilted = float(np.mean(cos < math.cos(math.radians(RELIEF_DEG))))
    return SwatchStats(max_std=max(stds), tilted_fraction=tilted)


def family_shares(families) -> dict[str, float]:
    """Fraction of swatches per family name (sorted by name).

    Example:
        >>> family_shares(["wood", "brick", "wood", "cork"])
        {'brick': 0.25, 'cork': 0.25, 'wood': 0.5}
    """
    c = Counter(families)
    total = sum(c.values())
    return {k: c[k] / total for k in sorted(c)}
