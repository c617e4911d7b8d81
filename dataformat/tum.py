"""The TUM RGB-D format (Sturm et al., IROS 2012), defined once: the generator's export writes through it and
``method.io`` reads through it (numpy only; no torch).

A sequence folder as the benchmark ships it::

    rgb.txt  depth.txt       "timestamp filename" per line (filename relative to the folder)
    groundtruth.txt          "timestamp tx ty tz qx qy qz qw" per line
    rgb/*.png                8-bit colour
    depth/*.png              16-bit, metres × :data:`DEPTH_SCALE` (5000), 0 = no depth
    associations.txt         (made by the benchmark's associate.py) "t rgb/… t depth/…", no header

Rules other tools rely on, and this module follows:

- The ``.txt`` lists open with **three** ``#`` lines, as TUM's own files do (:func:`header`): ORB-SLAM's
  monocular ``LoadImages`` skips exactly three lines of rgb.txt without looking at them, so a file with
  two would lose its first frame. ``associations.txt`` has no header: the RGB-D ``LoadImages`` of
  ORB-SLAM reads every non-empty line as data.
- Readers skip blank lines and lines starting with ``#`` and accept commas as separators (associate.py).
- Poses are **camera-to-world** (``T_world_cam``: the optical centre and orientation of the colour camera
  in the world); quaternions are (qx, qy, qz, qw), Hamilton, scalar last (scipy's order), written with
  qw >= 0.
- Timestamps are seconds, written with 6 decimals; pose numbers in full precision (``repr``).

Beside these, the files our export adds for SLAM systems (module functions): ``intrinsics.txt``,
an ORB-SLAM3 settings YAML (:func:`orbslam3_settings`) and an Open3D reconstruction-system config and
camera JSON (:func:`open3d_config`, :func:`open3d_intrinsic`). Folder names as gradslam's ``TUM`` loader
demands them: :func:`gradslam_name`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from dataformat.atomic import atomic_write_text

__all__ = [
    "ASSOCIATIONS_TXT",
    "DEPTH_DIR",
    "DEPTH_SCALE",
    "DEPTH_TXT",
    "GROUNDTRUTH_TXT",
    "INTRINSICS_TXT",
    "RGB_DIR",
    "RGB_TXT",
    "association_lines",
    "write_associations",
    "write_list",
    "image_name",
    "GRADSLAM_CAMERA",
    "HEADER_LINES",
    "MAX_DEPTH_M",
    "depth_cutoff",
    "depth_to_png16",
    "gradslam_name",
    "header",
    "matrix_to_quaternion",
    "open3d_config",
    "open3d_intrinsic",
    "orbslam3_settings",
    "pose_lines",
    "quaternion_to_matrix",
    "read_intrinsics",
    "read_list",
    "read_trajectory",
    "write_intrinsics",
    "write_trajectory",
]

RGB_TXT = "rgb.txt"
"""The colour images, "timestamp filename" per line."""
DEPTH_TXT = "depth.txt"
"""The depth maps, "timestamp filename" per line."""
ASSOCIATIONS_TXT = "associations.txt"
"""Registered pairs, "t rgb/… t depth/…" per line, no header (:func:`association_lines`)."""
GROUNDTRUTH_TXT = "groundtruth.txt"
"""The trajectory, "timestamp tx ty tz qx qy qz qw" per line (:func:`write_trajectory`)."""
INTRINSICS_TXT = "intrinsics.txt"
"""Our export's camera, "fx fy cx cy width height" (:func:`write_intrinsics`); not part of TUM's own folders."""
RGB_DIR = "rgb"
DEPTH_DIR = "depth"
"""The image folders beside the lists."""


def image_name(frame: int) -> str:
    """The PNG name of frame ``frame`` in :data:`RGB_DIR` and :data:`DEPTH_DIR`, as our export writes it.

    Example:
        >>> image_name(3), association_lines([0.5], ["000003.png"])
        ('000003.png', ['0.500000 rgb/000003.png 0.500000 depth/000003.png'])
    """
    return f"{int(frame):06d}.png"


def association_lines(timestamps, names: list[str]) -> list[str]:
    """associations.txt lines "t rgb/<name> t depth/<name>" for registered colour and depth of the same names."""
    return [f"{float(t):.6f} {RGB_DIR}/{n} {float(t):.6f} {DEPTH_DIR}/{n}" for t, n in zip(timestamps, names,
                                                                                          strict=True)]


def write_list(path: str | os.PathLike, timestamps, folder: str, names: list[str], *, title: str,
               source: str = "") -> None:
    """rgb.txt / depth.txt: three header lines (:func:`header`), then "timestamp folder/name" per frame (seconds
    with 6 decimals), atomically."""
    atomic_write_text(path, header(title, source, "timestamp filename")
                      + "".join(f"{float(t):.6f} {folder}/{n}\n" for t, n in zip(timestamps, names, strict=True)))


def write_associations(path: str | os.PathLike, timestamps, names: list[str]) -> None:
    """associations.txt (:func:`association_lines`, no header: ORB-SLAM reads every line as data), atomically."""
    atomic_write_text(path, "".join(line + "\n" for line in association_lines(timestamps, names)))


DEPTH_SCALE = 5000.0
"""Depth PNG units per metre (TUM RGB-D; also Open3D's ``create_from_tum_format`` and gradslam's ``TUM``)."""

MAX_DEPTH_M = 65535 / DEPTH_SCALE
"""The largest depth a 16-bit PNG holds at :data:`DEPTH_SCALE`: 13.107 m."""

HEADER_LINES = 3
"""``#`` lines at the top of rgb.txt, depth.txt and groundtruth.txt, as in TUM's files."""

