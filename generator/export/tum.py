"""``python -m generator export tum DIR --out OUT [--scene ID ...] [--names gradslam]``: TUM RGB-D folders, one per
room scene, ready for SLAM systems.

The layout of the TUM RGB-D benchmark (Sturm et al. 2012), written through :mod:`dataformat.tum` (the one
definition of the format, which ``method.io.load_tum`` reads through too)::

    OUT/export.json                 what was exported; per scene: folder, frames, frame rate, depths cut to 0
    OUT/<folder>/                   <scene_id>, or rgbd_dataset_freiburg0_<scene_id> with names="gradslam"
      rgb/<frame:06d>.png           8-bit sRGB (IEC 61966-2-1) of the linear rgb pass, clipped to [0, 1]
      depth/<frame:06d>.png         16-bit, z along the optical axis × 5000 (per metre), rounded; 0 = no depth
      rgb.txt  depth.txt            three '#' lines as TUM's files, then "timestamp filename" per frame
      associations.txt              "timestamp rgb/… timestamp depth/…" (rgb and depth are registered 1:1), no header
      groundtruth.txt               three '#' lines, then "timestamp tx ty tz qx qy qz qw": T_world_cam
                                    (camera-to-world, OpenCV camera: x right, y down, z forward), qw >= 0
      intrinsics.txt                "fx fy cx cy width height" (pixels; pixel (col, row) centred at (col, row))
      orbslam3.yaml                 ORB-SLAM3 settings: intrinsics, size, fps, RGBD.DepthMapFactor 5000
      open3d_config.json            Open3D reconstruction-system config: depth_scale 5000, depth_max above the
                                    scene's farthest depth, path_dataset "." (this folder), path_intrinsic:
      open3d_intrinsic.json         the camera as open3d.io.read_pinhole_camera_intrinsic reads it

Which tool reads what (docs/usage.md shows each):

- ORB-SLAM3: ``rgbd_tum ORBvoc.txt OUT/<folder>/orbslam3.yaml OUT/<folder> OUT/<folder>/associations.txt``
  (its RGB-D ``LoadImages`` reads associations.txt, every line; the monocular one skips rgb.txt's three
  header lines).
- Open3D: from inside the sequence folder (the config's paths are relative to it, so the folder can move),
  ``python .../reconstruction_system/run_system.py --config open3d_config.json --make --register --refine
  --integrate``. ``RGBDImage.create_from_tum_format`` reads any frame pair but cuts depth at 4 m (a room's
  far walls lie beyond), so use ``create_from_color_and_depth(depth_scale=5000, depth_trunc=depth_max)``.
- gradslam: ``gradslam.datasets.TUM(OUT, height=H, width=W)`` with ``names="gradslam"`` (it refuses sub-folders
  not named ``rgbd_dataset_freiburgX_NAME``); its intrinsics are TUM's defaults, so take K from intrinsics.txt.

Timestamps are ``frame / fps`` seconds with fps the rate of the *stored* frames: the scene's handheld
path is sampled at ``camera.path_rate_hz`` and the dataset keeps every ``camera.stride``-th pose
(scene.json), so fps = path_rate_hz / stride; a scene.json that states no path rate gets
:data:`DEFAULT_FPS`. Depth that does not fit 16 bits — round(depth · 5000) > 65535, i.e.
13.1071 m and beyond — becomes 0 (no depth), as does depth that is not finite; how many pixels that hit
is counted per scene, in export.json and in the command's output. Flat swatches have no camera and are
not exported.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from dataformat import atomic_write_json, atomic_write_text, layout
from dataformat import tum as tumfmt
from dataformat.record import FrameRecord
from dataformat.tum import DEPTH_SCALE as TUM_DEPTH_SCALE
from dataformat.tum import depth_to_png16
from generator.export.common import ExportResult, ProgressBar, write_summary
from generator.export.source import DatasetSource, ExportError
from generator.export.staging import open_staging

__all__ = ["DEFAULT_FPS", "NAMES", "ORBSLAM3_SETTINGS", "OPEN3D_CONFIG", "OPEN3D_INTRINSIC", "TUM_DEPTH_SCALE",
           "depth_to_png16", "export_tum", "folder_name", "frame_rate"]

NAMES = ("scene", "gradslam")
"""How sequence folders are named: the scene id, or ``rgbd_dataset_freiburg0_<scene id>`` (gradslam's TUM loader)."""

ORBSLAM3_SETTINGS = "orbslam3.yaml"
OPEN3D_CONFIG = "open3d_config.json"
OPEN3D_INTRINSIC = "open3d_intrinsic.json"

DEFAULT_FPS = 30.0
"""Frame rate (Hz) of a scene whose scene.json states none: the TUM sequences' (Kinect) 30 Hz."""


def frame_rate(spec: dict[str, Any], where: str = layout.SCENE_JSON) -> float:
    """Rate (Hz) of the stored frames: ``camera.path_rate_hz / camera.stride`` (stride 1 when absent), or
    :data:`DEFAULT_FPS` when the spec states no path rate."""
    cam = spec.get("camera", {})
    rate, stride = cam.get("path_rate_hz"), cam.get("stride", 1)
    if rate is None:
        return DEFAULT_FPS
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not math.isfinite(rate) or rate <= 0:
        raise ExportError(f"{where}: camera.path_rate_hz = {rate!r}: expected a frame rate > 0 (Hz)")
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ExportError(f"{where}: camera.stride = {stride!r}: expected an integer >= 1")
    return float(rate) / stride


def folder_name(scene_id: str, names: str = "scene") -> str:
    """A scene's folder in the export: its id, or gradslam's ``rgbd_dataset_freiburg0_<id>`` (``names``)."""
    if names not in NAMES:
        raise ExportError(f"export tum: names = {names!r}: expected one of {list(NAMES)}")
    return scene_id if names == "scene" else tumfmt.gradslam_name(scene_id)


def _write_scene(source: DatasetSource, sid: str, dst: Path, bar: ProgressBar) -> dict[str, Any]:
    """Write one scene's folder into ``dst``."""
    from generator.pipeline.worker import srgb8, write_png

    refs: list[FrameRecord] = source.frames(scene_id=sid)
    fps = frame_rate(source.spec(sid), str(source.root / layout.scene_file(sid)))
    cams = source.cameras(sid)
    cut, far = 0, 0.0
    for ref in refs:
        missing = [p for p in ("rgb", "depth") if p not in ref.passes]
        if missing:
            raise ExportError(f"{source.root / ref.file}: has no {missing} pass (a TUM frame needs rgb and depth)")
        f = source.load(ref)
        write_png(dst / tumfmt.RGB_DIR / tumfmt.image_name(ref.frame), srgb8(f.arrays["rgb"]))
        png, n = depth_to_png16(f.arrays["depth"])
        write_png(dst / tumfmt.DEPTH_DIR / tumfmt.image_name(ref.frame), png)
        cut += n
        far = max(far, float(png.max()) / TUM_DEPTH_SCALE)
        bar.update()
    ts = np.array([r.frame / fps for r in refs])
    names = [tumfmt.image_name(r.frame) for r in refs]
    where = f"{source.name}/{sid}"
    tumfmt.write_list(dst / tumfmt.RGB_TXT, ts, tumfmt.RGB_DIR, names, title="color images", source=where)
    tumfmt.write_list(dst / tumfmt.DEPTH_TXT, ts, tumfmt.DEPTH_DIR, names, source=where,
                      title=f"depth maps (16-bit PNG, {TUM_DEPTH_SCALE:g} per metre, 0 = no depth)")
    tumfmt.write_associations(dst / tumfmt.ASSOCIATIONS_TXT, ts, names)
    T = cams.T_world_cam[[r.frame for r in refs]]
    tumfmt.write_trajectory(dst / tumfmt.GROUNDTRUTH_TXT, ts, T, title="ground truth trajectory (T_world_cam, OpenCV "
                            "camera: x right, y down, z forward)", source=where)
    tumfmt.write_intrinsics(dst / tumfmt.INTRINSICS_TXT, cams.K, cams.width, cams.height)
    atomic_write_text(dst / ORBSLAM3_SETTINGS, tumfmt.orbslam3_settings(cams.K, cams.width, cams.height, fps))
    depth_max = tumfmt.depth_cutoff(far)
    atomic_write_json(dst / OPEN3D_INTRINSIC, tumfmt.open3d_intrinsic(cams.K, cams.width, cams.height))
    atomic_write_json(dst / OPEN3D_CONFIG, tumfmt.open3d_config(".", OPEN3D_INTRINSIC, depth_max, where))
    return {"folder": dst.name, "frames": len(refs), "fps": fps, "depth_cut": cut, "far_m": far,
            "depth_max": depth_max, "pixels": len(refs) * cams.width * cams.height}


def export_tum(root: str | os.PathLike, out: str | os.PathLike, *, scenes: list[str] | None = None,
               names: str = "scene", overwrite: bool = False, progress: bool = True) -> ExportResult:
    """Write one TUM RGB-D folder per room scene (module docstring).

    Args:
        root: the dataset folder.
        out: the output folder.
        scenes: room scene ids (default: every room).
        names: "scene" (folders named by scene id) or "gradslam" (``rgbd_dataset_freiburg0_<scene id>``).
        overwrite: replace a non-empty output folder.
        progress: show a progress bar (frames).

    Returns:
        :class:`ExportResult`; ``summary["scenes"][scene_id]["depth_cut"]`` counts the pixels whose depth
        became 0 for being beyond 13.107 m (or not finite).
    """
    folder_name("", names)  # a bad option is refused before anything is read
    source = DatasetSource(root, scenes, families=("room",))
    folders = {sid: folder_name(sid, names) for sid in source.scene_ids()}
    params = {"format": "tum", "source": source.digest(), "scenes": source.scene_ids(), "names": names}
    staging = open_staging(out, params, overwrite=overwrite, source=source.root)
    per_scene: dict[str, Any] = {}
    written = skipped = 0
    with ProgressBar(len(source.refs), f"export tum {source.name}", progress) as bar:
        for sid in source.scene_ids():
            done = staging.done(sid)
            if done is None:
                done = _write_scene(source, sid, staging.dir / folders[sid], bar)
                staging.mark_done(sid, done)
                written += done["frames"]
            else:
                skipped += done["frames"]
                bar.update(done["frames"])
            per_scene[sid] = done
    summary = {"format": "tum", "dataset": source.name, "source_digest": params["source"],
               "depth_scale": TUM_DEPTH_SCALE, "names": names, "scenes": per_scene,
               "depth_cut": sum(s["depth_cut"] for s in per_scene.values())}
    write_summary(staging.dir, summary)
    staging.publish()
    return ExportResult(Path(out), written, skipped, summary)
