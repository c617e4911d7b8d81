"""The render entry point (generator.pipeline.worker.render_scene) and its process
``python -m generator.pipeline.worker``:
forced passes render what was asked, hold the values the plan said they would imply, and leave the planned
passes exactly as a planned render has them; bad requests fail before anything renders.

References: DESIGN.md's channel table (typed in here), the spec's ``implied`` values, and a second worker
process rendering the planned passes only (label passes are identical across processes, DESIGN.md).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dataformat import read_exr
from generator.definition import load_definition
from generator.pipeline.worker import render_scene
from generator.sampling import make_scene_spec

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
CHANNELS = {  # DESIGN.md's pass table, written out here
    "rgb": ("R", "G", "B"),
    "depth": ("depth.Z",),
    "normal": ("normal.X", "normal.Y", "normal.Z"),
    "diffuse": ("diffuse.R", "diffuse.G", "diffuse.B"),
    "specular": ("specular.R", "specular.G", "specular.B"),
    "roughness": ("roughness.Y",),
    "ior": ("ior.Y",),
    "emitter": ("emitter.Y",),
    "instance": ("instance.Y",),
}


def _worker(scene_dir: Path, *args: str) -> tuple[subprocess.CompletedProcess, list[dict]]:
    proc = subprocess.run(
        [sys.executable, "-m", "generator.pipeline.worker", str(scene_dir), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    frames = [json.loads(line[len("FRAME ") :]) for line in proc.stdout.splitlines() if line.startswith("FRAME ")]
    return proc, frames


def _scene(tmp_path: Path, name: str, spec) -> Path:
    d = tmp_path / name
    d.mkdir()
    (d / "scene.json").write_text(spec.to_json())
    return d


def test_unknown_pass_fails_before_rendering(tmp_path):
    spec = make_scene_spec(TINY, "room", 1)
    with pytest.raises(ValueError, match=r"room_0001: --force-passes \['albedo'\]: expected names of"):
        render_scene(spec, tmp_path / "s", force_passes=["depth", "albedo"])
    with pytest.raises(ValueError, match=r"--device 'tpu'"):
        render_scene(spec, tmp_path / "s", device="tpu")
    assert not (tmp_path / "s").exists()  # nothing written


def test_flat_cannot_be_forced_to_render_beauty(tmp_path):
    spec = make_scene_spec(TINY, "flat", 0)
    with pytest.raises(ValueError, match=r"flat_0000: --force-passes \['rgb'\]: a flat swatch has no beauty"):
        render_scene(spec, tmp_path / "s", force_passes=["rgb"])
    assert not (tmp_path / "s" / "frames").exists()
    # the process reports it the worker's way: exit 1, the message on stderr, no FRAME line
    proc, frames = _worker(_scene(tmp_path, "p", spec), "--force-passes", "depth")
    assert proc.returncode == 1 and frames == [] and "no beauty and no geometry" in proc.stderr


def test_cli_rejects_unknown_pass_names(tmp_path):
    spec = make_scene_spec(TINY, "room", 1)
    proc, frames = _worker(_scene(tmp_path, "s", spec), "--force-passes", "albedo")
    assert proc.returncode == 2 and frames == [] and "invalid choice: 'albedo'" in proc.stderr


@pytest.mark.blender
@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed")
def test_forced_passes_render_what_was_asked(tmp_path):
    spec = make_scene_spec(TINY, "room", 1)  # no glass, no emitter (index % 4 == 1): no ior, no emitter planned
    assert "ior" not in spec.passes and "emitter" not in spec.passes
    assert spec.implied == {"ior": None, "emitter": 0.0}  # library surfaces: the IOR varies per texel
    planned_dir, forced_dir = _scene(tmp_path, "planned", spec), _scene(tmp_path, "forced", spec)
    proc, planned = _worker(planned_dir, "--frames", "0")
    assert proc.returncode == 0, proc.stderr
    proc, forced = _worker(forced_dir, "--frames", "0", "--force-passes", "emitter", "ior")
    assert proc.returncode == 0, proc.stderr

    want = [*spec.passes[:6], "ior", "emitter", "instance"]  # channel order of DESIGN.md's table
    assert [p for p in CHANNELS if p in want] == want
    assert [r["passes"] for r in forced] == [want] and [r["passes"] for r in planned] == [list(spec.passes)]
    a = read_exr(planned_dir / "frames" / "000000.exr")
    b = read_exr(forced_dir / "frames" / "000000.exr")
    assert sorted(b) == sorted(c for p in want for c in CHANNELS[p])
    assert sorted(a) == sorted(c for p in spec.passes for c in CHANNELS[p])
    # the forced passes hold what the plan implies: no emitter anywhere; the library materials' IOR, no single
    # value, but on dielectric texels (diffuse > 0: metallic 0, specular = F0) the IOR of that F0,
    # (1 + sqrt F0) / (1 - sqrt F0), within float32 error, and a measured-dielectric IOR everywhere
    hit = b["instance.Y"] > 0
    assert hit.mean() > 0.5
    ior = b["ior.Y"][hit].astype(np.float64)
    assert ior.min() > 1.3 and ior.max() < 1.8
    f0 = b["specular.R"][hit].astype(np.float64)
    diel = b["diffuse.R"][hit] + b["diffuse.G"][hit] + b["diffuse.B"][hit] > 0.05
    want_ior = (1 + np.sqrt(f0)) / (1 - np.sqrt(f0))
    assert np.mean(np.abs(ior - want_ior)[diel] < 1e-4) > 0.99
    np.testing.assert_array_equal(b["emitter.Y"], np.float32(spec.implied["emitter"]))
    # the planned label passes are those of the planned render, bit for bit; the beauty within noise
    for p in spec.passes:
        for c in CHANNELS[p]:
            if p == "rgb":
                np.testing.assert_allclose(b[c], a[c], atol=1e-3)
            else:
                np.testing.assert_array_equal(b[c], a[c], err_msg=c)
    # scene.json is the caller's: left as the planned spec
    assert (forced_dir / "scene.json").read_text() == spec.to_json()