GRADSLAM_CAMERA = "0"
"""The X of ``rgbd_dataset_freiburgX_NAME`` in our folder names: 0, which names none of TUM's three cameras,
so no tool that picks a Freiburg calibration from the name (1, 2, 3) applies a wrong one."""


def header(title: str, source: str, columns: str) -> str:
    """The three ``#`` lines a TUM list opens with (with their newline), e.g. for rgb.txt::

        # color images
        # file: 'rgbd_dataset_freiburg1_xyz.bag'
        # timestamp filename

    Example:
        >>> print(header("color images", "tiny/room_0000", "timestamp filename"), end="")
        # color images
        # file: 'tiny/room_0000'
        # timestamp filename
    """
    lines = [f"# {title}", f"# file: '{source}'", f"# {columns}"]
    if any("\n" in s for s in lines):
        raise ValueError(f"header: one line each, got {lines!r}")
    return "".join(line + "\n" for line in lines)


def read_list(path: str | os.PathLike, ncols: int) -> list[list[str]]:
    """The data rows of a TUM list (``#`` lines and blank lines skipped, commas as spaces) as string fields.

    Raises:
        FileNotFoundError: no such file. ValueError: a row with fewer than ``ncols`` fields (file and line named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing")
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) < ncols:
            raise ValueError(f"{path}:{i}: expected {ncols} fields, got {len(parts)}: {line!r}")
        rows.append(parts)
    return rows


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
    q = np.rint(np.where(np.isfinite(d), d, 0.0) * DEPTH_SCALE)
    cut = ~np.isfinite(d) | (q > np.iinfo(np.uint16).max)
    q[cut | (q < 0)] = 0
    return q.astype(np.uint16), int(np.count_nonzero(cut & ~(d == 0)))


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) in TUM's order (qx, qy, qz, qw); normalised first.

    Example:
        >>> quaternion_to_matrix(np.array([0.0, 0.0, 1.0, 0.0])).round(12).tolist()  # half-turn about z
        [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) as (qx, qy, qz, qw) with qw >= 0 from rotation matrices (..., 3, 3).

    Shepperd's method: take the largest of 1 + tr, 1 + 2R₀₀ − tr, … under the square root (no cancellation).

    Example:
        >>> matrix_to_quaternion(np.eye(3)).tolist()
        [0.0, 0.0, 0.0, 1.0]
    """
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R, axis1=-2, axis2=-1)
    cand = np.stack([1 + tr, 1 + 2 * R[..., 0, 0] - tr, 1 + 2 * R[..., 1, 1] - tr, 1 + 2 * R[..., 2, 2] - tr], -1)
    k = np.argmax(cand, -1)
    s = np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 1e-300))  # = 2·|component|
    d = lambda i, j: R[..., i, j] - R[..., j, i]
    a = lambda i, j: R[..., i, j] + R[..., j, i]
    q = np.where(k[..., None] == 0, np.stack([d(2, 1), d(0, 2), d(1, 0), s * s], -1),
        np.where(k[..., None] == 1, np.stack([s * s, a(0, 1), a(0, 2), d(2, 1)], -1),
        np.where(k[..., None] == 2, np.stack([a(0, 1), s * s, a(1, 2), d(0, 2)], -1),
                 np.stack([a(0, 2), a(1, 2), s * s, d(1, 0)], -1))))  # noqa: E128
    q = q / (2 * s[..., None])
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def pose_lines(timestamps: np.ndarray, T_world_cam: np.ndarray) -> list[str]:
    """Trajectory lines "timestamp tx ty tz qx qy qz qw" for (N,) seconds and (N, 4, 4) camera-to-world poses.

    Example:
        >>> pose_lines(np.array([0.5]), np.eye(4)[None])
        ['0.500000 0.0 0.0 0.0 0.0 0.0 0.0 1.0']
    """
    T = np.asarray(T_world_cam, dtype=np.float64)
    ts = np.asarray(timestamps, dtype=np.float64).reshape(-1)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(ts) != len(T):
        raise ValueError(f"T_world_cam: expected ({len(ts)}, 4, 4) matching the timestamps, got {T.shape}")
    q = matrix_to_quaternion(T[:, :3, :3])  # (N, 4)
    return [" ".join([f"{t:.6f}"] + [repr(float(v)) for v in (*T[i, :3, 3], *q[i])]) for i, t in enumerate(ts)]


