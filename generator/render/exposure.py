"""Exposure: the per-scene scale that makes the beauty neither black nor clipped (pure numpy).

Rule (applied by the worker to every frame of a room, from a metering render of the scene, ``meter_frames``):

    metered = the pixels of the metering render that show a surface: not the sky, a window or a lamp
              (``light_instances``; a camera exposing for the room lets its light sources clip, as a sunlit
              window does in any indoor photograph). All pixels when none is left.
    L      = luminance of the metered linear beauty, 0.2126 R + 0.7152 G + 0.0722 B (Rec. 709)
    peak   = the (1 - CLIP_FRACTION) quantile of max(R, G, B)
    key    = exp(mean(log(L + EPS * peak)))                   log-average luminance (Reinhard et al. 2002); the
                                                              floor is relative, so the rule is scale invariant
    stops  = min(log2(KEY / key), log2(1 / peak))             the key at KEY, unless that clips more than
                                                              CLIP_FRACTION of the metered pixels
    stops  = floor(stops * 8) / 8, clamped to [MIN_STOPS, MAX_STOPS]    (1/8-stop steps, rounded down, so the
                                                              metering noise of two processes rarely moves it)

The stored beauty is the rendered radiance times 2**stops (linear, so the scale is the only change); the stops go
into the frame's manifest line (``exposure_stops``) and the EXR header. A pixel is *clipped* when any channel of
the exposed beauty is >= 1 (it would saturate an 8-bit preview, TUM export or camera).

Why metering leaves the light sources out: a sunlit window is 2**7–2**10 times brighter than the room behind it;
counting it, the clip rule exposed the two sunlit rooms of the default set for their windows, and their interiors
came out at a median luminance of 0.001–0.006 (black in 8 bits).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CLIP_FRACTION", "EPS", "KEY", "clipped_fraction", "exposure_stops", "light_instances", "luminance",
           "meter_frames", "surface_pixels"]

KEY = 0.10
"""Target log-average luminance of the metered pixels: 0.7 stop under photographic mid-grey (0.18), as cameras
meter scenes with highlights; on the default set's rooms it leaves 0.92 % of the pixels of the median frame clipped,
0.36 % of its surface pixels (``python -m generator.pipeline.roomstats data/default``)."""
CLIP_FRACTION = 0.01
"""Largest fraction of metered pixels the exposure may clip."""
EPS = 1e-4
"""Relative floor of the luminance inside the log (times peak): a black pixel counts as 1e-4 of the peak."""
MIN_STOPS, MAX_STOPS = -30.0, 30.0
"""Clamp of the exposure (stops); a black metering image (peak 0) gets MAX_STOPS, never infinity."""


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance (...,) of linear rgb (..., 3)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    return 0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]


def light_instances(spec) -> set[int]:
    """Instance ids a room's metering leaves out: 0 (the world: sky seen directly), every object with a
    transmissive part (windows: the sky shows through them) and every object with an emitting part (lamps)."""
    from generator.spec.passes import emits

    out = {0}
    for o in spec.objects:
        for part in o.parts:
            m = spec.materials.get(part.material or o.material)
            if m is not None and (m.transmission > 0 or emits(m.emission_strength, m.emission_color)):
                out.add(int(o.instance))
    return out


def surface_pixels(instance: np.ndarray, spec) -> np.ndarray:
    """(...) bool: the pixels of an instance-id image (...) (float ids, as the ``instance`` pass or Cycles' object
    index) that show a surface, i.e. none of the spec's :func:`light_instances`."""
    return ~np.isin(np.rint(np.asarray(instance)).astype(np.int64), sorted(light_instances(spec)))


def exposure_stops(rgb: np.ndarray, metered: np.ndarray | None = None) -> float:
    """Exposure (stops) for linear beauty pixels rgb (..., 3) by the module's rule.

    Args:
        rgb: (..., 3) linear radiance; non-finite and negative values count as 0.
        metered: (...) bool, the pixels that show a surface (None: all); when none is True, all pixels.

    Example:
        >>> dark = np.full((4, 4, 3), 0.01)  # a uniform grey 1/10 of the key: +3.32 stops, in 1/8 steps
        >>> exposure_stops(dark)
        3.25
    """
    rgb = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    if metered is not None:
        metered = np.asarray(metered, dtype=bool)
        if metered.size != rgb.shape[0]:
            raise ValueError(f"metered: expected one bool per pixel ({rgb.shape[0]}), got shape {metered.shape}")
        if metered.any():
            rgb = rgb[metered.reshape(-1)]
    rgb = np.where(np.isfinite(rgb), np.maximum(rgb, 0.0), 0.0)
    peak = float(np.quantile(rgb.max(axis=1), 1.0 - CLIP_FRACTION))
    if peak <= 0:
        return MAX_STOPS
    key = math.exp(float(np.mean(np.log(luminance(rgb) + EPS * peak))))
    stops = math.floor(min(math.log2(KEY / key), math.log2(1.0 / peak)) * 8) / 8
    return float(min(max(stops, MIN_STOPS), MAX_STOPS))


def clipped_fraction(rgb: np.ndarray) -> float:
    """Fraction of pixels (..., 3) with a channel >= 1."""
    rgb = np.asarray(rgb).reshape(-1, 3)
    return float(np.mean(rgb.max(axis=1) >= 1.0))


def meter_frames(num_frames: int, k: int = 3) -> list[int]:
    """The frames a room is metered on: k frames spread over the path (first, middle, last for k = 3).

    Example:
        >>> meter_frames(12), meter_frames(1)
        ([0, 6, 11], [0])
    """
    return sorted({round(i * (num_frames - 1) / max(k - 1, 1)) for i in range(k)}) if num_frames > 1 else [0]
