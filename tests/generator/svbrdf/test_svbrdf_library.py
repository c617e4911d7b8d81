"""Library materials: sampling (family balance, mix fraction), pairwise mixing against the two partners' maps
blended here, JSON parsing errors, and the preview renderer's eq. 14 against a scalar evaluation written here."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from generator.svbrdf import (
    FAMILY_NAMES,
    ROUGHNESS_MIN,
    LibraryMaterial,
    MaterialError,
    generate_maps,
    normal_from_height,
    sample_material,
)
from generator.svbrdf.preview import contact_row, render_flash, srgb8


class TestSampling:
    def test_families_uniform_and_mix_fraction(self):
        rng = np.random.default_rng(0)
        ms = [sample_material(rng, mix_fraction=0.3) for _ in range(700)]
        counts = {f: sum(m.family == f for m in ms) for f in FAMILY_NAMES}
        # 700 / 14 = 50 per family; binomial sd sqrt(700 p (1-p)) = 6.8: 5 sd bounds
        assert all(16 <= c <= 84 for c in counts.values()), counts
        mixed = [m for m in ms if m.mix is not None]
        # binomial(700, 0.3): mean 210, sd 12.1
        assert 150 <= len(mixed) <= 270
        assert all(m.mix.other.family != m.family and m.mix.other.mix is None for m in mixed)
        assert all(0.2 <= m.mix.weight <= 0.8 for m in mixed)
        assert not any(sample_material(rng, mix_fraction=0.0).mix for _ in range(50))

    def test_unknown_family(self):
        with pytest.raises(MaterialError, match="family = 'glass'"):
            sample_material(np.random.default_rng(0), family="glass")

    def test_resolution_too_small(self):
        with pytest.raises(MaterialError, match="n = 4"):
            generate_maps(sample_material(np.random.default_rng(0), family="cork"), 4)


class TestMix:
    @pytest.mark.parametrize("seed", range(6))
    def test_layers_blend_linearly(self, seed):
        rng = np.random.default_rng(seed)
        m = None
        while m is None or m.mix is None:
            m = sample_material(rng, mix_fraction=1.0)
        w = m.mix.weight
        a = generate_maps(dataclasses.replace(m, mix=None), 64)
        b = generate_maps(m.mix.other, 64)
        mixed = generate_maps(m, 64)
        np.testing.assert_allclose(mixed.height, (1 - w) * a.height + w * b.height, atol=1e-6)
        np.testing.assert_allclose(mixed.metallic, (1 - w) * a.metallic + w * b.metallic, atol=1e-6)
        # the partners' maps were clamped before this blend; compare where neither sat at a clamp
        free = (a.roughness > ROUGHNESS_MIN) & (a.roughness < 1) & (b.roughness > ROUGHNESS_MIN) & (b.roughness < 1)
        np.testing.assert_allclose(mixed.roughness[free], ((1 - w) * a.roughness + w * b.roughness)[free], atol=1e-6)
        inside = np.all((a.base_color > 0) & (a.base_color < 1) & (b.base_color > 0) & (b.base_color < 1), axis=-1)
        np.testing.assert_allclose(
            mixed.base_color[inside], ((1 - w) * a.base_color + w * b.base_color)[inside], atol=1e-6
        )
        # the normal follows the blended height, not a blend of normals
        np.testing.assert_allclose(mixed.normal, normal_from_height(mixed.height.astype(np.float64)), atol=2e-6)


class TestFromDict:
    def _d(self):
        return sample_material(np.random.default_rng(3), family="terrazzo").to_dict()

    def test_round_trip(self):
        d = self._d()
        assert LibraryMaterial.from_dict(json.loads(json.dumps(d))).to_dict() == d

    @pytest.mark.parametrize(
        "damage, message",
        [
            (lambda d: d.update(family="glass"), "material.family = 'glass': expected one of"),
            (lambda d: d.pop("source"), "material: missing keys ['source']"),
            (lambda d: d["params"].update(extra=1), "material.params: missing keys [], unknown keys ['extra']"),
            (lambda d: d["params"].update(cells="many"), "material.params.cells = 'many': expected int"),
            (lambda d: d["params"].update(radius=True), "material.params.radius = True: expected float"),
            (lambda d: d["params"].update(chips=[1, 2]), "material.params.chips[0] = 1: expected str"),
            (lambda d: d.update(source=["Marble"]), "material.source = ['Marble']: expected"),
            (lambda d: d.update(mix={"other": dict(d), "weight": 2.0}), "material.mix.weight = 2.0"),
        ],
    )
    def test_errors_name_the_field(self, damage, message):
        d = self._d()
        damage(d)
        with pytest.raises(MaterialError, match=re.escape(message)):
            LibraryMaterial.from_dict(d)

    def test_nested_mix_rejected(self):
        rng = np.random.default_rng(1)
        inner = sample_material(rng, family="cork", mix_fraction=1.0).to_dict()
        outer = sample_material(rng, family="brick").to_dict()
        outer["mix"] = {"other": inner, "weight": 0.5}
        with pytest.raises(MaterialError, match=re.escape("material.mix.other.mix")):
            LibraryMaterial.from_dict(outer)


def _brdf_scalar(n, l, v, D, S, R):
    """Eq. 14 at one point, in plain floats (DESIGN.md's formula, no vectorisation)."""
    unit = lambda x: [c / math.sqrt(sum(y * y for y in x)) for c in x]
    dot = lambda a, b: max(sum(x * y for x, y in zip(a, b)), 0.0)
    n, l, v = unit(n), unit(l), unit(v)
    h = unit([a + b for a, b in zip(l, v)])
    nh, vh, nl, nv = dot(n, h), dot(v, h), dot(n, l), dot(n, v)
    d_ggx = R**4 / (math.pi * (nh * nh * (R**4 - 1) + 1) ** 2)
    k = R * R / 2
    out = []
    for c in range(3):
        F = S[c] + (1 - S[c]) * 2 ** (-5.55473 * vh * vh - 6.98316 * vh)
        out.append(D[c] / math.pi + 0.25 * F * d_ggx / ((nl * (1 - k) + k) * (nv * (1 - k) + k)))
    return out, nl


class TestPreview:
    def test_render_matches_scalar_eq14(self):
        m = generate_maps(sample_material(np.random.default_rng(2), family="leather"), 16).as_dict()
        img = render_flash(m, distance=0.8, exposure=1.0)
        for i, j in [(0, 0), (3, 11), (15, 7), (8, 8)]:
            p = [(j + 0.5) / 16 - 0.5, (i + 0.5) / 16 - 0.5, 0.0]
            to = [-p[0], -p[1], 0.8]
            f, nl = _brdf_scalar(
                m["normal"][i, j].tolist(),
                to,
                to,
                m["diffuse"][i, j],
                m["specular"][i, j],
                float(m["roughness"][i, j, 0]),
            )
            r2 = sum(x * x for x in to)
            np.testing.assert_allclose(img[i, j], [x * nl / r2 for x in f], rtol=1e-5)

    def test_contact_row_layout(self):
        m = generate_maps(sample_material(np.random.default_rng(2), family="wood"), 16).as_dict()
        row = contact_row(m, render_flash(m), gap=2)
        assert row.shape == (16, 5 * 16 + 4 * 2, 3) and row.dtype == np.uint8
        np.testing.assert_array_equal(row[:, 18:34], srgb8(m["diffuse"]))
        assert np.all(row[:, 16:18] == 255)
        # sRGB transfer: linear 0.5 -> 1.055 * 0.5^(1/2.4) - 0.055 = 0.7354 -> 188
        assert srgb8(np.array([0.5]))[0] == 188 and srgb8(np.array([0.002]))[0] == round(0.002 * 12.92 * 255)


class TestStats:
    def test_analytic_variation_and_relief(self):
        from generator.svbrdf.stats import swatch_stats

        H = W = 8
        n = np.tile([0.0, 0.0, 1.0], (H, W, 1))
        t = math.radians(20.0)
        # a quarter of the texels tilted 20 deg about x, a quarter -20 deg: the mean normal stays +z, so exactly
        # half the texels are tilted by more than 5 deg from it
        n[:2] = [0.0, math.sin(t), math.cos(t)]
        n[2:4] = [0.0, -math.sin(t), math.cos(t)]
        rough = np.full((H, W, 1), 0.5)
        rough[:, ::2] = 0.54  # two values 0.04 apart in equal numbers: population std 0.02
        maps = {
            "normal": n,
            "diffuse": np.full((H, W, 3), 0.3),
            "roughness": rough,
            "specular": np.full((H, W, 3), 0.04),
        }
        s = swatch_stats(maps)
        assert s.tilted_fraction == 0.5 and s.relief
        assert s.max_std == pytest.approx(0.02) and s.varying
        n[:4] = [0.0, 0.0, 1.0]
        rough[:, ::2] = 0.53
        s = swatch_stats(maps)
        assert s.tilted_fraction == 0.0 and not s.relief and not s.varying