def write_trajectory(path: str | os.PathLike, timestamps, T_world_cam, *, title: str = "trajectory",
                     source: str = "") -> None:
    """Write a TUM trajectory (three header lines, then :func:`pose_lines`) atomically.

    Args:
        timestamps: (N,) seconds.
        T_world_cam: (N, 4, 4) camera-to-world poses (array-like).
        title, source: the first two header lines (``# <title>``, ``# file: '<source>'``).
    """
    text = header(title, source, "timestamp tx ty tz qx qy qz qw") + "".join(
        line + "\n" for line in pose_lines(np.asarray(timestamps), np.asarray(T_world_cam)))
    atomic_write_text(path, text)


def read_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read "timestamp tx ty tz qx qy qz qw" lines: timestamps (N,) and T_world_cam (N, 4, 4), float64."""
    rows = np.array([[float(v) for v in r[:8]] for r in read_list(path, 8)], dtype=np.float64)
    if rows.size == 0:
        raise ValueError(f"{path}: no poses")
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = quaternion_to_matrix(rows[:, 4:8])
    T[:, :3, 3] = rows[:, 1:4]
    return rows[:, 0], T


def write_intrinsics(path: str | os.PathLike, K: np.ndarray, width: int, height: int) -> None:
    """``intrinsics.txt``: one ``#`` line, then "fx fy cx cy width height" (pixels, OpenCV pixel centres)."""
    K = np.asarray(K, dtype=np.float64)
    atomic_write_text(path, "# fx fy cx cy width height (pixels, OpenCV: pixel (col, row) centred at (col, row))\n"
                      + " ".join(repr(float(v)) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
                      + f" {int(width)} {int(height)}\n")


def read_intrinsics(path: str | os.PathLike) -> tuple[np.ndarray, int, int]:
    """(K (3, 3) float64, width, height) from an ``intrinsics.txt``."""
    rows = read_list(path, 6)
    if len(rows) != 1:
        raise ValueError(f"{path}: expected one line 'fx fy cx cy width height', got {len(rows)}")
    fx, fy, cx, cy = (float(v) for v in rows[0][:4])
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), int(rows[0][4]), int(rows[0][5])


def gradslam_name(name: str) -> str:
    """The folder name gradslam's ``TUM`` loader accepts: ``rgbd_dataset_freiburg0_<name>`` (it refuses any
    sub-folder not named ``rgbd_dataset_freiburgX_NAME``; X = :data:`GRADSLAM_CAMERA`).

    Example:
        >>> gradslam_name("room_0000")
        'rgbd_dataset_freiburg0_room_0000'
    """
    return f"rgbd_dataset_freiburg{GRADSLAM_CAMERA}_{name}"


def depth_cutoff(far_m: float) -> float:
    """A depth cut-off (m) above a scene's farthest depth ``far_m``: the next 0.5 m step past it plus 0.5 m, at
    most 14 m (above :data:`MAX_DEPTH_M`, the farthest a 16-bit PNG holds, so nothing stored is ever cut).

    Example:
        >>> depth_cutoff(3.9), depth_cutoff(4.0), depth_cutoff(MAX_DEPTH_M)
        (4.5, 5.0, 14.0)
    """
    return float(min(14.0, math.floor(far_m * 2 + 1) / 2 + 0.5))


