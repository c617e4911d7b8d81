"""export tum: read back through the project's own TUM loader (method.io.tum.load_tum), OpenImageIO, Open3D's
readers (its TUM reader, and the reconstruction system's config and camera files), gradslam's ``TUM`` loader
(in its own venv, bench/protocol/gradslam_env.sh; skipped where that is not built) and ORB-SLAM3's rules
(its ``LoadImages`` of the TUM examples and the keys and types its ``Settings`` reads), reimplemented here
from its source because a run needs a vocabulary fetched from outside the package registries.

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
from dataformat.seal import SEAL_KEY, seal
from generator.export import ExportError, export_tum
from method.io.tum import load_tum

REPO = Path(__file__).resolve().parents[3]


def srgb_reference(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1: 12.92·x below 0.0031308, else 1.055·x^(1/2.4) − 0.055; clipped to [0, 1], 8 bits."""
    x = np.clip(linear.astype(np.float64), 0, 1)
    return np.round(np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055) * 255).astype(np.uint8)


def read_png_oiio(path: Path) -> tuple[np.ndarray, str]:
    buf = oiio.ImageBuf(str(path))
    return buf.get_pixels(buf.spec().format), str(buf.spec().format)


def check_scene(root: Path, folder: Path, sid: str, fps: float) -> None:
    records = sorted((r for r in latest_records(read_manifest(root / "manifest.jsonl", strict=True)).values()
                      if r.scene_id == sid), key=lambda r: r.frame)
    cams = read_cameras(root / "scenes" / sid / "cameras.json")
    fx, fy, cx, cy, w, h = np.loadtxt(folder / "intrinsics.txt")
    assert (fx, fy, cx, cy) == (cams.K[0, 0], cams.K[1, 1], cams.K[0, 2], cams.K[1, 2]) and (w, h) == (cams.width,
                                                                                                       cams.height)
    seq = load_tum(folder, intrinsics=(fx, fy, cx, cy), max_dt=0.1 / fps, dtype=torch.float64)
    assert len(seq.files) == len(records)
    assert np.allclose(seq.timestamps, [r.frame / fps for r in records], atol=1e-6)
    frames = [r.frame for r in records]
    assert np.allclose(seq.T_world_cam.numpy(), cams.T_world_cam[frames], atol=1e-9)
    assert np.array_equal(seq.K.numpy(), cams.K)
    for i, r in enumerate(records):
        ch = read_exr(root / r.file)
        depth = ch["depth.Z"].astype(np.float64)
        got = seq.rgbd.depth[0, i, ..., 0].numpy()
        fits = (depth > 0) & (np.rint(depth * 5000) <= 65535)  # 16 bits after rounding: d < 13.1071 m
        assert np.all(np.abs(got[fits] - depth[fits]) <= 0.5 / 5000 + 1e-12)  # rounding to 1/5000 m
        assert np.all(got[~fits] == 0)
        rgb = np.stack([ch[c] for c in "RGB"], -1)
        assert np.array_equal(np.rint(seq.rgbd.rgb[0, i].numpy() * 255).astype(np.uint8), srgb_reference(rgb))
        png, fmt = read_png_oiio(folder / "depth" / f"{r.frame:06d}.png")
        assert fmt == "uint16" and png.shape[-1] == 1
        png, fmt = read_png_oiio(folder / "rgb" / f"{r.frame:06d}.png")
        assert fmt == "uint8" and png.shape[-1] == 3


def test_round_trip_through_load_tum(tmp_path):
    root = make_dataset(tmp_path / "hand")
    res = export_tum(root, tmp_path / "tum", progress=False)
    out = tmp_path / "tum"
    assert sorted(p.name for p in out.iterdir()) == ["export.json", "room_0000", "room_0001"]  # no flat
    assert sorted(p.name for p in (out / "room_0000").iterdir()) == [
        "associations.txt", "depth", "depth.txt", "groundtruth.txt", "intrinsics.txt", "open3d_config.json",
        "open3d_intrinsic.json", "orbslam3.yaml", "rgb", "rgb.txt"]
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
    info = json.loads((root / "dataset.json").read_text())
    info.pop(SEAL_KEY, None)
    seal(root, info)  # as a build would have sealed it: the export reads the rate it states
    with pytest.raises(ExportError, match=r"room_0001/scene.json: camera.path_rate_hz = 0: expected a frame rate > 0"):
        export_tum(root, tmp_path / "t", progress=False)
    assert not (tmp_path / "t").exists()


