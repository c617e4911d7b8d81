"""The exposure rule (generator.render.exposure) on a dark scene and on a bright one, against values derived here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from generator.render.exposure import (
    CLIP_FRACTION,
    KEY,
    clipped_fraction,
    exposure_stops,
    light_instances,
    meter_frames,
)
from generator.spec.passes import emits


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


def test_sunlit_window_is_left_to_clip():
    """A day room as the default set has them: an interior ~1e-3 and 5 % of window pixels at 40 (sky, 2**15 brighter).
    Metering all pixels exposes for the window (interior black: its luminance ~1e-3 / 40); metering the surfaces puts
    the interior's key at KEY (within 1/8 stop) and lets exactly the window clip."""
    rgb = _scene(np.random.default_rng(3), 1e-3, 500, 40.0)
    window = np.zeros(len(rgb), bool)
    window[:500] = True
    L = 0.2126 * rgb[:, 0] + 0.7152 * rgb[:, 1] + 0.0722 * rgb[:, 2]
    every = exposure_stops(rgb)
    assert np.median(L * 2**every) < 1e-3  # the old rule: a black interior
    stops = exposure_stops(rgb, ~window)
    inside = rgb[~window]
    Li = L[~window]
    key = math.exp(np.mean(np.log(Li + 1e-4 * np.quantile(inside.max(axis=1), 0.99))))
    assert KEY / 2 ** (1 / 8) <= 2**stops * key <= KEY + 1e-12
    exposed = rgb * 2**stops
    assert clipped_fraction(exposed[~window]) == 0.0 and clipped_fraction(exposed[window]) == 1.0
    # nothing metered (a frame of sky): all pixels, as without a mask; a mask of the wrong size is an error
    assert exposure_stops(rgb, np.zeros(len(rgb), bool)) == every
    with pytest.raises(ValueError, match="metered: expected one bool per pixel"):
        exposure_stops(rgb, np.ones(7, bool))


def test_light_instances_of_the_default_rooms(room_specs):
    """The world (0: the sky through an open window), every object with glass and every lamp is left out of the
    metering, nothing else; the default rooms have glazed windows and lamps among them."""
    categories = set()
    for spec in room_specs["default"]:
        lights = light_instances(spec)
        assert 0 in lights
        for o in spec.objects:
            mats = [spec.materials.get(p.material or o.material) for p in o.parts]
            light = any(m is not None and (m.transmission > 0 or emits(m.emission_strength, m.emission_color))
                        for m in mats)
            assert (o.instance in lights) == light, (spec.scene_id, o.category)
            categories |= {o.category} if light else set()
    assert "window" in categories and categories & {"ceiling_lamp", "floor_lamp", "desk_lamp"}, categories


def test_meter_frames():
    assert meter_frames(12) == [0, 6, 11] and meter_frames(2) == [0, 1] and meter_frames(1) == [0]
