"""Material passes and procedural textures against naive per-point references written here (math module,
scalar loops) and the documented sampling ranges (room materials; flat swatches use generator.svbrdf)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from generator.spec import MaterialSpec, TextureSpec
from generator.svbrdf.materials import (
    evaluate_material,
    sample_material,
    texture_value,
)

REPO = Path(__file__).resolve().parents[3]
WHITE, BLACK = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)


def _mat(**kw) -> MaterialSpec:
    base = {
        "base_color": (0.5, 0.4, 0.3),
        "metallic": 0.0,
        "roughness": 0.5,
        "ior": 1.5,
        "specular_ior_level": 0.5,
        "specular_tint": WHITE,
        "transmission": 0.0,
        "emission_color": BLACK,
        "emission_strength": 0.0,
        "texture": None,
    }
    return MaterialSpec.of(kw.pop("kind", "dielectric"), **{**base, **kw})


def _random_texture(rng, ttype=None) -> TextureSpec:
    """A closed-form texture of every kind the spec allows, with random parameters (hand-built scenes use them)."""
    ttype = ttype or ("checker", "bands", "sines")[int(rng.integers(3))]
    common = {
        "target": ("base_color", "roughness", "both")[int(rng.integers(3))],
        "color_b": tuple(rng.uniform(0, 1, size=3)),
        "roughness_b": float(rng.uniform(0.02, 1.0)),
    }
    if ttype == "checker":
        return TextureSpec.of(
            "checker",
            scale=float(rng.uniform(2, 8)),
            wavevectors=(),
            amplitudes=(),
            phases=tuple(rng.uniform(0.1, 0.9, size=3)),
            **common,
        )
    k = lambda: tuple(2 * math.pi * rng.uniform(2, 15) * rng.normal(size=3) / 1.7)
    if ttype == "bands":
        return TextureSpec.of(
            "bands",
            scale=0.0,
            wavevectors=(k(), k()),
            amplitudes=(0.5, float(rng.uniform(0.5, 3))),
            phases=tuple(rng.uniform(0, 2 * math.pi, size=2)),
            **common,
        )
    K = int(rng.integers(2, 5))
    return TextureSpec.of(
        "sines",
        scale=0.0,
        wavevectors=tuple(k() for _ in range(K)),
        amplitudes=tuple(rng.uniform(0.1, 0.3, size=K)),
        phases=tuple(rng.uniform(0, 6.28, size=K)),
        **common,
    )


# ---------------------------------------------------------------------------------------------- naive references
def _v_naive(tex: TextureSpec, p) -> float:
    x, y, z = p
    if tex.type == "checker":
        s, (a, b, c) = tex.scale, tex.phases
        return float((math.floor(s * x + a) + math.floor(s * y + b) + math.floor(s * z + c)) % 2)
    dot = lambda k: k[0] * x + k[1] * y + k[2] * z
    if tex.type == "bands":
        (k0, k1), (a0, a1), (f0, f1) = tex.wavevectors, tex.amplitudes, tex.phases
        v = 0.5 + a0 * math.sin(dot(k0) + a1 * math.sin(dot(k1) + f1) + f0)
    else:
        v = 0.5 + sum(a * math.sin(dot(k) + f) for k, a, f in zip(tex.wavevectors, tex.amplitudes, tex.phases))
    return min(max(v, 0.0), 1.0)


def _passes_naive(m: MaterialSpec, p):
    base, rough = list(m.base_color), m.roughness
    if m.texture is not None:
        v = _v_naive(m.texture, p)
        if m.texture.target in ("base_color", "both"):
            base = [(1 - v) * a + v * b for a, b in zip(base, m.texture.color_b)]
        if m.texture.target in ("roughness", "both"):
            rough = (1 - v) * rough + v * m.texture.roughness_b
    diffuse = [c * (1 - m.metallic) * (1 - m.transmission) for c in base]
    f0 = min(((m.ior - 1) / (m.ior + 1)) ** 2 * 2 * m.specular_ior_level, 1.0)
    spec = [(1 - m.metallic) * f0 * t + m.metallic * min(c, 1.0) for c, t in zip(base, m.specular_tint)]
    return diffuse, spec, rough


class TestEvaluateMaterial:
    def test_analytic_f0(self):
        p = np.zeros((1, 3))
        # ((1.5-1)/(1.5+1))^2 = 0.04 at IOR Level 0.5; Level 1 doubles it; Level 0 removes it
        np.testing.assert_allclose(evaluate_material(_mat(), p)["specular"], [[0.04] * 3], rtol=1e-12)
        np.testing.assert_allclose(
            evaluate_material(_mat(specular_ior_level=1.0), p)["specular"], [[0.08] * 3], rtol=1e-12
        )
        np.testing.assert_allclose(evaluate_material(_mat(specular_ior_level=0.0), p)["specular"], [[0.0] * 3])
        # water 1.33: ((0.33)/(2.33))^2 = 0.0200593...
        np.testing.assert_allclose(evaluate_material(_mat(ior=1.33), p)["specular"][0, 0], (0.33 / 2.33) ** 2)
        gold = (1.0, 0.773, 0.307)  # PhysicallyBased's linear gold, red clipped to 1
        out = evaluate_material(_mat(kind="metal", metallic=1.0, base_color=gold), p)
        np.testing.assert_allclose(out["specular"], [gold])
        np.testing.assert_allclose(out["diffuse"], [[0.0, 0.0, 0.0]])
        glass = _mat(kind="glass", transmission=1.0, ior=1.5)
        out = evaluate_material(glass, p)
        np.testing.assert_allclose(out["diffuse"], [[0.0] * 3])
        np.testing.assert_allclose(out["ior"], [[1.5]])

    def test_f0_clamp_at_extreme(self):
        # ior 3, Level 1: 0.25 * 2 = 0.5 (no clamp); tint scales it; the min(., 1) acts only beyond the ranges
        out = evaluate_material(_mat(ior=3.0, specular_ior_level=1.0, specular_tint=(1.0, 0.5, 0.0)), np.zeros((1, 3)))
        np.testing.assert_allclose(out["specular"], [[0.5, 0.25, 0.0]])

    @pytest.mark.parametrize("seed", range(12))
    def test_textured_matches_naive(self, seed):
        rng = np.random.default_rng(seed)
        metal = seed % 2 == 1
        m = _mat(
            kind="metal" if metal else "dielectric",
            metallic=1.0 if metal else 0.0,
            base_color=tuple(rng.uniform(0.1, 0.9, size=3)),
            specular_ior_level=float(rng.uniform(0.25, 1.0)),
            texture=_random_texture(rng),
        )
        p = rng.uniform(-2, 2, size=(64, 3))
        out = evaluate_material(m, p)
        for i in range(len(p)):
            d, s, r = _passes_naive(m, p[i])
            np.testing.assert_allclose(out["diffuse"][i], d, atol=1e-12)
            np.testing.assert_allclose(out["specular"][i], s, atol=1e-12)
            np.testing.assert_allclose(out["roughness"][i, 0], r, atol=1e-12)
        assert {k: v.shape for k, v in out.items()} == {
            "diffuse": (64, 3),
            "specular": (64, 3),
            "roughness": (64, 1),
            "ior": (64, 1),
        }

    @pytest.mark.parametrize("ttype", ["checker", "bands", "sines"])
    def test_texture_types_vary(self, ttype):
        rng = np.random.default_rng(1)
        tex = _random_texture(rng, ttype)
        v = texture_value(tex, rng.uniform(-1, 1, size=(2000, 3)))
        assert v.min() >= 0.0 and v.max() <= 1.0 and v.std() > 0.05
        if ttype == "checker":
            assert set(np.unique(v)) == {0.0, 1.0}

    def test_sines_clamp(self):
        tex = TextureSpec.of(
            "sines",
            target="roughness",
            color_b=BLACK,
            roughness_b=1.0,
            scale=0.0,
            wavevectors=((10.0, 0.0, 0.0),),
            amplitudes=(2.0,),
            phases=(0.0,),
        )
        v = texture_value(tex, np.array([[math.pi / 20, 0, 0], [-math.pi / 20, 0, 0], [0, 0, 0]]))
        np.testing.assert_allclose(v, [1.0, 0.0, 0.5])


class TestSamplingRanges:
    N = 400

    def _many(self, kind):
        rng = np.random.default_rng(7)
        return [sample_material(rng, kind) for _ in range(self.N)]

    def test_glass_and_emissive(self):
        for m in self._many("glass"):
            assert m.transmission == 1.0 and 1.45 <= m.ior <= 1.6 and m.specular_ior_level == 0.5 and m.texture is None
        for m in self._many("emissive"):
            assert 3.0 <= m.emission_strength <= 12.0 and 0.85 <= max(m.emission_color) <= 1.0

    def test_unknown_kind(self):
        with pytest.raises(ValueError, match="material kind = 'dielectric': expected 'glass' or 'emissive'"):
            sample_material(np.random.default_rng(0), "dielectric")
