"""The material targets measured on a dataset folder written here by hand (known answers), and the contact
sheet read back with OpenImageIO against thumbnails computed here."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dataformat import PASS_CHANNELS, write_exr
from generator.pipeline.material_report import CELLS_PER_ROW, THUMB, measure, write_contact_sheet
from generator.svbrdf.preview import srgb8

N = 128


def _swatch(varying: bool, relief: bool) -> dict[str, np.ndarray]:
    n = np.tile(np.array([0.0, 0.0, 1.0], dtype=np.float32), (N, N, 1))
    if relief:  # a quarter of the texels tilted 20 deg: > 10 % tilted more than 5 deg
        t = math.radians(20.0)
        n[: N // 4] = [0.0, math.sin(t), math.cos(t)]
    d = np.full((N, N, 3), 0.4, dtype=np.float32)
    if varying:
        d[:, : N // 2] = 0.2  # std 0.1
    return {
        "normal": n,
        "diffuse": d,
        "roughness": np.full((N, N, 1), 0.5, np.float32),
        "specular": np.full((N, N, 3), 0.04, np.float32),
    }


def _record(scene_id: str, family: str, frame: int = 0) -> dict:
    return {
        "scene_id": scene_id,
        "family": family,
        "split": "test",
        "frame": frame,
        "file": f"scenes/{scene_id}/frames/{frame:06d}.exr",
        "sha256": "0" * 64,
        "passes": [],
        "implied": {},
        "seconds": {},
        "seed": 1,
    }


@pytest.fixture()
def folder(tmp_path):
    root = tmp_path / "data"
    recs = []
    cases = [
        ("flat_0000", "tiles", False, False, None),
        ("flat_0001", "wood", True, True, {"weight": 0.5}),
        ("flat_0002", "wood", True, False, None),
        ("flat_0003", "cork", False, True, None),
    ]
    for sid, fam, var, rel, mix in cases:
        maps = _swatch(var, rel)
        ch = {c: maps[p][..., i] for p in maps for i, c in enumerate(PASS_CHANNELS[p])}
        write_exr(root / f"scenes/{sid}/frames/000000.exr", ch)
        (root / f"scenes/{sid}/scene.json").write_text(json.dumps({"material": {"family": fam, "mix": mix}}))
        recs.append(_record(sid, "flat"))
    # a room: instance 1 constant diffuse, 2 varying, 3 too small (50 px) to count; 0 background
    H, W = 40, 30
    inst = np.zeros((H, W), np.float32)
    inst[:20] = 1
    inst[20:35] = 2
    inst[35:, :10] = 3
    diff = np.full((H, W, 3), 0.5, np.float32)
    diff[20:35, ::2] = 0.1
    ch = {"instance.Y": inst, **{c: diff[..., i] for i, c in enumerate(PASS_CHANNELS["diffuse"])}}
    write_exr(root / "scenes/room_0000/frames/000000.exr", ch)
    recs.append(_record("room_0000", "room"))
    (root / "manifest.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return root


def test_measure_known_answers(folder):
    r = measure(folder)
    assert r.swatches == 4 and r.mixed == 0.25
    assert r.varying == 0.5 and r.relief == 0.5
    assert r.family_shares == {"cork": 0.25, "tiles": 0.25, "wood": 0.5}
    assert (r.room_surfaces, r.room_textured) == (2, 0.5)
    text = "\n".join(r.lines())
    assert "3 present" in text and "largest share 50.0%" in text and "50.0% of 2 visible" in text


def test_contact_sheet_layout_and_pixels(folder):
    import OpenImageIO as oiio

    path = write_contact_sheet(folder)
    assert path == folder / "contact_sheet.png"
    img = oiio.ImageBuf(str(path)).get_pixels(oiio.UINT8)  # (H, W, 3)
    cell_w = 5 * THUMB + 4 * 2  # five thumbnails, 2-px gaps
    assert img.shape == (THUMB, CELLS_PER_ROW * cell_w + (CELLS_PER_ROW - 1) * 8, 3)  # 4 swatches: one row
    k = N // THUMB
    for c in range(4):
        maps = _swatch(c in (1, 2), c in (1, 3))
        x0 = c * (cell_w + 8)
        diffuse = maps["diffuse"].astype(np.float64).reshape(THUMB, k, THUMB, k, 3).mean(axis=(1, 3))
        np.testing.assert_array_equal(img[:, x0 + THUMB + 2 : x0 + 2 * THUMB + 2], srgb8(diffuse))
        normal = img[:, x0 : x0 + THUMB].astype(np.float64) / 127.5 - 1.0
        assert np.abs(normal[THUMB // 2, THUMB // 2] - [0, 0, 1]).max() < 0.01  # untilted half: (0, 0, 1)
    rooms_only = Path(folder).parent / "rooms_only"
    rooms_only.mkdir()
    (rooms_only / "manifest.jsonl").write_text(json.dumps(_record("room_0000", "room")) + "\n")
    assert write_contact_sheet(rooms_only) is None and not (rooms_only / "contact_sheet.png").exists()
