"""The exposure rule (generator.exposure) on a dark scene and on a bright one, against values derived here."""

from __future__ import annotations

import math

import numpy as np

from generator.exposure import CLIP_FRACTION, KEY, clipped_fraction, exposure_stops, meter_frames


def _scene(rng, base: float, n_bright: int, bright: float, n: int = 10_000) -> np.ndarray:
    """n pixels of grey radiance ~ base * U[0.5, 1.5] and n_bright pixels of radiance ``bright`` (lamps, sky)."""
    rgb = np.repeat(base * rng.uniform(0.5, 1.5, size=(n, 1)), 3, axis=1)
    rgb[:n_bright] = bright
    return rgb


def test_dark_scene_is_brought_to_mid_grey():
    """A night room: radiance ~1e-3, 0.5 % lamp pixels at 5. The key rule decides (peak is below the clip rule):
    2**stops * key ~ KEY within one 1/8 stop, and fewer than CLIP_FRACTION of the pixels clip."""
    rgb = _scene(np.random.default_rng(0), 1e-3, 50, 5.0)
    stops = exposure_stops(rgb)
    L = 0.2126 * rgb[:, 0] + 0.7152 * rgb[:, 1] + 0.0722 * rgb[:, 2]
    peak = np.quantile(rgb.max(axis=1), 0.99)
    key = math.exp(np.mean(np.log(L + 1e-4 * peak)))
    assert stops > 5  # brightened by more than 32x
    assert KEY / 2 ** (1 / 8) <= 2**stops * key <= KEY + 1e-12
    assert clipped_fraction(rgb * 2**stops) <= CLIP_FRACTION


def test_bright_scene_is_limited_by_clipping():
    """A day room: most pixels ~0.5, 5 % sky through a window at 40. The key rule would clip the 5 %; the clip
    rule puts the 99th percentile at <= 1, so exactly the sky pixels beyond 1 % clip: <= 1 % clipped."""
    rgb = _scene(np.random.default_rng(1), 0.5, 500, 40.0)
    stops = exposure_stops(rgb)
    assert stops <= math.log2(1 / 40.0) + 1e-12  # the 99th percentile is a sky pixel
    assert clipped_fraction(rgb * 2**stops) == 0.0
    L = 0.2126 * rgb[:, 0] + 0.7152 * rgb[:, 1] + 0.0722 * rgb[:, 2]
    no_clip_rule = math.log2(KEY / math.exp(np.mean(np.log(L + 1e-4 * 40.0))))
    assert clipped_fraction(rgb * 2**no_clip_rule) > 0.04  # the key alone would clip the sky


def test_scale_invariance_black_and_extremes():
    rgb = _scene(np.random.default_rng(2), 0.05, 30, 2.0)
    a = exposure_stops(rgb)
    for c in (1e-6, 1e-3, 1.0, 64.0):  # exposing c * rgb takes log2(c) fewer stops (within the 1/8-stop rounding)
        assert abs(exposure_stops(c * rgb) - (a - math.log2(c))) <= 1 / 8 + 1e-9
    assert exposure_stops(np.zeros((10, 3))) == 30.0  # black: the clamp, not infinity
    assert exposure_stops(np.full((10, 3), np.nan)) == 30.0


def test_meter_frames():
    assert meter_frames(12) == [0, 6, 11] and meter_frames(2) == [0, 1] and meter_frames(1) == [0]