def orbslam3_settings(K: np.ndarray, width: int, height: int, fps: float) -> str:
    """An ORB-SLAM3 settings file (OpenCV FileStorage YAML, ``File.version: "1.0"``) for an RGB-D sequence.

    Holds every key ORB-SLAM3's ``Settings`` reads for an RGB-D pinhole camera, with its type (OpenCV
    FileStorage tells integers from reals: ``Camera.fps`` must be an integer, so the rate is rounded):
    ``Camera1.fx/fy/cx/cy`` (no distortion keys: the images are undistorted), ``Camera.width/height``,
    ``Camera.fps``, ``Camera.RGB: 1``, ``RGBD.DepthMapFactor: 5000.0``, ``Stereo.ThDepth`` and ``Stereo.b``
    (TUM1.yaml's: points nearer than ThDepth·b = 3.09 m are "close"), the ORB extractor and viewer settings
    of ORB-SLAM3's TUM1.yaml. The ORB-SLAM2 names of the same values (``Camera.fx`` …, ``Camera.bf``,
    ``ThDepth``, ``DepthMapFactor``) are there too, which ORB-SLAM3 ignores.
    """
    K = np.asarray(K, dtype=np.float64)
    fx, fy, cx, cy = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    b, th = 0.07732, 40.0
    num = lambda v: repr(float(v))
    lines = [
        "%YAML:1.0",
        "# ORB-SLAM3 settings for an RGB-D sequence of this folder (written by python -m generator export tum)",
        'File.version: "1.0"',
        'Camera.type: "PinHole"',
        f"Camera1.fx: {num(fx)}", f"Camera1.fy: {num(fy)}", f"Camera1.cx: {num(cx)}", f"Camera1.cy: {num(cy)}",
        f"Camera.width: {int(width)}", f"Camera.height: {int(height)}",
        f"Camera.fps: {max(1, round(fps))}",
        "Camera.RGB: 1",
        f"Stereo.ThDepth: {num(th)}", f"Stereo.b: {num(b)}",
        f"RGBD.DepthMapFactor: {num(DEPTH_SCALE)}",
        "ORBextractor.nFeatures: 1000", "ORBextractor.scaleFactor: 1.2", "ORBextractor.nLevels: 8",
        "ORBextractor.iniThFAST: 20", "ORBextractor.minThFAST: 7",
        "Viewer.KeyFrameSize: 0.05", "Viewer.KeyFrameLineWidth: 1.0", "Viewer.GraphLineWidth: 0.9",
        "Viewer.PointSize: 2.0", "Viewer.CameraSize: 0.08", "Viewer.CameraLineWidth: 3.0",
        "Viewer.ViewpointX: 0.0", "Viewer.ViewpointY: -0.7", "Viewer.ViewpointZ: -1.8", "Viewer.ViewpointF: 500.0",
        "# the same values under ORB-SLAM2's names",
        f"Camera.fx: {num(fx)}", f"Camera.fy: {num(fy)}", f"Camera.cx: {num(cx)}", f"Camera.cy: {num(cy)}",
        "Camera.k1: 0.0", "Camera.k2: 0.0", "Camera.p1: 0.0", "Camera.p2: 0.0",
        f"Camera.bf: {num(b * fx)}", f"ThDepth: {num(th)}", f"DepthMapFactor: {num(DEPTH_SCALE)}",
    ]
    return "\n".join(lines) + "\n"


def open3d_intrinsic(K: np.ndarray, width: int, height: int) -> dict:
    """The camera as ``open3d.io.read_pinhole_camera_intrinsic`` reads it: width, height and
    ``intrinsic_matrix``, K in **column-major** order (Open3D's JSON convention)."""
    K = np.asarray(K, dtype=np.float64)
    return {"width": int(width), "height": int(height),
            "intrinsic_matrix": [float(v) for v in K.T.reshape(-1)]}


def open3d_config(path_dataset: str, path_intrinsic: str, depth_max: float, name: str) -> dict:
    """A config of Open3D's reconstruction system (``examples/python/reconstruction_system``,
    ``run_system.py --config``) for one sequence.

    Holds its folder (rgb/ and depth/ are found by name; relative paths are relative to where the system
    runs), the camera JSON, ``depth_scale`` 5000 and ``depth_max``: the cut-off, which must lie above the
    scene's farthest depth (:func:`depth_cutoff`). Open3D's TUM reader ``create_from_tum_format`` cuts at
    4 m and the config's default is 3 m, which would drop a room's far walls. The other keys are the
    system's defaults (``initialize_config``), but single-threaded.
    """
    return {
        "name": name,
        "path_dataset": path_dataset,
        "path_intrinsic": path_intrinsic,
        "depth_scale": DEPTH_SCALE,
        "depth_max": float(depth_max),
        "depth_min": 0.05,
        "depth_map_type": "redwood",
        "n_frames_per_fragment": 100,
        "n_keyframes_per_n_frame": 5,
        "voxel_size": 0.05,
        "depth_diff_max": 0.07,
        "preference_loop_closure_odometry": 0.1,
        "preference_loop_closure_registration": 5.0,
        "tsdf_cubic_size": 3.0,
        "icp_method": "color",
        "global_registration": "ransac",
        "python_multi_threading": False,
    }
