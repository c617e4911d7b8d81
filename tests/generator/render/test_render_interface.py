"""The renderer interface (generator.render) and the worker as the process loop around it, without Blender.

A fake renderer that returns known channels stands in for Blender: the worker must ask it for each frame's beauty
(metering frames with ``instance``, rendered once) and labels, and write exactly those channels (the beauty
exposed by the recorded stops), the header camera and one FRAME line per frame. The Blender renderer's own
modules keep bpy out of what imports without it (its channel conversions).
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dataformat import PASS_CHANNELS, read_exr
from generator.definition import load_definition
from generator.pipeline import worker
from generator.pipeline.worker import render_scene
from generator.render import OpenScene
from generator.render.exposure import meter_frames
from generator.sampling import make_scene_spec

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")


class FakeScene:
    """Beauty = 0.01 (frame + 1) in every pixel; each label channel = its frame index; calls recorded."""

    device = "cpu"

    def __init__(self, spec, calls: list):
        self.spec, self.calls = spec, calls
        self.shape = (spec.render.height, spec.render.width)

    def beauty(self, frame: int, *, instance: bool = False):
        self.calls.append(("beauty", frame, instance))
        out = {c: np.full(self.shape, 0.01 * (frame + 1), np.float32) for c in "RGB"}
        if instance:
            out["instance.Y"] = np.zeros(self.shape, np.float32)
        return out

    def labels(self, frame: int):
        self.calls.append(("labels", frame, False))
        return {c: np.full(self.shape, frame, np.float32) for p in self.spec.passes if p != "rgb"
                for c in PASS_CHANNELS[p]}

    def close(self) -> None:
        self.calls.append(("close", None, False))

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class FakeRenderer:
    def __init__(self):
        self.calls: list = []

    def open(self, spec, *, device: str = "cpu") -> OpenScene:
        self.calls.append(("open", spec.scene_id, device))
        return FakeScene(spec, self.calls)


@pytest.fixture
def frame_lines(monkeypatch):
    """A function returning the FRAME lines the worker printed so far, parsed."""
    out = io.StringIO()
    monkeypatch.setattr(worker, "_FRAME_OUT", out)
    return lambda: [json.loads(line.removeprefix("FRAME ")) for line in out.getvalue().splitlines()
                    if line.startswith("FRAME ")]


def test_worker_writes_what_the_renderer_returns(tmp_path, frame_lines):
    spec = make_scene_spec(TINY, "room", 1)
    renderer = FakeRenderer()
    frames = list(range(spec.num_frames))
    assert render_scene(spec, tmp_path, frames=frames, renderer=renderer) == list(spec.passes)
    metered = meter_frames(spec.num_frames)
    beauty_calls = [c for c in renderer.calls if c[0] == "beauty"]
    # metered once each (with the object index), the other frames once each (without): no frame rendered twice
    assert beauty_calls == [("beauty", f, True) for f in metered] + [
        ("beauty", f, False) for f in frames if f not in metered]
    assert [c[1] for c in renderer.calls if c[0] == "labels"] == frames
    assert renderer.calls[0] == ("open", spec.scene_id, "cpu") and renderer.calls[-1][0] == "close"
    stops = json.loads((tmp_path / "exposure.json").read_text())["exposure_stops"]
    for f in frames:
        ch = read_exr(tmp_path / "frames" / f"{f:06d}.exr")
        assert sorted(ch) == sorted(c for p in spec.passes for c in PASS_CHANNELS[p])
        for c in PASS_CHANNELS["rgb"]:
            assert np.all(ch[c] == np.float32(0.01 * (f + 1)) * np.float32(2.0**stops))
        assert all(np.all(ch[c] == f) for p in spec.passes if p != "rgb" for c in PASS_CHANNELS[p])
        assert (tmp_path / "preview" / f"{f:06d}.png").is_file()
    assert [r["frame"] for r in frame_lines()] == frames


def test_flat_asks_for_labels_only(tmp_path, frame_lines):
    spec = make_scene_spec(TINY, "flat", 0)
    renderer = FakeRenderer()
    render_scene(spec, tmp_path, renderer=renderer)
    assert [c[0] for c in renderer.calls] == ["open", "labels", "close"]
    ch = read_exr(tmp_path / "frames" / "000000.exr")
    assert sorted(ch) == sorted(c for p in spec.passes for c in PASS_CHANNELS[p])
    assert [r["frame"] for r in frame_lines()] == [0]


@pytest.mark.parametrize("module", ["generator.render", "generator.render.blender.channels",
                                    "generator.pipeline.worker"])
def test_imports_without_bpy(module):
    """The interface, the Blender channel conversions and the worker import without loading bpy."""
    code = f"import sys, {module}; sys.exit('bpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], cwd=REPO).returncode == 0
