"""Exports: the fused map as PLY (Open3D reads it back) and trajectories in TUM format.

PLY layout (binary little-endian, one vertex element): ``x y z`` (float32, world frame, metres),
``nx ny nz`` (float32), ``red green blue`` (uchar: colour clipped to [0, 1] × 255, as stored — linear for our
data), ``confidence``, ``radius`` (metres), ``first_seen`` (frame index) and one float32 property per
feature channel named ``<feature>_<c>`` (e.g. ``embedding_0`` …). ``open3d.io.read_point_cloud`` reads
points, normals and colours; ``open3d.t.io.read_point_cloud`` also reads every other property.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from dataformat.atomic import atomic_path
from method.io.tum import read_tum_trajectory, write_tum_trajectory
from method.structures.pointclouds import Pointclouds

__all__ = ["save_ply", "save_trajectory_tum", "load_trajectory_tum"]


def save_ply(path: str | os.PathLike, pointclouds: Pointclouds, i: int = 0) -> list[str]:
    """Write cloud ``i`` of ``pointclouds`` to a binary PLY, atomically.

    Returns:
        The property names written, in order.
    """
    path = Path(path)
    n0 = int(pointclouds.cloud_to_packed_first_idx()[i])
    n = int(pointclouds.num_points_per_pointcloud()[i])
    sl = slice(n0, n0 + n)
    get = lambda x: x[sl].detach().cpu().double().numpy()  # noqa: E731
    cols: list[tuple[str, str, np.ndarray]] = []
    for k, name in enumerate("xyz"):
        cols.append((name, "f4", get(pointclouds.points_packed)[:, k]))
    if pointclouds.normals_packed is not None:
        for k, name in enumerate(("nx", "ny", "nz")):
            cols.append((name, "f4", get(pointclouds.normals_packed)[:, k]))
    if pointclouds.colors_packed is not None:
        rgb = np.round(np.clip(get(pointclouds.colors_packed), 0.0, 1.0) * 255.0)
        for k, name in enumerate(("red", "green", "blue")):
            cols.append((name, "u1", rgb[:, k]))
    for name in ("confidence", "radius", "first_seen"):
        x = pointclouds.attribute_packed(name)
        if x is not None:
            cols.append((name, "f4", get(x)))
    for fname in pointclouds.feature_names:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", fname):
            raise ValueError(f"feature {fname!r}: PLY property names need letters, digits and _ only")
        f = get(pointclouds.feature_packed(fname))
        for c in range(f.shape[1]):
            cols.append((f"{fname}_{c}", "f4", f[:, c]))
    rec = np.empty(n, dtype=[(c[0], "<" + c[1]) for c in cols])
    for name, _, x in cols:
        rec[name] = x
    ply_type = {"f4": "float", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += [f"property {ply_type[t]} {name}" for name, t, _ in cols]
    header.append("end_header")
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(rec.tobytes())
    return [c[0] for c in cols]


def save_trajectory_tum(path: str | os.PathLike, T_world_cam, timestamps=None) -> None:
    """Write camera-to-world poses (N, 4, 4) as "timestamp tx ty tz qx qy qz qw" (default timestamps 0..N−1)."""
    N = len(T_world_cam)
    write_tum_trajectory(path, np.arange(N, dtype=np.float64) if timestamps is None else timestamps, T_world_cam)


def load_trajectory_tum(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM trajectory: (timestamps (N,), T_world_cam (N, 4, 4)), float64."""
    return read_tum_trajectory(path)
