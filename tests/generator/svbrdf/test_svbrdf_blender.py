"""Blender realises library materials exactly: on one 32x32 flat swatch per family (mixed ones included), the
label passes the worker writes equal generate_maps(material, 32) bit for bit — the reference is the library's
numpy maps, the rendered side the Cycles AOVs of the image textures (Closest interpolation)."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dataformat import PASS_CHANNELS
from dataformat.exr import read_exr
from generator.definition import definition_from_dict
from generator.sampling import make_scene_spec
from generator.svbrdf import FAMILY_NAMES, generate_maps, sample_material

pytestmark = [
    pytest.mark.blender,
    pytest.mark.slow,
    pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed"),
]
REPO = Path(__file__).resolve().parents[3]
N = 32
DEFINITION = {
    "name": "svbrdf_blender",
    "seed": 3,
    "render": {"width": 64, "height": 48, "samples": 1, "denoise": False, "max_bounces": 0, "label_samples": 1},
    "flat": {"count": len(FAMILY_NAMES), "resolution": N},
}


def _frames(proc) -> list[dict]:
    assert proc.returncode == 0, proc.stderr[-3000:]
    return [json.loads(line[6:]) for line in proc.stdout.splitlines() if line.startswith("FRAME ")]


@pytest.fixture(scope="module")
def swatches(tmp_path_factory):
    """One swatch per family (index i has family i); every other one is a pairwise mix."""
    defn = definition_from_dict(DEFINITION)
    root = tmp_path_factory.mktemp("svbrdf_flats")
    specs, dirs = [], []
    for i, fam in enumerate(FAMILY_NAMES):
        spec = make_scene_spec(defn, "flat", i)
        assert spec.material.family == fam
        if i % 2:
            mixed = sample_material(np.random.default_rng(100 + i), family=fam, mix_fraction=1.0)
            spec = dataclasses.replace(spec, material=mixed)
        d = root / spec.scene_id
        d.mkdir()
        (d / "scene.json").write_text(spec.to_json())
        specs.append(spec)
        dirs.append(d)
    # all in one worker process, each swatch a fresh factory-settings scene (the build's flat batches)
    cmd = [sys.executable, "-m", "generator.pipeline.worker", *map(str, dirs)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    lines = _frames(proc)
    assert [line["scene"] for line in lines] == [d.name for d in dirs]
    assert all(line["frame"] == 0 and line["file"] == "frames/000000.exr" for line in lines)
    return specs, dirs


@pytest.mark.parametrize("i", range(len(FAMILY_NAMES)))
def test_label_passes_equal_library_maps(swatches, i):
    specs, dirs = swatches
    spec, d = specs[i], dirs[i]
    ch = read_exr(d / "frames" / "000000.exr")
    assert sorted(ch) == sorted(c for p in spec.passes for c in PASS_CHANNELS[p])
    ref = generate_maps(spec.material, N).as_dict()
    for name, want in ref.items():
        got = np.stack([ch[c] for c in PASS_CHANNELS[name]], axis=-1)
        assert got.dtype == np.float32 and got.shape == want.shape
        diff = got != want
        assert not diff.any(), (spec.material.family, name, int(diff.sum()), float(np.abs(got - want).max()))
    # the maps really vary: an all-constant swatch would pass the equality trivially
    assert max(float(ref[k].std()) for k in ("diffuse", "roughness", "specular")) > 0.005
