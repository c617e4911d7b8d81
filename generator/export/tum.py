"""``python -m generator export tum DIR --out OUT [--scene ID ...]``: TUM RGB-D folders, one per room scene.

The layout of the TUM RGB-D benchmark (Sturm et al. 2012), which ORB-SLAM, Open3D's reconstruction
system and gradslam's loader read::

    OUT/export.json                 what was exported; per scene: frames, frame rate, depths cut to 0
    OUT/<scene_id>/
      rgb/<frame:06d>.png           8-bit sRGB (IEC 61966-2-1) of the linear rgb pass, clipped to [0, 1]
      depth/<frame:06d>.png         16-bit, z along the optical axis × 5000 (per metre), rounded; 0 = no depth
      rgb.txt  depth.txt            "timestamp filename" per frame, '#' comments
      associations.txt              "timestamp rgb/… timestamp depth/…" (rgb and depth are registered 1:1)
      groundtruth.txt               "timestamp tx ty tz qx qy qz qw": T_world_cam (camera-to-world, OpenCV
                                    camera: x right, y down, z forward), quaternion with qw >= 0
      intrinsics.txt                "fx fy cx cy width height" (pixels; pixel (col, row) centred at (col, row))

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

from dataformat import atomic_write_text
from generator.export.common import ExportResult, ProgressBar, write_summary
from generator.export.source import DatasetSource, ExportError, FrameRef
from generator.export.staging import open_staging

__all__ = ["DEFAULT_FPS", "TUM_DEPTH_SCALE", "depth_to_png16", "export_tum", "frame_rate", "tum_pose_lines"]

TUM_DEPTH_SCALE = 5000.0
"""Depth PNG units per metre (TUM RGB-D)."""

DEFAULT_FPS = 30.0
"""Frame rate (Hz) of a scene whose scene.json states none: the TUM sequences' (Kinect) 30 Hz."""


def frame_rate(spec: dict[str, Any], where: str = "scene.json") -> float:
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


def depth_to_png16(depth: np.ndarray) -> tuple[np.ndarray, int]:
    """TUM depth image from z-depth in metres.

    Args:
        depth: (H, W) metres along the optical axis, 0 = no depth.

    Returns:
        ``(png (H, W) uint16, cut)``: ``round(depth · 5000)``; 0 where depth is 0 or negative, not
        finite, or beyond the 16-bit range (rounded > 65535, from 13.1071 m); ``cut`` counts the pixels
        that had a depth and lost it (beyond the range, or not finite).

    Example:
        >>> png, cut = depth_to_png16(np.array([[0.0, 1.0, 13.107, 13.1071, np.inf]]))
        >>> png.tolist(), cut
        ([[0, 5000, 65535, 0, 0]], 2)
    """
    d = np.asarray(depth, dtype=np.float64)
    q = np.rint(np.where(np.isfinite(d), d, 0.0) * TUM_DEPTH_SCALE)
    cut = ~np.isfinite(d) | (q > np.iinfo(np.uint16).max)
    q[cut | (q < 0)] = 0
    return q.astype(np.uint16), int(np.count_nonzero(cut & ~(d == 0)))


def tum_pose_lines(timestamps: np.ndarray, T_world_cam: np.ndarray) -> list[str]:
    """groundtruth.txt lines "timestamp tx ty tz qx qy qz qw" for (N,) seconds and (N, 4, 4) poses.

    The rotation is that of the nearest rotation matrix (scipy's ``Rotation.from_matrix``; our poses are
    orthonormal to ~1e-9), written as a unit quaternion with qw >= 0; numbers in full precision.
    """
    from scipy.spatial.transform import Rotation

    T = np.asarray(T_world_cam, dtype=np.float64)
    q = Rotation.from_matrix(T[:, :3, :3]).as_quat()  # (N, 4): x, y, z, w
    q = np.where(q[:, 3:] < 0, -q, q)
    return [" ".join([f"{t:.6f}"] + [repr(float(v)) for v in (*T[i, :3, 3], *q[i])])
            for i, t in enumerate(timestamps)]


