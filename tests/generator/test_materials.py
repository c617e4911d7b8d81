"""Material passes and procedural textures against naive per-point references written here (math module,
scalar loops), the documented sampling ranges, and swatch normals against finite differences of h(x, y)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from generator.definition import load_definition, scene_ids
from generator.materials import (
    METAL_F0,
    evaluate_material,
    evaluate_normal,
    sample_material,
    sample_normal,
    sample_texture,
    swatch_points,
    texture_value,
)
from generator.sampling import make_scene_spec
from generator.spec import MaterialSpec, NormalSpec, TextureSpec

REPO = Path(__file__).resolve().parents[2]
WHITE, BLACK = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)


def _mat(**kw) -> MaterialSpec:
    base = {
        "kind": "dielectric",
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
    return MaterialSpec(**{**base, **kw})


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
        metal = _mat(kind="metal", metallic=1.0, base_color=METAL_F0["gold"])
        out = evaluate_material(metal, p)
        np.testing.assert_allclose(out["specular"], [METAL_F0["gold"]])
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
        kind = ("dielectric", "metal")[seed % 2]
        m = sample_material(rng, kind, textured=True)
        assert m.texture is not None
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
        tex = None
        while tex is None or tex.type != ttype:
            tex = sample_texture(rng, (0.5, 0.5, 0.5), 0.5, "both")
        v = texture_value(tex, rng.uniform(-1, 1, size=(2000, 3)))
        assert v.min() >= 0.0 and v.max() <= 1.0 and v.std() > 0.05
        if ttype == "checker":
            assert set(np.unique(v)) == {0.0, 1.0}

    def test_sines_clamp(self):
        tex = TextureSpec(
            type="sines",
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

    def test_dielectric(self):
        ms = self._many("dielectric")
        f0 = np.array([evaluate_material(m, np.zeros((1, 3)))["specular"][0, 0] for m in ms])
        r = np.array([m.roughness for m in ms])
        assert f0.min() >= 0.02 - 1e-9 and f0.max() <= 0.08 + 1e-9 and f0.min() < 0.025 and f0.max() > 0.075
        assert r.min() >= 0.02 and r.max() <= 1.0 and r.min() < 0.05 and r.max() > 0.95
        assert all(0.0 <= c <= 0.85 + 1e-9 for m in ms for c in m.base_color)
        assert 0.25 < np.mean([m.texture is not None for m in ms]) < 0.55
        assert {m.texture.type for m in ms if m.texture} == {"checker", "bands", "sines"}

    def test_metal(self):
        ms = self._many("metal")
        f0 = np.array([m.base_color for m in ms])
        assert f0.min() >= 0.3 and f0.max() <= 1.0 and all(m.metallic == 1.0 for m in ms)
        assert all(m.texture is None or m.texture.target == "roughness" for m in ms)
        assert max(m.roughness for m in ms) <= 0.6 and min(m.roughness for m in ms) < 0.05

    def test_glass_and_emissive(self):
        for m in self._many("glass"):
            assert m.transmission == 1.0 and 1.45 <= m.ior <= 1.6 and m.specular_ior_level == 0.5 and m.texture is None
        for m in self._many("emissive"):
            assert 3.0 <= m.emission_strength <= 12.0 and 0.85 <= max(m.emission_color) <= 1.0

    def test_unknown_kind(self):
        with pytest.raises(ValueError, match="material kind = 'wood'"):
            sample_material(np.random.default_rng(0), "wood")


class TestChecker:
    def test_room_faces_avoid_cell_boundaries(self):
        """On every box face of a checker-textured part, the texture is constant across the face plane
        (shifting a face point 1e-6 m along the normal does not change v): numpy and Blender pick the same cell."""
        defn = load_definition(REPO / "manifests" / "default.toml")
        rng = np.random.default_rng(0)
        n_checked = 0
        for f, i, _ in scene_ids(defn):
            if f != "room":
                continue
            spec = make_scene_spec(defn, f, i)
            for obj in spec.objects:
                tex = spec.materials[obj.material].texture
                if tex is None or tex.type != "checker":
                    continue
                for part in obj.parts:
                    if part.shape != "box":
                        continue
                    half = np.array(part.dims) / 2
                    for axis in range(3):
                        for sign in (-1, 1):
                            p = rng.uniform(-half, half, size=(50, 3))
                            p[:, axis] = sign * half[axis]
                            off = np.zeros(3)
                            off[axis] = 1e-6
                            assert np.array_equal(texture_value(tex, p + off), texture_value(tex, p - off))
                            n_checked += 1
        assert n_checked > 0

    def test_swatch_pixel_centres_avoid_cell_boundaries(self):
        """A float32 evaluation at the pixel centres (Blender) gives the same checker cells as float64."""
        defn = load_definition(REPO / "manifests" / "default.toml")
        n = 0
        for i in range(defn.flat.count):
            spec = make_scene_spec(defn, "flat", i)
            tex = spec.material.texture
            if tex is None or tex.type != "checker":
                continue
            p = swatch_points(spec.resolution, spec.size_m)
            v64 = texture_value(tex, p)
            p32 = p.astype(np.float32)
            cells32 = np.floor(np.float32(tex.scale) * p32 + np.asarray(tex.phases, dtype=np.float32))
            v32 = np.mod(cells32.sum(axis=1), 2.0)
            assert np.array_equal(v64, v32), spec.scene_id
            n += 1
        assert n > 0


class TestSwatch:
    def test_pixel_centres(self):
        p = swatch_points(4, 2.0).reshape(4, 4, 3)
        # pixel (col=1, row=2): x = 1.5/4*2 - 1 = -0.25, y = 2.5/4*2 - 1 = 0.25
        np.testing.assert_allclose(p[2, 1], [-0.25, 0.25, 0.0])
        assert np.all(np.diff(p[:, :, 0], axis=1) > 0) and np.all(np.diff(p[:, :, 1], axis=0) > 0)

    @staticmethod
    def _h(normal: NormalSpec, x, y):
        """Height field written from the docstring (scalar)."""
        if normal.type == "bumps":
            return sum(
                a * math.sin(kx * x + ky * y + f)
                for a, (kx, ky), f in zip(normal.amplitudes, normal.wavevectors, normal.phases)
            )
        if normal.type == "tiles":
            P, b, H = normal.tile_size, normal.bevel_width, normal.bevel_height
            u, w = (x / P + normal.offset[0]) % 1.0, (y / P + normal.offset[1]) % 1.0
            dx, dy = P * min(u, 1 - u), P * min(w, 1 - w)
            return H * min(1.0, dx / b, dy / b)
        return 0.0

    @pytest.mark.parametrize("seed", range(10))
    def test_normal_is_gradient_of_height(self, seed):
        rng = np.random.default_rng(seed)
        size = 0.5
        normal = sample_normal(rng, size)
        p = swatch_points(24, size)
        n = evaluate_normal(normal, p)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
        assert np.all(n[:, 2] > 0)
        e = 1e-6
        checked = 0
        for (x, y, _), ni in zip(p, n):
            hx = (self._h(normal, x + e, y) - self._h(normal, x - e, y)) / (2 * e)
            hy = (self._h(normal, x, y + e) - self._h(normal, x, y - e)) / (2 * e)
            # skip points within 2e as close to a tile ridge (h not differentiable there)
            hx2 = (self._h(normal, x + 2 * e, y) - self._h(normal, x, y)) / (2 * e)
            if abs(hx2 - hx) > 1e-3:
                continue
            want = np.array([-hx, -hy, 1.0]) / math.sqrt(hx * hx + hy * hy + 1)
            np.testing.assert_allclose(ni, want, atol=1e-5)
            checked += 1
        assert checked > 0.9 * len(p)

    def test_flat_and_types(self):
        flat = NormalSpec(
            type="flat",
            amplitudes=(),
            wavevectors=(),
            phases=(),
            tile_size=0.0,
            bevel_width=0.0,
            bevel_height=0.0,
            offset=(0.0, 0.0),
        )
        np.testing.assert_array_equal(evaluate_normal(flat, np.zeros((3, 3))), [[0, 0, 1]] * 3)
        with pytest.raises(ValueError, match="normal.type = 'wavy'"):
            evaluate_normal(dataclasses.replace(flat, type="wavy"), np.zeros((1, 3)))
        rng = np.random.default_rng(3)
        types = {sample_normal(rng, 0.5).type for _ in range(60)}
        assert types == {"flat", "bumps", "tiles"}
