"""Render one scene directory: the generator's render entry point :func:`render_scene` and its process.

``python -m generator.pipeline.worker SCENE_DIR [--frames 0 1 ...] [--force-passes PASS ...] [--device cpu|gpu]``
reads ``SCENE_DIR/scene.json`` (``SceneSpec.to_json()``) and calls :func:`render_scene`, which opens the
scene in a renderer (``generator.render.Renderer``; Blender's, ``generator.render.blender``, by default), asks it
per frame for the beauty channels, then the label channels (their own cheap render), and writes atomically
(temp name, then ``os.replace``):

* ``frames/%06d.exr`` — one single-part EXR with the passes in ``spec.passes`` (DESIGN.md channel
  names; see ``generator.render.blender.channels.label_channels``),
* ``preview/%06d.png`` — sRGB preview of ``rgb`` (or of ``diffuse`` for flat swatches),
* ``cameras.json`` (rooms) — exported from the spec, never read back from Blender,
* ``exposure.json`` (rooms) — the scene's exposure, metered once (``dataformat.beauty.EXPOSURE_FILE``).

bpy's state leaks from scene to scene (memory, and crashes after many), so every scene is rendered by a process
of its own running this module (``generator build`` and the render track start one per scene) — except flat
swatches, whose process start (Python, ``import bpy``) costs more than their render:
``python -m generator.pipeline.worker FLAT_DIR FLAT_DIR ...`` renders several in turn, each in a fresh
factory-settings scene (``Renderer.open``), and their FRAME lines carry ``"scene"`` = the directory's name
(``generator build`` batches FLAT_BATCH per process).
``--force-passes`` renders passes the plan leaves out as well (e.g. every pass, to measure what planning saves).

This module is the process loop only: Blender's channel names, settings and scene building live in
``generator.render.blender``; what reaches the worker is channels in the dataset's names
(``dataformat.PASS_CHANNELS``).

Rooms are exposed (``generator.render.exposure``): before the first frame the worker meters the scene (the beauty
renders of ``meter_frames``, which the frame loop then writes instead of rendering them again) and stores the beauty
times 2**stops; the stops are a float attribute of every EXR header (``exposure_stops``,
``dataformat.EXPOSURE_ATTRIBUTE``), and
``dataformat.read_radiance`` divides them out again (the scene-linear radiance). The stops are metered once per
scene and recorded in ``exposure.json`` beside the frames (:func:`scene_exposure`): a later process rendering
frames of the same spec reuses them instead of metering again.

After each frame it prints ``FRAME {json}`` on stdout (frame, file, passes, wall seconds per stage:
``build`` — the scene build, counted in the first frame the process renders, then only the camera move;
``beauty``; ``labels``; ``write`` — EXR + preview). Stdout carries nothing else: Blender's own output
goes to stderr (so call this as a process, not in-process). On any error it exits with status 1 and
the message on stderr.

Pixels where the camera ray first hits a visible light (lights are not objects) hold emitter = 1,
depth = 0, instance = 0 and zero material passes.

Flat swatches (``family == "flat"``) write one ``frames/000000.exr`` with the ``normal`` (swatch frame:
x along image columns, y along image rows, z out of the surface), ``diffuse``, ``roughness`` and
``specular`` maps, baked by an orthographic label render at the pixel centres.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dataformat import ALL_PASSES, EXPOSURE_ATTRIBUTE, PASS_CHANNELS, atomic_path, layout, write_cameras, write_exr
from dataformat.beauty import record_exposure, recorded_exposure
from dataformat.cameras import cameras_dict, exr_camera_attributes
from generator.render import OpenScene, Renderer
from generator.spec import FlatSceneSpec, RoomSceneSpec, SceneSpec
from generator.svbrdf.preview import srgb8  # the one sRGB encoding of the generator (previews, contact sheet)

#: DESIGN.md channel names per pass.
CHANNELS = PASS_CHANNELS


# ----------------------------------------------------------------------------------------------------
# Writing (the renderer's channels → EXR, preview, cameras.json)
# ----------------------------------------------------------------------------------------------------
def write_png(path: Path, image: np.ndarray) -> None:
    """Write an (H, W, C) or (H, W) uint8 or uint16 PNG (8 or 16 bits per channel) atomically with OpenImageIO."""
    import OpenImageIO as oiio

    if image.dtype not in (np.uint8, np.uint16) or image.ndim not in (2, 3):
        raise ValueError(f"{path}: expected a uint8 or uint16 (H, W[, C]) image, got {image.dtype} {image.shape}")
    if image.ndim == 2:  # OpenImageIO misplaces the pixels of a 2-D (H, W) array (measured, 3.0.21): give (H, W, 1)
        image = image[..., None]
    channels = image.shape[2]
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        spec = oiio.ImageSpec(image.shape[1], image.shape[0], channels, str(image.dtype))
        if out is None or not out.open(str(tmp), spec):
            raise OSError(f"{path}: cannot write PNG ({oiio.geterror()})")
        out.write_image(np.ascontiguousarray(image))
        out.close()


def cameras_json(spec: RoomSceneSpec | dict[str, Any]) -> dict[str, Any]:
    """``cameras.json`` content of a room spec: width, height, K (3×3), T_world_cam (one 4×4 per frame).

    Exported from the spec (never read back from Blender). OpenCV convention, camera-to-world, pixel
    centres at integer coordinates; depth in the EXRs is z along the optical axis. ``spec`` may also be the
    parsed scene.json of a room, which is decoded and validated first.
    """
    if isinstance(spec, dict):
        spec = SceneSpec.from_dict(spec)
    r = spec.render
    return cameras_dict(r.width, r.height, spec.camera.K(r.width, r.height), spec.camera.T_world_cam)


# ----------------------------------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------------------------------
def load_spec(scene_dir: Path) -> SceneSpec:
    """The validated spec of ``scene_dir/scene.json`` (a RoomSceneSpec or FlatSceneSpec)."""
    path = scene_dir / layout.SCENE_JSON
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no scene.json (expected SceneSpec.to_json() written by the pipeline)")
    try:
        return SceneSpec.from_json(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from e


_FRAME_OUT = sys.stdout
"""Where FRAME lines go; :func:`main` points it at the real stdout and sends fd 1 to stderr."""


def _emit(frame: int, file: str, passes: list[str], seconds: dict[str, float], scene: str | None = None,
          cpu_seconds: dict[str, float] | None = None) -> None:
    line = {"frame": frame, "file": file, "passes": passes, "seconds": {k: round(v, 4) for k, v in seconds.items()}}
    if cpu_seconds:
        line["cpu_seconds"] = {k: round(v, 4) for k, v in cpu_seconds.items()}
    if scene is not None:
        line["scene"] = scene
    print("FRAME " + json.dumps(line, sort_keys=True), file=_FRAME_OUT, flush=True)


def _stdout_for_frames_only() -> None:
    """Keep the process's stdout for FRAME lines: Blender writes progress ("Fra:…", "Saved:…") and
    warnings to C-level fd 1, which is redirected to stderr from here on."""
    global _FRAME_OUT
    sys.stdout.flush()
    _FRAME_OUT = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)


def blender_renderer() -> Renderer:
    """``generator.render.blender.renderer.BlenderRenderer``, imported on first use: bpy is heavy and only a worker
    process needs it."""
    from generator.render.blender.renderer import BlenderRenderer

    return BlenderRenderer()


def _open(renderer: Renderer | None, spec: SceneSpec, device: str) -> OpenScene:
    scene = (renderer or blender_renderer()).open(spec, device=device)
    if device == "gpu" and not scene.device.startswith("gpu"):
        print(
            "generator.pipeline.worker: --device gpu requested but Cycles found no GPU (OptiX/CUDA/HIP/oneAPI/Metal); "
            "rendering on the CPU",
            file=sys.stderr,
        )
    return scene


def render_room(scene_dir: Path, spec: RoomSceneSpec, frames: list[int], device: str,
                renderer: Renderer | None = None) -> None:
    """Render ``frames`` of a room spec into ``scene_dir`` (see the module docstring)."""
    poses = spec.camera.T_world_cam
    bad = [f for f in frames if not 0 <= f < len(poses)]
    if bad:
        raise ValueError(
            f"{scene_dir / layout.SCENE_JSON}: --frames {bad} out of range: the spec has {len(poses)} frames "
            f"(0..{len(poses) - 1})"
        )
    passes = list(spec.passes)
    t0 = time.perf_counter()
    width, height = spec.render.width, spec.render.height
    K = np.asarray(spec.camera.K(width, height))  # the header camera too (DESIGN.md)
    write_cameras(scene_dir / layout.CAMERAS_JSON, width, height, K, spec.camera.T_world_cam)
    with _open(renderer, spec, device) as scene:  # built, and synced by a first render (Renderer.open)
        build_s = time.perf_counter() - t0
        # the metering's renders, written below: {frame: (channels, wall s, CPU s)}
        metered: dict[int, tuple[dict[str, np.ndarray], float, float]] = {}
        stops = scene_exposure(scene, spec, scene_dir, metered) if "rgb" in passes else 0.0
        build_s += sum(metered.pop(f)[1] for f in sorted(set(metered) - set(frames)))  # metered, not written here
        gain = np.float32(2.0**stops)
        for f in frames:
            t = time.perf_counter()
            T = np.asarray(poses[f], dtype=np.float64).reshape(4, 4)
            seconds = {"build": build_s + time.perf_counter() - t}
            build_s = 0.0  # the scene build is counted in the first frame rendered
            channels: dict[str, np.ndarray] = {}
            cpu: dict[str, float] = {}  # CPU seconds of this process (every render thread), per stage
            if "rgb" in passes:
                t, c = time.perf_counter(), time.process_time()
                if f in metered:
                    beauty, seconds["beauty"], cpu["beauty"] = metered.pop(f)
                else:
                    beauty = scene.beauty(f)
                    seconds["beauty"], cpu["beauty"] = time.perf_counter() - t, time.process_time() - c
                channels.update({c: v * gain for c, v in beauty.items()})  # exposed (generator.render.exposure)
            t, c = time.perf_counter(), time.process_time()
            channels.update(scene.labels(f))
            seconds["labels"], cpu["labels"] = time.perf_counter() - t, time.process_time() - c
            t = time.perf_counter()
            rel = layout.frame_name(f)
            attributes = {**exr_camera_attributes(K, T, width, height), EXPOSURE_ATTRIBUTE: float(stops)}
            write_exr(scene_dir / rel, channels, attributes=attributes)
            if "rgb" in passes:
                preview = np.stack([channels[c] for c in "RGB"], axis=-1)
            else:
                preview = np.stack([channels[c] for c in CHANNELS["diffuse"]], axis=-1)
            write_png(scene_dir / layout.preview_name(f), srgb8(preview))
            seconds["write"] = time.perf_counter() - t
            _emit(f, rel, passes, seconds, cpu_seconds=cpu)


def exposure_key(spec: RoomSceneSpec) -> str:
    """sha256 of what a room's metering depends on: its spec without the pass plan (forcing passes changes nothing)."""
    return hashlib.sha256(dataclasses.replace(spec, passes=(), implied={}).to_json().encode()).hexdigest()