def _write_scene(source: DatasetSource, sid: str, dst: Path, bar: ProgressBar) -> dict[str, Any]:
    from generator.worker import srgb8, write_png

    refs: list[FrameRef] = source.frames(scene_id=sid)
    fps = frame_rate(source.spec(sid), str(source.root / "scenes" / sid / "scene.json"))
    cams = source.cameras(sid)
    cut = 0
    for ref in refs:
        missing = [p for p in ("rgb", "depth") if p not in ref.passes]
        if missing:
            raise ExportError(f"{source.root / ref.file}: has no {missing} pass (a TUM frame needs rgb and depth)")
        f = source.load(ref)
        write_png(dst / "rgb" / f"{ref.frame:06d}.png", srgb8(f.arrays["rgb"]))
        png, n = depth_to_png16(f.arrays["depth"])
        write_png(dst / "depth" / f"{ref.frame:06d}.png", png)
        cut += n
        bar.update()
    ts = np.array([r.frame / fps for r in refs])
    names = [f"{r.frame:06d}.png" for r in refs]
    head = f"# {source.name}/{sid}, exported by python -m generator export tum\n"
    atomic_write_text(dst / "rgb.txt", head + "# timestamp filename\n"
                      + "".join(f"{t:.6f} rgb/{n}\n" for t, n in zip(ts, names)))
    atomic_write_text(dst / "depth.txt", head + "# timestamp filename (16-bit PNG, 5000 per metre, 0 = no depth)\n"
                      + "".join(f"{t:.6f} depth/{n}\n" for t, n in zip(ts, names)))
    atomic_write_text(dst / "associations.txt", "".join(f"{t:.6f} rgb/{n} {t:.6f} depth/{n}\n"
                                                        for t, n in zip(ts, names)))
    T = cams.T_world_cam[[r.frame for r in refs]]
    atomic_write_text(dst / "groundtruth.txt", head + "# timestamp tx ty tz qx qy qz qw (T_world_cam, OpenCV camera)\n"
                      + "".join(line + "\n" for line in tum_pose_lines(ts, T)))
    K = cams.K
    atomic_write_text(dst / "intrinsics.txt", "# fx fy cx cy width height (pixels, OpenCV: pixel centres at integers)\n"
                      + " ".join(repr(float(v)) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
                      + f" {cams.width} {cams.height}\n")
    return {"frames": len(refs), "fps": fps, "depth_cut": cut, "pixels": len(refs) * cams.width * cams.height}


def export_tum(root: str | os.PathLike, out: str | os.PathLike, *, scenes: list[str] | None = None,
               overwrite: bool = False, progress: bool = True) -> ExportResult:
    """Write one TUM RGB-D folder per room scene (module docstring).

    Args:
        root: the dataset folder.
        out: the output folder.
        scenes: room scene ids (default: every room).
        overwrite: replace a non-empty output folder.
        progress: show a progress bar (frames).

    Returns:
        :class:`ExportResult`; ``summary["scenes"][scene_id]["depth_cut"]`` counts the pixels whose depth
        became 0 for being beyond 13.107 m (or not finite).
    """
    source = DatasetSource(root, scenes, families=("room",))
    params = {"format": "tum", "source": source.digest(), "scenes": source.scene_ids()}
    staging = open_staging(out, params, overwrite=overwrite)
    per_scene: dict[str, Any] = {}
    written = skipped = 0
    with ProgressBar(len(source.refs), f"export tum {source.name}", progress) as bar:
        for sid in source.scene_ids():
            done = staging.done(sid)
            if done is None:
                done = _write_scene(source, sid, staging.dir / sid, bar)
                staging.mark_done(sid, done)
                written += done["frames"]
            else:
                skipped += done["frames"]
                bar.update(done["frames"])
            per_scene[sid] = done
    summary = {"format": "tum", "dataset": source.name, "source_digest": params["source"],
               "depth_scale": TUM_DEPTH_SCALE, "scenes": per_scene,
               "depth_cut": sum(s["depth_cut"] for s in per_scene.values())}
    write_summary(staging.dir, summary)
    staging.publish()
    return ExportResult(Path(out), written, skipped, summary)
