"""Periodic (tileable) pattern primitives on an n x n texel grid, pure numpy.

Every field here is a function of *map coordinates* (u, v) in [0, 1)^2 — u along image columns, v along image
rows, texel (row i, col j) at its centre (u, v) = ((j + 0.5) / n, (i + 0.5) / n) — that is periodic with period 1
in both, so a map wraps around without a seam. The random draws of a primitive do not depend on n (spectral
coefficients are drawn per cycles-per-map frequency, cellular feature points per cell, segments in map units), so
the same rng state gives the same pattern at every resolution, sampled more or less finely (the Blender tests run
at 32^2 what the dataset builds at 256^2). Heights are in map units too (a fraction of the map's width): a normal
computed from (u, v, h) does not depend on the map's size in metres.

Primitives:
    * spectral_noise: Gaussian noise with amplitude spectrum |k_eff|^-slope between f_min and f_max cycles per map
      (k_eff stretches frequencies along one direction for streaks); zero mean, unit standard deviation.
    * cellular: jittered-grid Worley noise (nearest and second-nearest feature distances F1 <= F2, cell id),
      toroidal distances.
    * bond: a running-bond layout (rows of equal cells, each row shifted by its own offset): brick, tile, plank.
    * segments_mask: a soft mask of K line segments (scratches), toroidal.
    * blur: periodic Gaussian blur (FFT).
    * slope_rms / with_slope: the root-mean-square slope |grad h| of a height field, and h rescaled to a given one.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "blur",
    "bond",
    "cellular",
    "grid",
    "height_gradient",
    "segments_mask",
    "slope_rms",
    "smoothstep",
    "spectral_noise",
    "with_slope",
]


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Texel-centre map coordinates: u (n, n) along columns, v (n, n) along rows, both in (0, 1)."""
    c = (np.arange(n, dtype=np.float64) + 0.5) / n
    v, u = np.meshgrid(c, c, indexing="ij")  # (n, n): v varies along rows
    return u, v


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    """Hermite step: 0 for x <= e0, 1 for x >= e1, 3t^2 - 2t^3 between (e1 > e0)."""
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def spectral_noise(
    rng: np.random.Generator,
    n: int,
    *,
    f_min: float = 1.0,
    f_max: float = 32.0,
    slope: float = 1.5,
    stretch: float = 1.0,
    angle: float = 0.0,
) -> np.ndarray:
    """Periodic Gaussian noise by spectral synthesis at the texel centres; (n, n) float64, mean 0, std 1.

    The field is the trigonometric polynomial f(u, v) = Re sum_k b_k exp(2 pi i (kx u + ky v)) / sigma over integer
    frequencies k = (kx, ky), kx >= 0 (cycles per map, so f is exactly periodic), with b_k = w_k a_k c_k: c_k
    complex standard normal, w_k = 1 for kx = 0 and 2 otherwise (the half-plane stands for the whole), and
    amplitude a_k = k_eff^-slope for f_min <= k_eff <= f_max (else 0), k_eff = sqrt((stretch k_par)^2 + k_perp^2)
    with k_par the component along (cos angle, sin angle) in (u, v): stretch > 1 suppresses variation along that
    direction, giving streaks parallel to it (brushing, grain, fibres). sigma is f's exact standard deviation
    over the torus, sqrt(sum |b_k|^2 / 2 + Re sum_ky b_(0,ky) b_(0,-ky) / 2). The coefficients are drawn for every
    kx in [0, K], ky in [-K, K], K = ceil(f_max), in a fixed order independent of n, so every resolution samples
    the same f; frequencies at or above n's Nyquist limit (|kx|, |ky| >= n / 2) are dropped (then sigma is that of
    the kept ones). Sampled at (u, v) = ((j + 0.5) / n, (i + 0.5) / n) by one inverse real FFT.

    Args:
        rng: the generator (one draw of (2K+1)(K+1) x 2 normals). n: texels per side. f_min > 0, f_max: band in
            cycles per map. slope: spectral decay. stretch: >= 1; angle: radians from the u axis towards v.
    Returns:
        (n, n) float64; all zeros if no frequency is kept.

    Example:
        >>> x = spectral_noise(np.random.default_rng(0), 64, f_max=8.0)
        >>> x.shape, round(float(x.mean()), 12), round(float(x.std()), 12)
        ((64, 64), 0.0, 1.0)
    """
    K = int(math.ceil(f_max))
    coef = rng.standard_normal((2 * K + 1, K + 1)) + 1j * rng.standard_normal((2 * K + 1, K + 1))  # ky=-K..K, kx=0..K
    ky = np.arange(-K, K + 1, dtype=np.float64)[:, None]
    kx = np.arange(0, K + 1, dtype=np.float64)[None, :]
    c, s = math.cos(angle), math.sin(angle)
    k_eff = np.sqrt((stretch * (kx * c + ky * s)) ** 2 + (-kx * s + ky * c) ** 2)  # (2K+1, K+1)
    keep = (k_eff >= f_min) & (k_eff <= f_max) & (k_eff > 0) & (np.abs(ky) < n / 2) & (kx < n / 2)
    b = np.where(keep, np.power(np.maximum(k_eff, 1e-12), -slope) * np.where(kx == 0, 1.0, 2.0) * coef, 0.0)
    col0 = b[:, 0]  # kx = 0, ky = -K..K; its mirror ky -> -ky is the reversed column
    ms = 0.5 * float(np.sum(np.abs(b) ** 2)) + 0.5 * float(np.real(np.sum(col0 * col0[::-1])))
    if ms <= 0.0:
        return np.zeros((n, n))
    shift = np.exp(1j * np.pi * (kx + ky) / n)  # sample at texel centres: x -> x + 0.5 / n
    spec = np.zeros((n, n // 2 + 1), dtype=np.complex128)
    rows = np.mod(np.arange(-K, K + 1), n)
    kr = np.abs(np.arange(-K, K + 1)) < n / 2
    kc = np.arange(K + 1) < n / 2
    # irfft2 of X gives Re sum w_k X_k e(k.x) / n^2 (the kx = 0 column enters once, its imaginary part dropped)
    spec[np.ix_(rows[kr], np.arange(K + 1)[kc])] = ((b * shift) * (n * n / np.where(kx == 0, 1.0, 2.0)))[np.ix_(kr, kc)]
    return np.fft.irfft2(spec, s=(n, n)) / math.sqrt(ms)


def cellular(
    rng: np.random.Generator, n: int, cells: int, *, jitter: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Periodic jittered-grid Worley noise with cells x cells cells (one feature point per cell).

    The feature point of cell (a, b) is at ((b + 0.5 + jitter (r - 0.5)) / cells, (a + 0.5 + jitter (r' - 0.5)) /
    cells), r, r' ~ U[0, 1) drawn for all cells at once (cells^2 x 2 draws); distances are toroidal, in map units.
    jitter <= 1 keeps every point in its own cell, so the two nearest points lie among the 3 x 3 neighbour cells.

    Returns:
        F1 (n, n), F2 (n, n) distances to the nearest and second-nearest point (F1 <= F2), and the (n, n) int64
        id (a * cells + b) of the nearest point's cell.
    """
    jit = rng.uniform(0.0, 1.0, size=(cells, cells, 2))
    px = (np.arange(cells)[None, :] + 0.5 + jitter * (jit[..., 0] - 0.5)) / cells  # (cells, cells) u of point
    py = (np.arange(cells)[:, None] + 0.5 + jitter * (jit[..., 1] - 0.5)) / cells
    c = (np.arange(n, dtype=np.float64) + 0.5) / n
    cell_of = np.floor(c * cells).astype(np.int64)  # (n,) the cell of a texel row / column
    d2 = np.empty((9, n, n))
    ids = np.empty((9, n, n), dtype=np.int64)
    k = 0
    for da in (-1, 0, 1):
        a = cell_of + da  # (n,) neighbour cell row per texel row
        aw = np.mod(a, cells)
        for db in (-1, 0, 1):
            b = cell_of + db
            bw = np.mod(b, cells)
            # the neighbour's point, unwrapped next to the texel: its wrapped position plus the cell shift
            qx = px[aw[:, None], bw[None, :]] + ((b - bw) / cells)[None, :]  # (n, n)
            qy = py[aw[:, None], bw[None, :]] + ((a - aw) / cells)[:, None]
            d2[k] = (c[None, :] - qx) ** 2 + (c[:, None] - qy) ** 2
            ids[k] = aw[:, None] * cells + bw[None, :]
            k += 1
    f1 = d2.min(axis=0)  # (n, n); a reduction over the leading axis is fast, argmin over it is not
    ident = ids[0].copy()
    f2 = np.full((n, n), np.inf)
    for k in range(9):
        hit = d2[k] == f1
        ident[hit] = ids[k][hit]
        f2 = np.minimum(f2, np.where(hit, np.inf, d2[k]))
    return np.sqrt(f1), np.sqrt(f2), ident


def bond(n: int, rows: int, cols: int, offsets) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Running-bond layout: ``rows`` rows of ``cols`` equal cells; row r is shifted along u by offsets[r] cells.

    Periodic for any offsets (each row repeats with period 1 along u, the rows with period 1 along v).

    Returns:
        row (n, n) int64 in [0, rows), col (n, n) int64 in [0, cols), and the local coordinates x, y (n, n) in
        [0, 1) inside the cell (x along u, y along v).
    """
    u, v = grid(n)
    yv = v * rows
    row = np.floor(yv).astype(np.int64)
    y = yv - row
    xu = u * cols - np.asarray(offsets, dtype=np.float64)[row]
    colf = np.floor(xu)
    x = xu - colf
    return row, np.mod(colf.astype(np.int64), cols), x, y


def segments_mask(n: int, a: np.ndarray, b: np.ndarray, width: float) -> np.ndarray:
    """Periodic mask of K line segments a_k -> b_k: 1 - smoothstep(0, width, toroidal distance to the nearest).

    Only the texels within ``width`` of a segment's bounding box are visited (the mask is 0 beyond ``width``).

    Args:
        n: texels per side; a, b: (K, 2) end points (u, v) in map units, segments shorter than 0.5;
        width: map units (> 0).
    Returns:
        (n, n) float64 in [0, 1] (all 0 for K = 0).
    """
    out = np.zeros((n, n))
    for k in range(len(a)):
        p0 = np.asarray(a[k], dtype=np.float64)
        d = np.asarray(b[k], dtype=np.float64) - p0
        lo = np.minimum(p0, p0 + d) - width
        hi = np.maximum(p0, p0 + d) + width
        j = np.arange(int(np.floor(lo[0] * n - 0.5)), int(np.ceil(hi[0] * n - 0.5)) + 1)  # texel columns, unwrapped
        i = np.arange(int(np.floor(lo[1] * n - 0.5)), int(np.ceil(hi[1] * n - 0.5)) + 1)
        du = ((j + 0.5) / n - p0[0])[None, :]  # (1, J) offsets from the start, in the unwrapped window
        dv = ((i + 0.5) / n - p0[1])[:, None]  # (I, 1)
        t = np.clip((du * d[0] + dv * d[1]) / max(float(d @ d), 1e-18), 0.0, 1.0)
        dist = np.sqrt((du - t * d[0]) ** 2 + (dv - t * d[1]) ** 2)  # (I, J)
        rows, cols = np.mod(i, n), np.mod(j, n)
        win = np.ix_(rows, cols)
        out[win] = np.maximum(out[win], 1.0 - smoothstep(0.0, width, dist))
    return out


def blur(x: np.ndarray, sigma: float) -> np.ndarray:
    """Periodic Gaussian blur of (n, n) ``x`` with standard deviation ``sigma`` in map units (FFT)."""
    n = x.shape[0]
    fy = np.fft.fftfreq(n)[:, None] * n  # cycles per map
    fx = np.fft.rfftfreq(n)[None, :] * n
    g = np.exp(-2.0 * math.pi**2 * sigma**2 * (fx**2 + fy**2))
    return np.fft.irfft2(np.fft.rfft2(x) * g, s=x.shape)


def height_gradient(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Periodic central differences of (n, n) h in map units: (dh/du, dh/dv), each (n, n).

    dh/du at column j = (h[:, j+1] - h[:, j-1]) * n / 2 (indices mod n); dh/dv likewise along rows.
    """
    n = h.shape[0]
    dhdu = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) * (n / 2.0)
    dhdv = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) * (n / 2.0)
    return dhdu, dhdv


def slope_rms(h: np.ndarray) -> float:
    """Root-mean-square of |grad h| (dimensionless: a slope of 0.1 tilts the normal by atan 0.1 = 5.7 deg)."""
    gu, gv = height_gradient(h)
    return float(np.sqrt(np.mean(gu**2 + gv**2)))


def with_slope(h: np.ndarray, slope: float) -> np.ndarray:
    """``h`` rescaled so that slope_rms(h) == slope (a flat h stays flat)."""
    s = slope_rms(h)
    return h * (slope / s) if s > 0 else h