def scene_exposure(scene: OpenScene, spec: RoomSceneSpec, scene_dir: Path,
                   rendered: dict[int, tuple[dict[str, np.ndarray], float, float]] | None = None) -> float:
    """The room's exposure (stops): the one recorded in ``scene_dir/exposure.json`` for this spec
    (``dataformat.beauty.recorded_exposure``), else metered here (:func:`meter_room`, its renders kept in
    ``rendered``) and recorded, the first process's record winning (``record_exposure``). So a resumed, retried or
    parallel render of a scene uses the stops of its first metering, never a re-metering that the beauty's
    process-to-process noise (~1e-5) could move by 1/8 stop."""
    key = exposure_key(spec)
    stops = recorded_exposure(scene_dir, key)
    if stops is None:
        stops = record_exposure(scene_dir, key, meter_room(scene, spec, rendered))
    return stops


def meter_room(scene: OpenScene, spec: RoomSceneSpec,
               rendered: dict[int, tuple[dict[str, np.ndarray], float, float]] | None = None) -> float:
    """Exposure (stops) of a room (``generator.render.exposure``): its rule applied to the beauty renders of the frames
    ``meter_frames`` (``scene.beauty`` with ``instance.Y``, so the pixels of ``light_instances`` — sky, windows,
    lamps — are left out). Each render goes into ``rendered`` {frame: (``R G B``, wall seconds, CPU seconds)}, so
    the frame loop writes it instead of rendering that frame again."""
    from generator.render.exposure import exposure_stops, meter_frames, surface_pixels

    rgbs, surfaces = [], []
    for f in meter_frames(len(spec.camera.T_world_cam)):
        t, c = time.perf_counter(), time.process_time()
        ch = scene.beauty(f, instance=True)
        instance = ch.pop("instance.Y")
        if rendered is not None:
            rendered[f] = (ch, time.perf_counter() - t, time.process_time() - c)
        rgbs.append(np.stack([ch[c] for c in "RGB"], axis=-1))
        surfaces.append(surface_pixels(instance, spec))
    return exposure_stops(np.stack(rgbs), np.stack(surfaces))


