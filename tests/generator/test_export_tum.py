"""export tum: read back through the project's own TUM loader (method.io.tum.load_tum) and OpenImageIO.

Round trip: depth within the 1/5000 m quantisation (half a step after rounding), 0 where the dataset has
none or where it does not fit 16 bits (counted); poses equal cameras.json; intrinsics equal K; colour the
IEC 61966-2-1 sRGB encoding, computed here independently.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
import torch
from export_fixtures import FAR, FAR_CUT, make_dataset

from dataformat import latest_records, read_cameras, read_exr, read_manifest
from generator.export import ExportError, export_tum
from method.io.tum import load_tum

REPO = Path(__file__).resolve().parents[2]


def srgb_reference(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1: 12.92·x below 0.0031308, else 1.055·x^(1/2.4) − 0.055; clipped to [0, 1], 8 bits."""
    x = np.clip(linear.astype(np.float64), 0, 1)
    return np.round(np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055) * 255).astype(np.uint8)


def read_png_oiio(path: Path) -> tuple[np.ndarray, str]:
    buf = oiio.ImageBuf(str(path))
    return buf.get_pixels(buf.spec().format), str(buf.spec().format)


def check_scene(root: Path, folder: Path, sid: str, fps: float) -> None:
    records = sorted((r for r in latest_records(read_manifest(root / "manifest.jsonl", strict=True)).values()
                      if r["scene_id"] == sid), key=lambda r: r["frame"])
    cams = read_cameras(root / "scenes" / sid / "cameras.json")
    fx, fy, cx, cy, w, h = np.loadtxt(folder / "intrinsics.txt")
    assert (fx, fy, cx, cy) == (cams.K[0, 0], cams.K[1, 1], cams.K[0, 2], cams.K[1, 2]) and (w, h) == (cams.width,
                                                                                                       cams.height)
    seq = load_tum(folder, intrinsics=(fx, fy, cx, cy), max_dt=0.1 / fps, dtype=torch.float64)
    assert len(seq.files) == len(records)
    assert np.allclose(seq.timestamps, [r["frame"] / fps for r in records], atol=1e-6)
    frames = [r["frame"] for r in records]
    assert np.allclose(seq.T_world_cam.numpy(), cams.T_world_cam[frames], atol=1e-9)
    assert np.array_equal(seq.K.numpy(), cams.K)
    for i, r in enumerate(records):
        ch = read_exr(root / r["file"])
        depth = ch["depth.Z"].astype(np.float64)
        got = seq.rgbd.depth[0, i, ..., 0].numpy()
        fits = (depth > 0) & (np.rint(depth * 5000) <= 65535)  # 16 bits after rounding: d < 13.1071 m
        assert np.all(np.abs(got[fits] - depth[fits]) <= 0.5 / 5000 + 1e-12)  # rounding to 1/5000 m
        assert np.all(got[~fits] == 0)
        rgb = np.stack([ch[c] for c in "RGB"], -1)
        assert np.array_equal(np.rint(seq.rgbd.rgb[0, i].numpy() * 255).astype(np.uint8), srgb_reference(rgb))
        png, fmt = read_png_oiio(folder / "depth" / f"{r['frame']:06d}.png")
        assert fmt == "uint16" and png.shape[-1] == 1
        png, fmt = read_png_oiio(folder / "rgb" / f"{r['frame']:06d}.png")
        assert fmt == "uint8" and png.shape[-1] == 3


def test_round_trip_through_load_tum(tmp_path):
    root = make_dataset(tmp_path / "hand")
    res = export_tum(root, tmp_path / "tum", progress=False)
    out = tmp_path / "tum"
    assert sorted(p.name for p in out.iterdir()) == ["export.json", "room_0000", "room_0001"]  # no flat
    assert sorted(p.name for p in (out / "room_0000").iterdir()) == [
        "associations.txt", "depth", "depth.txt", "groundtruth.txt", "intrinsics.txt", "rgb", "rgb.txt"]
    check_scene(root, out / "room_0000", "room_0000", fps=30.0)  # no path rate in scene.json: the default
    check_scene(root, out / "room_0001", "room_0001", fps=15.0)  # 30 Hz path, every 2nd pose stored
    assert res.summary["scenes"]["room_0001"]["depth_cut"] == FAR_CUT == res.summary["depth_cut"]
    png, _ = read_png_oiio(out / "room_0001" / "depth" / "000000.png")
    assert [int(png[r, c, 0]) for r, c in FAR] == [0, 65535, 0, 0]
    assoc = (out / "room_0001" / "associations.txt").read_text().split()
    assert assoc[:4] == ["0.000000", "rgb/000000.png", "0.000000", "depth/000000.png"] and assoc[4] == "0.066667"


