"""generator.pipeline.cost: the per-frame CPU table and the projection, from a dataset.json made here."""

from __future__ import annotations

import json

import pytest

from generator.definition import definition_from_dict
from generator.pipeline.cost import cost_rows, main, project

INFO = {
    "name": "m",
    "definition": {"name": "m", "render": {"width": 40, "height": 30, "samples": 8, "label_samples": 1},
                   "flat": {"resolution": 16}},
    "cpu_seconds_per_frame": {
        "room": {"beauty": {"mean": 9.6, "min": 9.0, "max": 10.2, "frames": 2},
                 "labels": {"mean": 0.12, "min": 0.1, "max": 0.14, "frames": 2}},
        "flat": {"labels": {"mean": 0.0256, "min": 0.02, "max": 0.03, "frames": 3}},
    },
}


def test_rows_normalise_by_pixels_and_samples():
    rows = {(r["family"], r["pass"]): r for r in cost_rows(INFO)}
    assert rows[("room", "beauty")]["cpu_us_per_pixel_sample"] == pytest.approx(1e6 * 9.6 / (40 * 30 * 8))
    assert rows[("room", "labels")]["cpu_us_per_pixel_sample"] == pytest.approx(1e6 * 0.12 / (40 * 30))
    assert rows[("flat", "labels")]["width"] == 16 and rows[("flat", "labels")]["frames"] == 3


def test_projection_scales_pixels_samples_and_counts():
    d = definition_from_dict({"name": "big", "seed": 0, "render": {"width": 80, "height": 60, "samples": 16},
                              "rooms": {"count": 3, "frames": 4, "objects": [3, 4]},
                              "flat": {"count": 5, "resolution": 32}})
    p = project(cost_rows(INFO), d)
    # 4x the pixels, 2x the samples: beauty 9.6 * 8 = 76.8 s, labels 0.12 * 4 = 0.48 s per frame; swatch 4x pixels
    assert p["room"]["cpu_s_per_frame"] == pytest.approx(76.8 + 0.48)
    assert p["room"]["cpu_s"] == pytest.approx(12 * (76.8 + 0.48))
    assert p["flat"]["cpu_s"] == pytest.approx(5 * 0.0256 * 4)
    assert p["cpu_s"] == pytest.approx(p["room"]["cpu_s"] + p["flat"]["cpu_s"])


def test_cli_table(tmp_path, capsys):
    (tmp_path / "dataset.json").write_text(json.dumps(INFO))
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| m | room | beauty | 40×30 | 8 | 2 | 9.6 (9.0–10.2) | 1000.00 |" in out
    (tmp_path / "dataset.json").write_text(json.dumps({**INFO, "cpu_seconds_per_frame": {}}))
    assert main([str(tmp_path)]) == 1