def render_flat(scene_dir: Path, spec: FlatSceneSpec, device: str, *, name_scene: bool = False,
                renderer: Renderer | None = None) -> None:
    """Bake the maps of a flat swatch into ``frames/000000.exr`` (+ a diffuse preview); no depth, no poses.
    ``name_scene``: the FRAME line names the scene directory (several swatches in one process)."""
    passes = list(spec.passes)
    t = time.perf_counter()
    with _open(renderer, spec, device) as scene:
        seconds = {"build": time.perf_counter() - t}
        t, c = time.perf_counter(), time.process_time()
        channels = scene.labels(0)
        seconds["labels"] = time.perf_counter() - t
        cpu = {"labels": time.process_time() - c}
    t = time.perf_counter()
    rel = layout.frame_name(0)
    write_exr(scene_dir / rel, channels)
    write_png(scene_dir / layout.preview_name(0), srgb8(np.stack([channels[c] for c in CHANNELS["diffuse"]], -1)))
    seconds["write"] = time.perf_counter() - t
    _emit(0, rel, passes, seconds, scene_dir.name if name_scene else None, cpu_seconds=cpu)


def render_scene(
    spec: SceneSpec,
    scene_dir: str | os.PathLike,
    *,
    frames: Sequence[int] | None = None,
    force_passes: Sequence[str] = (),
    device: str = "cpu",
    name_scene: bool = False,
    renderer: Renderer | None = None,
) -> list[str]:
    """Render a scene spec into ``scene_dir`` in this process: the generator's public render entry point.

    Writes ``frames/%06d.exr``, ``preview/%06d.png`` and (rooms) ``cameras.json``, and prints one ``FRAME`` line
    per frame (module docstring). ``scene.json`` is the caller's: it is neither read nor written here. Call it once
    per process (bpy's state leaks from scene to scene): ``python -m generator.pipeline.worker`` is that process.

    Args:
        spec: a validated RoomSceneSpec or FlatSceneSpec (``SceneSpec.from_json``, ``make_scene_spec``).
        scene_dir: the scene's directory (created if missing).
        frames: frame indices to render (rooms; None: every pose); a flat swatch has the single frame 0.
        force_passes: passes rendered although the plan leaves them out (names of ``dataformat.ALL_PASSES``);
            frames then hold ``spec.passes`` plus these, in channel order. A flat swatch has no beauty and no
            geometry, so it cannot be forced to render ``rgb`` or ``depth``.
        device: ``"cpu"`` or ``"gpu"`` (Cycles; falls back to the CPU with a warning when no GPU is found).
        name_scene: the FRAME lines carry ``"scene"`` (flat swatches rendered several to a process).
        renderer: the ``generator.render.Renderer`` that renders the frames (None: Blender's,
            :func:`blender_renderer`).

    Returns:
        the passes rendered, in ``ALL_PASSES`` order.

    Raises:
        ValueError: an unknown pass, a pass the family cannot render, frames out of range, or an unknown device.
    """
    scene_dir = Path(scene_dir)
    where = f"{spec.scene_id}: --force-passes"
    unknown = [p for p in force_passes if p not in ALL_PASSES]
    if unknown:
        raise ValueError(f"{where} {unknown}: expected names of {list(ALL_PASSES)}")
    if device not in ("cpu", "gpu"):
        raise ValueError(f"{spec.scene_id}: --device {device!r}: expected 'cpu' or 'gpu'")
    passes = tuple(p for p in ALL_PASSES if p in spec.passes or p in force_passes)
    if passes != spec.passes:
        implied = {k: v for k, v in spec.implied.items() if k not in passes}
        spec = dataclasses.replace(spec, passes=passes, implied=implied)  # what the backend builds AOVs for
    scene_dir.mkdir(parents=True, exist_ok=True)
    _render_family(spec, scene_dir, None if frames is None else list(frames), device, name_scene, renderer)
    return list(passes)


