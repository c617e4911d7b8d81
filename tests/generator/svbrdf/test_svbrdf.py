"""Every material family: value ranges, unit normals, tiling, determinism from the seed, different maps from
different seeds, and that its base values come from the measured entries it names (changing one changes the maps,
changing any other does not). References: the Fresnel bounds of the measured IOR range, the Principled relations
D = base (1 - m), S = (1 - m) F0 + m base recomputed here in float32, and a seam check shown to fail on a crop."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from generator.svbrdf import (
    FAMILIES,
    FAMILY_NAMES,
    ROUGHNESS_MIN,
    LibraryMaterial,
    generate_maps,
    load_table,
    noise,
    normal_from_height,
    sample_material,
)
from generator.svbrdf.measured import ENTRIES, MeasuredEntry, f0_from_ior

SEEDS = range(4)
# Dielectric F0 bound: the IORs of the entries used span 1.34 (Coffee) .. 1.6 -> ((n-1)/(n+1))^2 in [0.021, 0.054];
# with margins: [f0(1.3), f0(1.8)] = [0.017, 0.082]. Metals: their measured F0 colours lie in [0.3, 1].
F0_DIELECTRIC = (f0_from_ior(1.3), f0_from_ior(1.8))


def _maps(family, seed, n=64, **kw):
    return generate_maps(sample_material(np.random.default_rng(seed), family=family, **kw), n)


SEAM_MARGIN = 1.25
"""The wrap pair is one more sample of the interior pairs' distribution, so it exceeds their maximum with
probability 1/n for a stationary field, and where the map's edge is a feature boundary (a board or tile edge with
random colours on both sides) it is one more random boundary: over 14 families x 12 seeds x 6 maps x 2 axes at
128^2 the largest wrap / max-interior ratio measured was 1.19 (wood: 3 board rows). A cropped, non-periodic field
gives ratios of 5 and more on smooth maps (test_seam_check_can_fail)."""


def seam_ok(x: np.ndarray) -> bool:
    """Wrap-around differences no larger than interior ones (within SEAM_MARGIN), along both axes.

    For axis a, d_j = mean |x[j+1] - x[j]| between neighbouring texel lines j, j+1 (other axes averaged); the wrap
    pair (n-1, 0) must not exceed SEAM_MARGIN x the largest interior pair."""
    for axis in (0, 1):
        d = np.abs(np.roll(x, -1, axis=axis) - x)  # pair j = (j, j+1 mod n)
        other = tuple(i for i in range(x.ndim) if i != axis)
        per_line = d.mean(axis=other)
        if per_line[-1] > SEAM_MARGIN * per_line[:-1].max():
            return False
    return True


@pytest.mark.parametrize("family", FAMILY_NAMES)
class TestFamily:
    @pytest.mark.parametrize("seed", SEEDS)
    def test_value_ranges_and_relations(self, family, seed):
        m = _maps(family, seed)
        f32 = np.float32
        for name in ("diffuse", "specular", "base_color"):
            a = getattr(m, name)
            assert a.dtype == f32 and a.shape == (64, 64, 3)
            assert a.min() >= 0.0 and a.max() <= 1.0, name
        assert m.roughness.min() >= np.float32(ROUGHNESS_MIN) > 0.0 and m.roughness.max() <= 1.0
        assert m.metallic.min() >= 0.0 and m.metallic.max() <= 1.0
        diel = m.metallic == 0.0
        assert np.all((m.f0_dielectric >= F0_DIELECTRIC[0]) & (m.f0_dielectric <= F0_DIELECTRIC[1]))
        assert np.all(m.specular[diel] >= F0_DIELECTRIC[0]) and np.all(m.specular[diel] <= F0_DIELECTRIC[1])
        metal = m.metallic == 1.0
        if metal.any():
            assert m.specular[metal].min() >= 0.25 and np.all(m.diffuse[metal] == 0.0)
        one_m = (f32(1) - m.metallic)[..., None]
        np.testing.assert_array_equal(m.diffuse, m.base_color * one_m)
        np.testing.assert_array_equal(
            m.specular, one_m * m.f0_dielectric[..., None] + m.metallic[..., None] * m.base_color
        )

    @pytest.mark.parametrize("seed", SEEDS)
    def test_unit_normals_from_the_height(self, family, seed):
        m = _maps(family, seed)
        np.testing.assert_allclose(np.linalg.norm(m.normal.astype(np.float64), axis=-1), 1.0, atol=1e-6)
        assert m.normal[..., 2].min() > 0.0
        np.testing.assert_allclose(m.normal, normal_from_height(m.height.astype(np.float64)), atol=2e-6)

    @pytest.mark.parametrize("seed", SEEDS)
    def test_tiles_without_seam(self, family, seed):
        m = _maps(family, seed, n=128)
        for name in ("height", "normal", "diffuse", "specular", "roughness", "metallic"):
            x = getattr(m, name).astype(np.float64)
            assert seam_ok(x), f"{family} seed {seed}: {name} has a seam"

    def test_deterministic_from_the_seed(self, family):
        a = sample_material(np.random.default_rng(11), family=family)
        b = sample_material(np.random.default_rng(11), family=family)
        assert json.dumps(a.to_dict(), sort_keys=True) == json.dumps(b.to_dict(), sort_keys=True)
        ma, mb = generate_maps(a, 64), generate_maps(b, 64)
        for f in dataclasses.fields(ma):
            np.testing.assert_array_equal(getattr(ma, f.name), getattr(mb, f.name))

    def test_different_seeds_differ(self, family):
        maps = [_maps(family, s) for s in range(3)]
        for i in range(3):
            for j in range(i + 1, 3):
                diff = max(
                    float(np.abs(maps[i].diffuse - maps[j].diffuse).mean()),
                    float(np.abs(maps[i].roughness - maps[j].roughness).mean()),
                    float(np.abs(maps[i].normal - maps[j].normal).mean()),
                )
                assert diff > 1e-3, (family, i, j)

    def test_base_values_come_from_the_named_entries(self, family):
        # Perturb one measured entry at a time (colour x 0.9, IOR 1.5 -> 1.45 or kept for metals): the maps
        # change if and only if the entry is one of the material's sources.
        material = sample_material(np.random.default_rng(5), family=family)
        table = load_table()
        ref = generate_maps(material, 256, table=table)
        rng = np.random.default_rng(0)
        others = [e for e in ENTRIES if e not in material.source]
        for name in list(material.source) + [others[i] for i in rng.choice(len(others), size=3, replace=False)]:
            e = table[name]
            bent = MeasuredEntry(
                name=e.name,
                color=tuple(0.9 * c for c in e.color),
                metalness=e.metalness,
                ior=None if e.ior is None else e.ior - 0.05,
                roughness=e.roughness,
            )
            changed = generate_maps(material, 256, table={**table, name: bent})
            moved = any(
                not np.array_equal(getattr(ref, k), getattr(changed, k)) for k in ("diffuse", "specular", "base_color")
            )
            assert moved == (name in material.source), (family, name, material.source)

    def test_json_round_trip(self, family):
        for seed in SEEDS:
            m = sample_material(np.random.default_rng(seed), family=family, mix_fraction=0.5)
            back = LibraryMaterial.from_dict(json.loads(json.dumps(m.to_dict())))
            assert back == m
            assert all(s in ENTRIES for s in m.source)


def test_seam_check_can_fail():
    # A crop of a periodic field (the first 0.7 of it) is not periodic: the check catches its seam, while the
    # whole field passes.
    x = noise.spectral_noise(np.random.default_rng(0), 128, f_min=1, f_max=6, slope=1.5)
    assert seam_ok(x)
    assert not seam_ok(x[:90, :90])
    maps = _maps("plaster", 0, n=128)
    assert seam_ok(maps.diffuse) and not seam_ok(maps.diffuse[:90, :90])


def test_every_family_registered_with_its_module_name():
    assert len(FAMILY_NAMES) >= 12
    for name, mod in FAMILIES.items():
        assert mod.NAME == name
        assert dataclasses.is_dataclass(mod.Params) and mod.Params.__dataclass_params__.frozen
        assert [f.name for f in dataclasses.fields(mod.Params)][0] == "seed"