@pytest.mark.blender
@pytest.mark.slow
def test_tiny_dataset_round_trip(tiny_dataset, tmp_path):
    res = subprocess.run([sys.executable, "-m", "generator", "export", "tum", str(tiny_dataset), "--out",
                          str(tmp_path / "tum"), "--no-progress"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    rooms = sorted({r.scene_id for r in read_manifest(tiny_dataset / "manifest.jsonl") if r.family == "room"})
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


# -- ready for SLAM systems ---------------------------------------------------------------------------------------

def _exported(tmp_path, **kwargs) -> tuple[Path, Path]:
    root = make_dataset(tmp_path / "hand")
    export_tum(root, tmp_path / "tum", progress=False, **kwargs)
    return root, tmp_path / "tum"


def test_lists_open_with_three_header_lines_as_tums_own(tmp_path):
    """TUM's rgb.txt/depth.txt/groundtruth.txt open with three '#' lines (e.g. "# color images", "# file: '…bag'",
    "# timestamp filename"); associations.txt (associate.py's output) has none."""
    _, out = _exported(tmp_path)
    for name, last in (("rgb.txt", "# timestamp filename"), ("depth.txt", "# timestamp filename"),
                       ("groundtruth.txt", "# timestamp tx ty tz qx qy qz qw")):
        lines = (out / "room_0000" / name).read_text().splitlines()
        assert [s.startswith("#") for s in lines[:4]] == [True, True, True, False], name
        assert lines[1] == "# file: 'hand/room_0000'" and lines[2] == last
        assert all(not s.startswith("#") for s in lines[3:]) and len(lines) == 3 + 3
    assert not any(s.startswith("#") for s in (out / "room_0000" / "associations.txt").read_text().splitlines())


def _orbslam_mono_load_images(path: Path) -> tuple[list[float], list[str]]:
    """ORB-SLAM3 Examples/Monocular/mono_tum.cc LoadImages: getline three times (the header, unread), then per
    non-empty line ``ss >> t >> sRGB``."""
    lines = path.read_text().split("\n")[3:]
    rows = [s.split() for s in lines if s]
    return [float(r[0]) for r in rows], [r[1] for r in rows]


def _orbslam_rgbd_load_images(path: Path) -> tuple[list[float], list[str], list[str]]:
    """ORB-SLAM3 Examples/RGB-D/rgbd_tum.cc LoadImages: every non-empty line of associations.txt is
    ``t rgb t depth`` (no line skipped, so a header line would become a frame)."""
    rows = [s.split() for s in path.read_text().split("\n") if s]
    return [float(r[0]) for r in rows], [r[1] for r in rows], [r[3] for r in rows]


# ORB-SLAM3 src/Settings.cc, RGB-D pinhole camera with the viewer: each key and how it is read. readParameter<int>
# demands an integer node (OpenCV YAML: digits only), <float> an integer or a real, <string> a quoted string.
ORBSLAM3_KEYS = {
    "File.version": "string", "Camera.type": "string",
    **{f"Camera1.{k}": "float" for k in ("fx", "fy", "cx", "cy")},
    "Camera.width": "int", "Camera.height": "int", "Camera.fps": "int", "Camera.RGB": "int",
    "RGBD.DepthMapFactor": "float", "Stereo.ThDepth": "float", "Stereo.b": "float",
    "ORBextractor.nFeatures": "int", "ORBextractor.scaleFactor": "float", "ORBextractor.nLevels": "int",
    "ORBextractor.iniThFAST": "int", "ORBextractor.minThFAST": "int",
    **{f"Viewer.{k}": "float" for k in ("KeyFrameSize", "KeyFrameLineWidth", "GraphLineWidth", "PointSize",
                                        "CameraSize", "CameraLineWidth", "ViewpointX", "ViewpointY", "ViewpointZ",
                                        "ViewpointF")},
}


def _opencv_yaml(path: Path) -> dict[str, tuple[str, object]]:
    """{key: (type, value)} of a flat OpenCV FileStorage YAML, typed as OpenCV types its scalars."""
    import re

    text = path.read_text()
    assert text.startswith("%YAML:1.0\n")  # FileStorage's header
    out = {}
    for line in text.splitlines()[1:]:
        line = line.split("#", 1)[0].strip() if not line.lstrip().startswith('"') else line
        if not line:
            continue
        key, value = (s.strip() for s in line.split(":", 1))
        assert key not in out, f"{key} twice"
        if re.fullmatch(r'"[^"]*"', value):
            out[key] = ("string", value[1:-1])
        elif re.fullmatch(r"[-+]?\d+", value):
            out[key] = ("int", int(value))
        else:
            out[key] = ("float", float(value))
    return out


def test_orbslam3_reads_every_frame_and_its_settings(tmp_path):
    root, out = _exported(tmp_path)
    for sid, fps in (("room_0000", 30), ("room_0001", 15)):
        folder = out / sid
        records = sorted((r for r in read_manifest(root / "manifest.jsonl") if r.scene_id == sid),
                         key=lambda r: r.frame)
        want = [f"{r.frame:06d}.png" for r in records]
        t, rgb = _orbslam_mono_load_images(folder / "rgb.txt")
        assert rgb == [f"rgb/{n}" for n in want] and t[0] == 0.0  # frame 0 is not eaten by the header skip
        t2, rgb2, depth = _orbslam_rgbd_load_images(folder / "associations.txt")
        assert (t2, rgb2, depth) == (t, rgb, [f"depth/{n}" for n in want])
        assert all((folder / f).is_file() for f in rgb + depth)  # argv[3] + "/" + file
        settings = _opencv_yaml(folder / "orbslam3.yaml")
        for key, kind in ORBSLAM3_KEYS.items():
            assert key in settings, key
            assert settings[key][0] == kind or (kind == "float" and settings[key][0] == "int"), key
        assert "Camera1.k1" not in settings  # present, it would demand k2, p1, p2 and undistort
        K = read_cameras(root / "scenes" / sid / "cameras.json").K
        got = {k: settings[f"Camera1.{k}"][1] for k in ("fx", "fy", "cx", "cy")}
        assert got == {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
        assert settings["File.version"][1] == "1.0" and settings["Camera.type"][1] == "PinHole"
        assert (settings["Camera.width"][1], settings["Camera.height"][1]) == (8, 6)
        assert settings["Camera.fps"][1] == fps and settings["Camera.RGB"][1] == 1  # our PNGs are RGB
        assert settings["RGBD.DepthMapFactor"][1] == 5000.0 == settings["DepthMapFactor"][1]
        # Tracking: imDepth.convertTo(CV_32F, 1 / DepthMapFactor) gives metres
        z = read_exr(root / records[0].file)["depth.Z"]
        png, _ = read_png_oiio(folder / depth[0])
        fits = (z > 0) & (z < 13.107)
        assert np.abs(png[..., 0][fits] / settings["RGBD.DepthMapFactor"][1] - z[fits]).max() <= 1e-4 + 1e-7


def test_open3d_reads_the_sequence_with_its_config(tmp_path):
    """The reconstruction system's files, read as it reads them: the config (json.load), the camera
    (open3d.io.read_pinhole_camera_intrinsic), the colour and depth folders (rgb/, depth/, sorted) and each pair
    through create_from_color_and_depth(depth_scale, depth_trunc=depth_max): nothing the EXR has is cut. Open3D's
    TUM reader (create_from_tum_format: 5000 per metre, cut at 4 m) gives the same depth up to 4 m."""
    o3d = pytest.importorskip("open3d")
    root, out = _exported(tmp_path)
    for sid in ("room_0000", "room_0001"):
        folder = out / sid
        config = json.loads((folder / "open3d_config.json").read_text())
        assert config["depth_scale"] == 5000.0 and config["path_dataset"] == "."
        intr = o3d.io.read_pinhole_camera_intrinsic(str(folder / config["path_dataset"] / config["path_intrinsic"]))
        cams = read_cameras(root / "scenes" / sid / "cameras.json")
        assert np.array_equal(np.asarray(intr.intrinsic_matrix), cams.K)
        assert (intr.width, intr.height) == (cams.width, cams.height)
        colors = sorted((folder / "rgb").glob("*.png"))
        depths = sorted((folder / "depth").glob("*.png"))
        assert [p.name for p in colors] == [p.name for p in depths] == [f"{f:06d}.png" for f in range(len(colors))]
        far = 0.0
        for f, (c, d) in enumerate(zip(colors, depths)):
            z = read_exr(root / "scenes" / sid / "frames" / f"{f:06d}.exr")["depth.Z"].astype(np.float64)
            stored = (z > 0) & (np.rint(z * 5000) <= 65535)
            far = max(far, z[stored].max())
            rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
                o3d.io.read_image(str(c)), o3d.io.read_image(str(d)), depth_scale=config["depth_scale"],
                depth_trunc=config["depth_max"], convert_rgb_to_intensity=False)
            got = np.asarray(rgbd.depth)
            assert np.all((got > 0) == stored) and np.abs(got[stored] - z[stored]).max() <= 1e-4 + 1e-6
            tum = np.asarray(o3d.geometry.RGBDImage.create_from_tum_format(
                o3d.io.read_image(str(c)), o3d.io.read_image(str(d)), False).depth)
            near = stored & (z <= 3.999)
            assert np.all((tum > 0) == near) and np.abs(tum[near] - z[near]).max() <= 1e-4 + 1e-6
        assert far < config["depth_max"] and far > 4.0  # the 4 m cut of the TUM reader would lose pixels here


def test_gradslam_names_and_loader(tmp_path):
    """names="gradslam": folders rgbd_dataset_freiburg0_<id>, which gradslam.datasets.TUM reads (run in its own
    venv): colours, depths and poses (relative to the sequence's first, as gradslam returns them) equal ours."""
    root, out = _exported(tmp_path, names="gradslam")
    assert sorted(p.name for p in out.iterdir()) == ["export.json", "rgbd_dataset_freiburg0_room_0000",
                                                     "rgbd_dataset_freiburg0_room_0001"]
    seq = load_tum(out / "rgbd_dataset_freiburg0_room_0000", dtype=torch.float64)  # K from intrinsics.txt, not fr1
    cams = read_cameras(root / "scenes" / "room_0000" / "cameras.json")
    assert np.array_equal(seq.K.numpy(), cams.K)
    py = REPO / "results" / ".baselines" / "gradslam-venv" / "bin" / "python"
    if not py.exists() or subprocess.run([str(py), "-c", "import gradslam"], capture_output=True).returncode:
        pytest.skip(f"gradslam not built at {py} (bash bench/protocol/gradslam_env.sh)")
    script = (
        "import sys, numpy as np\n"
        "from gradslam.datasets import TUM\n"
        "base, seq, n, H, W, dst = sys.argv[1:]\n"
        "ds = TUM(base, sequences=(seq,), seqlen=int(n), height=int(H), width=int(W))\n"
        "color, depth, intr, pose, transform, names, ts = ds[0]\n"
        "np.savez(dst, color=color.numpy(), depth=depth.numpy(), pose=pose.numpy(), n=len(ds))\n")
    for sid, n in (("room_0000", 3), ("room_0001", 2)):
        name = f"rgbd_dataset_freiburg0_{sid}"
        dst = tmp_path / f"{sid}.npz"
        res = subprocess.run([str(py), "-c", script, str(out), name, str(n), "6", "8", str(dst)], capture_output=True,
                             text=True)
        assert res.returncode == 0, res.stderr[-2000:]
        got = np.load(dst)
        assert int(got["n"]) == 1  # one sequence of all n frames: every frame associated
        T = read_cameras(root / "scenes" / sid / "cameras.json").T_world_cam
        rel = np.linalg.inv(T[0]) @ T[:n]  # gradslam: poses relative to the first frame's
        assert np.abs(got["pose"] - rel).max() < 1e-4  # float32 quaternions
        for f in range(n):
            png, _ = read_png_oiio(out / name / "depth" / f"{f:06d}.png")
            assert np.abs(got["depth"][f, ..., 0] - png[..., 0] / 5000.0).max() < 1e-6
            rgb, _ = read_png_oiio(out / name / "rgb" / f"{f:06d}.png")
            assert np.array_equal(got["color"][f], rgb.astype(np.float32))
    # named by scene id, the loader refuses the folder
    export_tum(root, tmp_path / "plain", progress=False)
    res = subprocess.run([str(py), "-c", "import sys; from gradslam.datasets import TUM; TUM(sys.argv[1])",
                          str(tmp_path / "plain")], capture_output=True, text=True)
    assert res.returncode != 0 and "rgbd_dataset_freiburgX_NAME" in res.stderr


def test_open3d_reconstruction_system_runs_on_a_sequence(tmp_path):
    """Open3D's reconstruction system (it ships in the open3d wheel) run as a user runs it, from inside the sequence
    folder with its config: it finds rgb/ and depth/, reads the camera JSON, and estimates a pose per frame."""
    o3d = pytest.importorskip("open3d")
    _, out = _exported(tmp_path)
    system = Path(o3d.__file__).parent / "examples" / "reconstruction_system" / "run_system.py"
    if not system.is_file():
        pytest.skip(f"{system}: not in this open3d wheel")
    folder = out / "room_0000"
    res = subprocess.run([sys.executable, str(system), "--config", "open3d_config.json", "--make", "--register",
                          "--refine", "--integrate"], capture_output=True, text=True, cwd=folder, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    config = json.loads((folder / "open3d_config.json").read_text())
    assert f"depth_scale : {config['depth_scale']}" in res.stdout and f"depth_max : {config['depth_max']}" in res.stdout
    trajectory = o3d.io.read_pinhole_camera_trajectory(str(folder / "scene" / "trajectory.log"))
    assert len(trajectory.parameters) == 3  # one pose per frame of rgb/
    assert f"path_intrinsic : {config['path_intrinsic']}" in res.stdout  # make_fragments reads it (else PrimeSense)


def test_orbslam3_settings_through_opencv_filestorage(tmp_path):
    """The settings as ORB-SLAM3 opens them, with OpenCV's cv::FileStorage (cv2, in the gradslam venv where that is
    built): every key its Settings reads is there with the node type its readParameter demands."""
    py = REPO / "results" / ".baselines" / "gradslam-venv" / "bin" / "python"
    if not py.exists() or subprocess.run([str(py), "-c", "import cv2"], capture_output=True).returncode:
        pytest.skip(f"no OpenCV (cv2) at {py} (bash bench/protocol/gradslam_env.sh installs it)")
    _, out = _exported(tmp_path)
    script = ("import cv2, json, sys\n"
              "fs = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)\n"
              "assert fs.isOpened()\n"
              "out = {}\n"
              "for k in json.loads(sys.argv[2]):\n"
              "    n = fs.getNode(k)\n"
              "    out[k] = ('missing' if n.empty() else 'string' if n.isString() else 'int' if n.isInt() else\n"
              "              'float' if n.isReal() else 'other', n.string() if n.isString() else n.real())\n"
              "print(json.dumps(out))\n")
    settings = out / "room_0001" / "orbslam3.yaml"
    res = subprocess.run([str(py), "-c", script, str(settings), json.dumps(list(ORBSLAM3_KEYS))], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    got = json.loads(res.stdout)
    for key, kind in ORBSLAM3_KEYS.items():
        assert got[key][0] == kind or (kind == "float" and got[key][0] == "int"), (key, got[key])
    assert got["RGBD.DepthMapFactor"][1] == 5000.0 and got["Camera.fps"][1] == 15 and got["File.version"][1] == "1.0"