def test_scene_selection_and_cli(tmp_path):
    root = make_dataset(tmp_path / "hand")
    res = subprocess.run([sys.executable, "-m", "generator", "export", "tum", str(root), "--out", str(tmp_path / "t"),
                          "--scene", "room_0001", "--no-progress"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (tmp_path / "t").iterdir()) == ["export.json", "room_0001"]
    assert f"{FAR_CUT} of 96 depth pixels beyond 13.107 m" in res.stdout  # the cut depths are reported
    with pytest.raises(ExportError, match=r"scene\(s\) \['flat_0000'\] are not of the family \['room'\]"):
        export_tum(root, tmp_path / "t2", scenes=["flat_0000"], progress=False)
    assert not (tmp_path / "t2").exists()


def test_bad_fps_is_named(tmp_path):
    root = make_dataset(tmp_path / "hand")
    (root / "scenes" / "room_0001" / "scene.json").write_text('{"camera": {"path_rate_hz": 0}}')
    with pytest.raises(ExportError, match=r"room_0001/scene.json: camera.path_rate_hz = 0: expected a frame rate > 0"):
        export_tum(root, tmp_path / "t", progress=False)
    assert not (tmp_path / "t").exists()


@pytest.mark.blender
@pytest.mark.slow
def test_tiny_dataset_round_trip(tiny_dataset, tmp_path):
    res = subprocess.run([sys.executable, "-m", "generator", "export", "tum", str(tiny_dataset), "--out",
                          str(tmp_path / "tum"), "--no-progress"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    rooms = sorted({r["scene_id"] for r in read_manifest(tiny_dataset / "manifest.jsonl") if r["family"] == "room"})
    assert rooms
    for sid in rooms:
        cam = json.loads((tiny_dataset / "scenes" / sid / "scene.json").read_text())["camera"]
        assert cam["path_rate_hz"] > 0 and cam["stride"] >= 1  # the handheld path's rate and the kept poses
        check_scene(tiny_dataset, tmp_path / "tum" / sid, sid, fps=cam["path_rate_hz"] / cam["stride"])


def test_open3d_reads_the_export_into_the_right_world_points(tmp_path):
    """Open3D's RGB-D path (read_image, create_from_color_and_depth at 5000 per metre, PinholeCameraIntrinsic,
    extrinsic = T_cam_world) puts each pixel where back-projecting the EXR depth with cameras.json does."""
    o3d = pytest.importorskip("open3d")
    root = make_dataset(tmp_path / "hand")
    export_tum(root, tmp_path / "tum", progress=False)
    folder = tmp_path / "tum" / "room_0000"
    fx, fy, cx, cy, w, h = np.loadtxt(folder / "intrinsics.txt")
    cams = read_cameras(root / "scenes" / "room_0000" / "cameras.json")
    for frame in range(cams.num_frames):
        color = o3d.io.read_image(str(folder / "rgb" / f"{frame:06d}.png"))
        depth = o3d.io.read_image(str(folder / "depth" / f"{frame:06d}.png"))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(color, depth, depth_scale=5000.0, depth_trunc=100.0,
                                                                  convert_rgb_to_intensity=False)
        intr = o3d.camera.PinholeCameraIntrinsic(int(w), int(h), fx, fy, cx, cy)
        pcd = o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intr, np.linalg.inv(cams.T_world_cam[frame]))
        z = read_exr(root / "scenes" / "room_0000" / "frames" / f"{frame:06d}.exr")["depth.Z"].astype(np.float64)
        row, col = np.nonzero(z > 0)  # Open3D walks rows then columns, skipping zero depth
        d = z[row, col]
        p_cam = np.stack([(col - cx) / fx * d, (row - cy) / fy * d, d], -1)
        T = cams.T_world_cam[frame]
        want = p_cam @ T[:3, :3].T + T[:3, 3]
        got = np.asarray(pcd.points)
        assert got.shape == want.shape
        # depth rounded to 1/5000 m (|dz| <= 1e-4 m) moves a point along its ray by |dz|·|p_cam|/z, and
        # |p_cam|/z <= sqrt(1 + (4/9)² + (3/9.5)²) = 1.14 at the image corners: 1.14e-4 m, plus Open3D's float32
        assert np.abs(got - want).max() < 1.5e-4
