"""Previews of material maps: a numpy rendering with the benchmark's BRDF (thesis eq. 14) and a contact-sheet row.

The generator does not import ``method`` (layout rule), so eq. 14 is written here once more for pictures only —
nothing is trained or scored on it. DESIGN.md's form and numerics:
    f = D / pi + 0.25 F D_ggx / ((N.l (1 - k) + k) (N.v (1 - k) + k)),  k = R^2 / 2,
    D_ggx = R^4 / (pi ((N.h)^2 R^4 + (1 - (N.h)^2))^2),  1 - (N.h)^2 formed as |N x h|^2,
    F = S + (1 - S) 2^(-5.55473 (v.h)^2 - 6.98316 (v.h)),
dot products clamped at 0, N, l, v, h normalised with a norm floor of 1e-12. The light is a point source of unit
intensity co-located with the camera ("flash", as Deschaintre et al. render their training inputs) at height
``distance`` (map widths) above the swatch centre; radiance = f (N.l) I / r^2, scaled by ``exposure``.
Frame: the swatch frame of maps.py (x along columns, y along rows, z out of the surface; the viewer is at +z).
"""

from __future__ import annotations

import numpy as np

__all__ = ["contact_row", "render_flash", "srgb8"]

_EPS = 1e-12


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), _EPS)


def render_flash(maps: dict[str, np.ndarray], *, distance: float = 1.0, exposure: float = 1.0) -> np.ndarray:
    """Flash-lit render of a swatch's maps, (H, W, 3) float64 linear radiance.

    Args:
        maps: "normal" (H, W, 3) unit, "diffuse" (H, W, 3), "roughness" (H, W, 1) or (H, W), "specular"
            (H, W, 3) — the flat family's four maps.
        distance: height of the flash above the swatch centre, in map widths; exposure: radiance scale.

    Example:
        >>> m = {"normal": np.tile([0.0, 0.0, 1.0], (4, 4, 1)), "diffuse": np.full((4, 4, 3), 0.5),
        ...      "roughness": np.full((4, 4), 1.0), "specular": np.zeros((4, 4, 3))}
        >>> img = render_flash(m, distance=1e6)   # far flash: l = v = h = N, r^2 = 1e12
        >>> # R = 1: D_ggx = 1 / pi, k = 1/2 so both denominators are 1; v.h = 1: F = 2^(-5.55473 - 6.98316)
        >>> expected = 0.5 / np.pi + 0.25 * 2 ** (-5.55473 - 6.98316) / np.pi
        >>> bool(np.allclose(img * 1e12, expected, rtol=1e-6))
        True
    """
    N = _unit(np.asarray(maps["normal"], dtype=np.float64))
    H, W = N.shape[:2]
    D = np.asarray(maps["diffuse"], dtype=np.float64)
    S = np.asarray(maps["specular"], dtype=np.float64)
    R = np.asarray(maps["roughness"], dtype=np.float64).reshape(H, W, 1)
    x = (np.arange(W) + 0.5) / W - 0.5
    y = (np.arange(H) + 0.5) / H - 0.5
    p = np.stack(np.broadcast_arrays(x[None, :], y[:, None], np.zeros((H, W))), axis=-1)  # (H, W, 3)
    to_flash = np.array([0.0, 0.0, distance]) - p
    r2 = np.sum(to_flash**2, axis=-1, keepdims=True)  # (H, W, 1)
    l = _unit(to_flash)
    v = l
    h = _unit(l + v)
    nl = np.clip(np.sum(N * l, -1, keepdims=True), 0.0, None)
    nv = np.clip(np.sum(N * v, -1, keepdims=True), 0.0, None)
    nh = np.clip(np.sum(N * h, -1, keepdims=True), 0.0, None)
    vh = np.clip(np.sum(v * h, -1, keepdims=True), 0.0, None)
    R4 = R**4
    sin2 = np.sum(np.cross(N, h) ** 2, -1, keepdims=True)
    d_ggx = R4 / (np.pi * (nh**2 * R4 + sin2) ** 2)
    k = R**2 / 2.0
    F = S + (1.0 - S) * np.exp2(-5.55473 * vh**2 - 6.98316 * vh)
    f = D / np.pi + 0.25 * F * d_ggx / ((nl * (1 - k) + k) * (nv * (1 - k) + k))
    return exposure * f * nl / r2


def srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear values in [0, 1] (clipped) -> 8-bit sRGB (IEC 61966-2-1 transfer curve), same shape, uint8."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def contact_row(maps: dict[str, np.ndarray], render: np.ndarray, *, gap: int = 2) -> np.ndarray:
    """One contact-sheet row, (H, 5 W + 4 gap, 3) uint8: normal ((n + 1) / 2), diffuse, roughness, specular (sRGB-
    encoded like colours), and the render (sRGB), separated by white columns ``gap`` wide.
    """
    H, W = render.shape[:2]
    tiles = [
        np.round((np.asarray(maps["normal"], dtype=np.float64) + 1.0) * 127.5).clip(0, 255).astype(np.uint8),
        srgb8(maps["diffuse"]),
        srgb8(np.repeat(np.asarray(maps["roughness"]).reshape(H, W, 1), 3, axis=-1)),
        srgb8(maps["specular"]),
        srgb8(render),
    ]
    sep = np.full((H, gap, 3), 255, dtype=np.uint8)
    out = [tiles[0]]
    for t in tiles[1:]:
        out += [sep, t]
    return np.concatenate(out, axis=1)
