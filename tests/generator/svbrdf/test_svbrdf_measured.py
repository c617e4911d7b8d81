"""The measured-table reader against the raw PhysicallyBased JSON read here (json module), Fresnel references
computed here (dielectric ((n-1)/(n+1))^2, conductor ((n-1)^2 + k^2) / ((n+1)^2 + k^2)), and damaged copies."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from generator.svbrdf.measured import (
    ENTRIES,
    METALS,
    MeasuredTableError,
    f0_from_ior,
    load_table,
    physically_based_path,
)


def _raw() -> list[dict]:
    return json.loads(physically_based_path().read_text(encoding="utf-8"))


def _linear(entry: dict) -> list[float]:
    return next(c["color"] for c in entry["color"] if c["colorSpace"] == "srgb-linear")


class TestTable:
    def test_every_entry_read_from_its_linear_colour(self):
        raw = {m["name"]: m for m in _raw()}
        table = load_table()
        assert set(table) == set(ENTRIES)
        for name, e in table.items():
            want = np.clip(_linear(raw[name]), 0.0, 1.0)
            np.testing.assert_array_equal(e.color, want, err_msg=name)
            assert e.metalness == raw[name]["metalness"]
            if e.metalness < 0.5:
                assert e.ior == raw[name]["ior"]
        # metals list an acescg triple too (Copper: srgb-linear 0.932, acescg 0.811 red): the linear one is read
        assert table["Copper"].color == (0.932, 0.623, 0.522)

    def test_dielectric_f0_from_ior(self):
        t = load_table()
        # Porcelain n = 1.5: (0.5 / 2.5)^2 = 0.04; Plastic (PC) n = 1.5848: (0.5848 / 2.5848)^2 = 0.05119
        assert t["Porcelain"].f0 == pytest.approx((0.04,) * 3, abs=1e-15)
        assert t["Plastic (PC)"].f0[0] == pytest.approx((0.5848 / 2.5848) ** 2, rel=1e-12)
        assert f0_from_ior(1.0) == 0.0

    def test_metal_f0_is_the_colour_and_agrees_with_complex_ior(self):
        # The file's metal colour is the normal-incidence reflectance: the conductor Fresnel of its complexIor
        # (n, k per channel) agrees within 0.07 for every metal we use (its largest gap, Silver's blue: 0.067).
        raw = {m["name"]: m for m in _raw()}
        t = load_table()
        for name in METALS:
            assert t[name].metalness == 1.0 and t[name].ior is None
            assert t[name].f0 == t[name].color
            ci = next(c for c in raw[name]["complexIor"] if c["colorSpace"] == "srgb-linear")
            n, k = np.asarray(ci["n"]), np.asarray(ci["k"])
            fresnel = ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2)
            np.testing.assert_allclose(t[name].color, np.minimum(fresnel, 1.0), atol=0.07, err_msg=name)

    def test_gold_clipped(self):
        # the file's Gold red is 1.059 (> 1): clipped to 1
        assert max(_linear({m["name"]: m for m in _raw()}["Gold"])) > 1.0
        assert load_table()["Gold"].color[0] == 1.0


class TestDamaged:
    """Each damage gives MeasuredTableError naming the file, the entry and the field."""

    def _write(self, tmp_path, data, text=None):
        p = tmp_path / "PhysicallyBasedMaterial.json"
        p.write_text(text if text is not None else json.dumps(data), encoding="utf-8")
        return p

    def _entry(self, data, name):
        return next(m for m in data if m["name"] == name)

    def test_missing_ior(self, tmp_path):
        data = _raw()
        del self._entry(data, "Porcelain")["ior"]
        p = self._write(tmp_path, data)
        with pytest.raises(MeasuredTableError, match=re.escape(f"{p}: entry 'Porcelain': field 'ior' is missing")):
            load_table(p)

    def test_missing_entry(self, tmp_path):
        data = [m for m in _raw() if m["name"] != "Tire"]
        p = self._write(tmp_path, data)
        with pytest.raises(MeasuredTableError, match=re.escape(f"{p}: entry 'Tire' not found")):
            load_table(p)

    @pytest.mark.parametrize(
        "field, value, message",
        [
            ("color", [{"colorSpace": "srgb-linear", "color": [0.5, 0.5]}], "field 'color' (srgb-linear) = [0.5, 0.5]"),
            ("color", [{"colorSpace": "acescg", "color": [0.5, 0.5, 0.5]}], "field 'color' has no 'srgb-linear'"),
            ("color", [{"colorSpace": "srgb-linear", "color": [0.5, "x", 0.5]}], "field 'color' = 'x'"),
            ("color", [{"colorSpace": "srgb-linear", "color": [0.5, 3.0, 0.5]}], "field 'color' = 3.0"),
            ("metalness", "no", "field 'metalness' = 'no'"),
            ("roughness", float("nan"), "field 'roughness' = nan"),
            ("ior", -1.0, "field 'ior' = -1.0"),
        ],
    )
    def test_malformed_field(self, tmp_path, field, value, message):
        data = _raw()
        self._entry(data, "Brick")[field] = value
        p = self._write(tmp_path, data)  # json writes nan as NaN, which json.loads reads back
        with pytest.raises(MeasuredTableError, match=re.escape(f"{p}: entry 'Brick': {message}")):
            load_table(p)

    def test_not_json_and_missing_file(self, tmp_path):
        p = self._write(tmp_path, None, text='[{"name": "Brick", ')
        with pytest.raises(MeasuredTableError, match=re.escape(f"{p}: not valid JSON")):
            load_table(p)
        with pytest.raises(MeasuredTableError, match="measured table not found"):
            load_table(tmp_path / "absent.json")

    def test_generation_fails_clearly_on_a_damaged_table(self, tmp_path):
        from generator.svbrdf import generate_maps, sample_material

        data = _raw()
        del self._entry(data, "Concrete")["metalness"]
        p = self._write(tmp_path, data)
        m = sample_material(np.random.default_rng(0), family="concrete")
        with pytest.raises(MeasuredTableError, match=re.escape("entry 'Concrete': field 'metalness' is missing")):
            generate_maps(m, 16, table=load_table(p))