@functools.singledispatch
def _render_family(spec: SceneSpec, scene_dir: Path, frames: list[int] | None, device: str, name: bool,
                   renderer: Renderer | None) -> None:
    raise ValueError(f"{spec.scene_id}: family = {spec.family!r}: the worker renders 'room' and 'flat' scenes")


@_render_family.register
def _(spec: RoomSceneSpec, scene_dir: Path, frames: list[int] | None, device: str, name: bool,
      renderer: Renderer | None) -> None:
    if name:
        raise ValueError(f"{scene_dir / layout.SCENE_JSON}: a room cannot share a worker process with other scenes")
    render_room(scene_dir, spec, list(range(spec.num_frames)) if not frames else frames, device, renderer)


@_render_family.register
def _(spec: FlatSceneSpec, scene_dir: Path, frames: list[int] | None, device: str, name: bool,
      renderer: Renderer | None) -> None:
    if frames not in (None, [], [0]):
        raise ValueError(f"{scene_dir / layout.SCENE_JSON}: --frames {frames}: a flat swatch has the single frame 0")
    cannot = [p for p in spec.passes if p in ("rgb", "depth")]
    if cannot:
        raise ValueError(f"{spec.scene_id}: --force-passes {cannot}: a flat swatch has no beauty and no geometry")
    render_flat(scene_dir, spec, device, name_scene=name, renderer=renderer)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m generator.pipeline.worker", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "scene_dir", type=Path, nargs="+", help="directory holding scene.json (several: flat swatches only)"
    )
    ap.add_argument("--frames", type=int, nargs="*", default=None, help="frame indices (default: all)")
    ap.add_argument(
        "--force-passes",
        nargs="+",
        default=[],
        choices=ALL_PASSES,
        metavar="PASS",
        help=f"also render these passes where the plan leaves them out (of {', '.join(ALL_PASSES)})",
    )
    ap.add_argument("--device", choices=("cpu", "gpu"), default="cpu", help="Cycles device (default: cpu)")
    args = ap.parse_args(argv)
    _stdout_for_frames_only()
    try:
        batch = len(args.scene_dir) > 1
        for scene_dir in args.scene_dir:
            spec = load_spec(scene_dir)
            render_scene(
                spec, scene_dir, frames=args.frames, force_passes=args.force_passes, device=args.device,
                name_scene=batch,
            )
    except Exception as e:  # noqa: BLE001 - the worker contract: message on stderr, non-zero exit
        print(f"generator.pipeline.worker: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
