"""Real specs (make_scene_spec) rendered by the worker process: files, geometry, materials, determinism.

Independent references only: K from the lens formula written here, poses from the spec, rays and
back-projection written here, part frames from the spec, material values from generator.svbrdf.materials'
numpy evaluation (constant materials) or the library's maps looked up through UVs computed from the
backend's contract (library surfaces: tests/generator/surface_uv.py; not from the node graph or the meshes), both
OpenEXR and OpenImageIO for reading.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dataformat.exr import read_exr
from generator.definition import definition_from_dict
from generator.sampling import make_scene_spec
from generator.svbrdf.materials import evaluate_material

pytestmark = [
    pytest.mark.blender,
    pytest.mark.slow,  # worker processes: ~1–2 s each on 2 idle cores, more on a shared machine
    pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed"),
]
REPO = Path(__file__).resolve().parents[3]
W, H, FRAMES = 64, 48, 3
CHANNELS = {  # DESIGN.md, written out here rather than imported from the worker
    "rgb": ["R", "G", "B"],
    "depth": ["depth.Z"],
    "normal": ["normal.X", "normal.Y", "normal.Z"],
    "diffuse": ["diffuse.R", "diffuse.G", "diffuse.B"],
    "specular": ["specular.R", "specular.G", "specular.B"],
    "roughness": ["roughness.Y"],
    "ior": ["ior.Y"],
    "emitter": ["emitter.Y"],
    "instance": ["instance.Y"],
}
DEFINITION = {
    "name": "blender_test",
    "seed": 5,
    "render": {"width": W, "height": H, "samples": 4, "denoise": True, "max_bounces": 2, "label_samples": 1},
    "rooms": {"count": 2, "frames": FRAMES, "objects": [4, 8]},
    "flat": {"count": 16, "resolution": 48},
}


def run_worker(scene_dir: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "generator.pipeline.worker", str(scene_dir), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def frame_lines(proc) -> list[dict]:
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    assert all(line.startswith("FRAME {") for line in lines), "stdout must hold only FRAME lines: " + proc.stdout[:500]
    return [json.loads(line[len("FRAME ") :]) for line in lines]


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """Room 0 of DEFINITION rendered twice by two processes (all frames; then frame 0 again)."""
    spec = make_scene_spec(definition_from_dict(DEFINITION), "room", 0)
    dirs = []
    for name, args in (("a", ()), ("b", ("--frames", "0"))):
        d = tmp_path_factory.mktemp(f"room_{name}")
        (d / "scene.json").write_text(spec.to_json())
        dirs.append((d, frame_lines(run_worker(d, *args))))
    return spec, dirs


def load(d: Path, frame: int):
    cams = json.loads((d / "cameras.json").read_text())
    return read_exr(d / "frames" / f"{frame:06d}.exr"), np.array(cams["K"]), np.array(cams["T_world_cam"][frame])


def backproject(depth, K, T_world_cam):
    """points_world (H, W, 3) of the pixel centres (col, row) at z-depth ``depth`` (H, W)."""
    v, u = np.mgrid[0 : depth.shape[0], 0 : depth.shape[1]].astype(np.float64)
    z = depth.astype(np.float64)
    p_cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    return p_cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]


def project(points_world, K, T_world_cam):
    """Pixel coordinates (..., 2) and z-depth (...) of world points in a camera."""
    p = (points_world - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]  # R^T (p - t)
    return np.stack([K[0, 0] * p[..., 0] / p[..., 2] + K[0, 2], K[1, 1] * p[..., 1] / p[..., 2] + K[1, 2]], -1), p[
        ..., 2
    ]


def interior(instance, r=1):
    pad = np.pad(instance, r, mode="edge")
    same = np.ones(instance.shape, bool)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            same &= pad[dy : dy + instance.shape[0], dx : dx + instance.shape[1]] == instance
    return same


# ------------------------------------------------------------------------------------------------ files
def test_files_channels_cameras(room):
    spec, [(d, lines), (_, lines_b)] = room
    assert [ln["frame"] for ln in lines] == list(range(FRAMES)) and [ln["frame"] for ln in lines_b] == [0]
    expected = sorted(c for p in spec.passes for c in CHANNELS[p])
    for ln in lines:
        assert ln["file"] == f"frames/{ln['frame']:06d}.exr" and ln["passes"] == list(spec.passes)
        assert set(ln["seconds"]) == {"build", "beauty", "labels", "write"}
        assert sorted(read_exr(d / ln["file"])) == expected
        assert (d / "preview" / f"{ln['frame']:06d}.png").is_file()
    cams = json.loads((d / "cameras.json").read_text())
    f = spec.camera.lens_mm / spec.camera.sensor_width_mm * W  # horizontal sensor fit, square pixels
    assert np.allclose(cams["K"], [[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1]], rtol=1e-12)
    assert (cams["width"], cams["height"]) == (W, H)
    assert np.array_equal(np.array(cams["T_world_cam"]), np.array(spec.camera.T_world_cam))
    assert not list(d.rglob("*.tmp*")) and not list(d.glob(".render_*")), "temporary files left behind"


def test_exr_readers_agree(room):
    """The same pixels through OpenEXR (dataformat.exr) and OpenImageIO 3.0; single part, 32-bit float."""
    import OpenImageIO as oiio

    _, [(d, _), _] = room
    path = d / "frames" / "000001.exr"
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")  # (H, W, C)
        assert inp.seek_subimage(1, 0) is False  # one part
    finally:
        inp.close()
    assert (spec.width, spec.height) == (W, H)
    formats = {str(f) for f in spec.channelformats} or {str(spec.format)}  # per-channel list empty: all alike
    assert formats == {"float"}, formats
    ours = read_exr(path)
    assert sorted(spec.channelnames) == sorted(ours)
    for i, name in enumerate(spec.channelnames):
        assert np.array_equal(pixels[..., i], ours[name]), name


def test_worker_errors(tmp_path):
    proc = run_worker(tmp_path)  # no scene.json
    assert proc.returncode != 0 and "scene.json" in proc.stderr
    (tmp_path / "scene.json").write_text('{"family": "room"}')
    proc = run_worker(tmp_path)
    assert proc.returncode != 0 and "is missing" in proc.stderr, proc.stderr
    (tmp_path / "scene.json").write_text(make_scene_spec(definition_from_dict(DEFINITION), "room", 1).to_json())
    proc = run_worker(tmp_path, "--frames", "0", str(FRAMES))
    assert proc.returncode != 0 and "--frames" in proc.stderr and "out of range" in proc.stderr, proc.stderr
    assert not (tmp_path / "frames").exists()


def test_gpu_request(tmp_path):
    """``--device gpu`` renders the same maps: on a GPU when Cycles finds one (labels within 1e-4 of the CPU's;
    not yet measured on a GPU), else on the CPU after a warning (labels bit-identical to ``--device cpu``).
    Swatch 2: a library material, looked up with Closest interpolation at the texel centres."""
    spec = make_scene_spec(definition_from_dict(DEFINITION), "flat", 2)
    maps = {}
    for device in ("cpu", "gpu"):
        d = tmp_path / device
        d.mkdir()
        (d / "scene.json").write_text(spec.to_json())
        proc = run_worker(d, "--device", device)
        (line,) = frame_lines(proc)
        assert line["frame"] == 0
        maps[device] = read_exr(d / "frames" / "000000.exr")
        fell_back = "no GPU" in proc.stderr
        assert not (device == "cpu" and fell_back)
    if shutil.which("nvidia-smi") is None:  # no NVIDIA driver here: the fallback must be announced
        assert fell_back, proc.stderr[-2000:]
    assert sorted(maps["cpu"]) == sorted(maps["gpu"])
    for name, cpu in maps["cpu"].items():
        if fell_back:
            assert np.array_equal(maps["gpu"][name], cpu), name
        else:
            assert np.abs(maps["gpu"][name] - cpu).max() < 1e-4, name
    print("no GPU: fell back to the CPU with a warning" if fell_back else "rendered on a GPU")


# ------------------------------------------------------------------------------------------------ geometry
def shell_planes(spec):
    """{instance: (axis, coordinate, inward sign)} of the interior faces of floor, ceiling and walls, from the
    room size and each wall's parts (a wall's thin horizontal axis and the side of the room it lies on)."""
    size = np.array(spec.room.size)
    planes = {}
    for o in spec.objects:
        if o.category == "floor":
            planes[o.instance] = (2, 0.0, 1.0)
        elif o.category == "ceiling":
            planes[o.instance] = (2, size[2], -1.0)
        elif o.category == "wall":
            centres = np.array([np.array(p.T_world_part)[:3, 3] for p in o.parts])
            dims = np.array([p.dims for p in o.parts])
            (a,) = [ax for ax in (0, 1) if np.allclose(dims[:, ax], spec.room.wall_thickness)]  # thin axis
            side = np.sign(centres[0, a])
            planes[o.instance] = (a, side * size[a] / 2, -side)
    return planes


def test_shell_pixels_on_room_planes(room):
    """Back-projected depth puts floor, ceiling and wall pixels on their planes within 1 mm, with the normal
    pass around the plane's normal: the shell's library materials tilt the shading normal by their relief (normal
    maps), so every normal lies within 60 deg of the plane's and their mean within 0.05 of it. Walls see a wrong
    cx (a shift along the horizontal camera x axis, to which the floor is blind): with cx = W/2 instead of
    W/2 − 0.5 they are off by ~4 cm."""
    spec, [(d, _), _] = room
    planes = shell_planes(spec)
    assert sorted(a for a, _, _ in planes.values()) == [0, 0, 1, 1, 2, 2]
    for frame in range(FRAMES):
        ch, K, T = load(d, frame)
        inst, depth = ch["instance.Y"], ch["depth.Z"]
        P = backproject(depth, K, T)
        n_world = np.stack([ch[f"normal.{c}"] for c in "XYZ"], -1) @ T[:3, :3].T
        seen = {"floor": 0, "wall": 0}
        for o in spec.objects:
            if o.instance not in planes:
                continue
            a, coord, sign = planes[o.instance]
            # the interior face (a wall's opening reveals face sideways, tilted by at most ~40 deg of relief)
            m = (inst == o.instance) & (depth > 0) & (n_world[..., a] * sign > 0.7)
            if m.sum() == 0:
                continue
            on = np.abs(P[..., a][m] - coord) < 1e-3
            assert on.mean() > 0.99, f"frame {frame}: {o.name}: {1 - on.mean():.1%} pixels off its plane by > 1 mm"
            want = np.zeros(3)
            want[a] = sign
            face = n_world[m][on]
            assert (face @ want).min() > 0.5, f"frame {frame}: {o.name} normals"
            assert np.abs(face.mean(axis=0) - want).max() < 0.05, f"frame {frame}: {o.name} mean normal"
            seen[o.category] = seen.get(o.category, 0) + int(m.sum())
        assert seen["floor"] > 50 and seen["wall"] > 50, f"frame {frame}: too few shell pixels {seen}"
        n = np.stack([ch[f"normal.{c}"] for c in "XYZ"], -1)
        assert np.allclose(np.linalg.norm(n[depth > 0], axis=-1), 1.0, atol=1e-5)
        assert (n[depth == 0] == 0).all()


def test_reprojection_between_frames(room):
    """Frame a's pixels, back-projected with a's depth, K and pose, land in frame b where b's depth says the
    same surface is (same instance in b, not occluded); median reprojection error < 0.05 px (target: < 0.5 px).

    The error is measured in b's image plane: |1/z_pred − w_b(uv)| / |∇w_b(uv)| px, with w_b = 1/depth_b
    interpolated bilinearly (exact on planes, where 1/z is affine in the pixel coordinates) — the distance
    along the gradient to where b's inverse depth takes the predicted value. (Converting the depth residual
    by parallax instead is blind to pose errors at 3–7 cm baselines.) Measured on this room: median 2e-5 px,
    p90 6e-5 px; rotating pose b by 1 px worth of angle gives medians of 0.25–0.7 px.
    """
    _, [(d, _), _] = room
    for a, b in ((0, 1), (1, 2)):
        cha, Ka, Ta = load(d, a)
        chb, Kb, Tb = load(d, b)
        ok_a = (cha["depth.Z"] > 0) & interior(cha["instance.Y"])
        X = backproject(cha["depth.Z"], Ka, Ta)[ok_a]  # (N, 3) world
        uv, z = project(X, Kb, Tb)
        u0, v0 = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
        inside = (z > 0) & (u0 >= 0) & (v0 >= 0) & (u0 < W - 1) & (v0 < H - 1)
        uv, u0, v0, z, inst_a = uv[inside], u0[inside], v0[inside], z[inside], cha["instance.Y"][ok_a][inside]
        ib = chb["instance.Y"]
        same = np.all([ib[v0 + j, u0 + i] == inst_a for j in (0, 1) for i in (0, 1)], axis=0)
        db = chb["depth.Z"].astype(np.float64)
        wb = np.where(db > 0, 1.0 / np.maximum(db, 1e-9), 0.0)  # inverse depth (1/m)
        fu, fv = uv[:, 0] - u0, uv[:, 1] - v0
        w00, w10, w01, w11 = wb[v0, u0], wb[v0, u0 + 1], wb[v0 + 1, u0], wb[v0 + 1, u0 + 1]
        w = (1 - fu) * (1 - fv) * w00 + fu * (1 - fv) * w10 + (1 - fu) * fv * w01 + fu * fv * w11
        grad = np.hypot((1 - fv) * (w10 - w00) + fv * (w11 - w01), (1 - fu) * (w01 - w00) + fu * (w11 - w10))
        err = np.abs(w - 1.0 / z) / np.maximum(grad, 1e-12)  # px
        visible = same & (err < 3.0)  # larger: occluded in b
        assert visible.sum() > 0.3 * ok_a.sum(), f"frames {a}->{b}: overlap {visible.sum()} of {ok_a.sum()} pixels"
        err = err[visible]
        print(
            f"frames {a}->{b}: {visible.sum()} px, reprojection error median {np.median(err):.2e} px, "
            f"p90 {np.percentile(err, 90):.2e} px"
        )
        assert np.median(err) < 0.05 and np.percentile(err, 90) < 0.1, (np.median(err), np.percentile(err, 90))


# ------------------------------------------------------------------------------------------------ materials
NEW_SHAPES = ("rbox", "lathe", "extrude")


def check_materials(spec, ch, K, T, *, where=""):
    """Passes at pixel centres against each part's own material (``part.material or obj.material``), the part being
    the one nearest the back-projected point (tests/generator/surface_uv.py; pixels within 2 mm of a second part,
    where two parts meet, are left out):

    * a constant material (glass, mirror, a bulb): diffuse, specular, roughness (and ior) equal evaluate_material's
      within 1e-6;
    * a library surface: the maps at the texel the contract's UV falls in (Closest), or a neighbour's.

    Returns {(instance, part index): (pixels, exact share, near share, planar share, shape)} of library parts and
    {(instance, part index): pixels} of constant ones."""
    from surface_uv import nearest_part, part_points, surface_uv, texel_match

    inst, depth = ch["instance.Y"], ch["depth.Z"]
    P = backproject(depth, K, T)
    names = ["diffuse", "specular", "roughness"]
    library, constant = {}, {}
    for o in spec.objects:
        m = (inst == o.instance) & (depth > 0)
        if m.sum() == 0:
            continue
        idx, margin = nearest_part(o, P[m])
        got = np.stack([ch[c][m] for name in names for c in CHANNELS[name]], -1)  # (N, 7)
        for k, part in enumerate(o.parts):
            sel = (idx == k) & (margin > 2e-3)
            if not sel.any():
                continue
            key = part.material or o.material
            if key in spec.surfaces:
                uv, curved = surface_uv(part, part_points(part, P[m][sel]))
                exact, near = texel_match(spec.surfaces[key], uv, got[sel])
                planar_exact = float(exact[~curved].mean()) if (~curved).any() else float("nan")
                library[(o.instance, k)] = (int(sel.sum()), float(exact.mean()), float(near.mean()), planar_exact,
                                            part.shape)
                continue
            mat = spec.materials[key]
            ref = evaluate_material(mat, part_points(part, P[m][sel]))
            err = np.zeros(int(sel.sum()))
            for name in names + (["ior"] if "ior" in spec.passes else []):
                g = np.stack([ch[c][m][sel] for c in CHANNELS[name]], -1)
                err = np.maximum(err, np.abs(g - ref[name]).max(-1))
            assert mat.texture is None and err.max() < 1e-6, f"{where} {o.name}.{k} ({key}): max error {err.max():.2e}"
            constant[(o.instance, k)] = int(sel.sum())
    return library, constant


def emitter_reference(spec, ch, K, T):
    """emitter (H, W) 1 where the nearest part of the object hit emits, 0 elsewhere; -1 where two parts meet (either
    is right) — room lights are never visible to the camera."""
    from surface_uv import nearest_part

    inst, depth = ch["instance.Y"], ch["depth.Z"]
    P = backproject(depth, K, T)
    want = np.zeros(inst.shape, np.float32)
    for o in spec.objects:
        m = (inst == o.instance) & (depth > 0)
        if not m.any():
            continue
        idx, margin = nearest_part(o, P[m])
        keys = [p.material or o.material for p in o.parts]
        emits = np.array([k in spec.materials and spec.materials[k].emission_strength > 0
                          and max(spec.materials[k].emission_color) > 0 for k in keys])
        want[m] = np.where(margin > 2e-3, emits[idx].astype(np.float32), -1.0)
    return want


def test_materials_at_pixel_centres(room):
    """Every part's passes against its own material at the pixel centres (check_materials). Closest lookup: the texel
    under the pixel's UV, or a neighbour where the back-projected point is within float error of a texel edge, lies
    near a box edge (assigned to the other face here), or a curved part's facet bends the UV; measured on this room
    (64 x 48, 3 frames): planar parts exact 0.97..1.00, every part a neighbour >= 0.99."""
    spec, [(d, _), _] = room
    shapes_seen = set()
    for frame in range(FRAMES):
        ch, K, T = load(d, frame)
        library, constant = check_materials(spec, ch, K, T, where=f"frame {frame}")
        assert set(np.unique(ch["instance.Y"])) <= {0.0} | {float(o.instance) for o in spec.objects}
        big = {key: v for key, v in library.items() if v[0] >= 20}
        assert len(big) >= 3, f"frame {frame}: fewer than 3 library parts checked: {library}"
        for key, (pixels, exact, near, planar, shape) in big.items():
            assert near > 0.98 and not planar < 0.95, (frame, key, shape, pixels, exact, near, planar)
            shapes_seen.add(shape)
        print(f"frame {frame}: library parts (pixels, exact, near, planar exact, shape) {big}; constant {constant}")
        if "emitter" in spec.passes:
            assert not any(light.visible for light in spec.lights)
            want = emitter_reference(spec, ch, K, T)
            bad = interior(ch["instance.Y"]) & (want >= 0) & (ch["emitter.Y"] != want)
            assert bad.sum() == 0, f"frame {frame}: {bad.sum()} pixels"
    assert shapes_seen & set(NEW_SHAPES), f"no library material on a new shape checked: {shapes_seen}"


def test_exposure_recorded_once_per_scene(room, tmp_path):
    """The first process meters the room and records its stops in exposure.json (the same as the full render's, in
    every header); a later process rendering another frame of the same spec takes the recorded stops, not a
    re-metering: a sentinel written into the record (+2 stops) is what frame 1's header then holds; a record for
    another spec (stale key) is metered over."""
    from dataformat import EXPOSURE_ATTRIBUTE, read_exr_header

    spec, [(a, _), (b, _)] = room
    stops = {read_exr_header(d / "frames" / f"{f:06d}.exr")[1][EXPOSURE_ATTRIBUTE] for d, f in ((a, 0), (a, 2), (b, 0))}
    rec = json.loads((b / "exposure.json").read_text())
    assert stops == {rec[EXPOSURE_ATTRIBUTE]} and isinstance(rec[EXPOSURE_ATTRIBUTE], float), (stops, rec)
    (tmp_path / "scene.json").write_text(spec.to_json())
    sentinel = rec[EXPOSURE_ATTRIBUTE] + 2.0
    (tmp_path / "exposure.json").write_text(json.dumps({**rec, EXPOSURE_ATTRIBUTE: sentinel}))
    frame_lines(run_worker(tmp_path, "--frames", "1"))
    assert read_exr_header(tmp_path / "frames" / "000001.exr")[1][EXPOSURE_ATTRIBUTE] == sentinel
    (tmp_path / "exposure.json").write_text(json.dumps({"key": "another spec", EXPOSURE_ATTRIBUTE: sentinel}))
    frame_lines(run_worker(tmp_path, "--frames", "1"))
    assert read_exr_header(tmp_path / "frames" / "000001.exr")[1][EXPOSURE_ATTRIBUTE] == rec[EXPOSURE_ATTRIBUTE]
    assert json.loads((tmp_path / "exposure.json").read_text()) == rec


def test_exposure_meters_the_surfaces(room):
    """The recorded stops are the rule of generator.render.exposure applied to the room's surface pixels: the metering
    renders are the stored frames of meter_frames (exposure undone exactly: a power of 2), so recomputed here with
    the sky, window and lamp pixels of their instance pass left out, they are equal; metering every pixel differs
    when a light source binds the clip rule."""
    from dataformat import EXPOSURE_ATTRIBUTE
    from generator.render.exposure import exposure_stops, meter_frames, surface_pixels

    spec, [(a, _), _] = room
    rec = json.loads((a / "exposure.json").read_text())[EXPOSURE_ATTRIBUTE]
    chs = [read_exr(a / "frames" / f"{f:06d}.exr") for f in meter_frames(FRAMES)]
    rgb = np.stack([np.stack([ch[c] for c in "RGB"], -1) for ch in chs]) * 2.0**-rec
    surface = surface_pixels(np.stack([ch["instance.Y"] for ch in chs]), spec)
    assert exposure_stops(rgb, surface) == rec, (exposure_stops(rgb, surface), exposure_stops(rgb), rec)
    # this room's window and lamp bind: metering every pixel gave 0.75 stops against 5.125 (19 % light pixels)
    assert exposure_stops(rgb) < rec - 1, (exposure_stops(rgb), rec, 1 - surface.mean())


def test_labels_bit_identical_across_processes(room):
    _, [(a, _), (b, _)] = room
    cha, chb = read_exr(a / "frames" / "000000.exr"), read_exr(b / "frames" / "000000.exr")
    for name in cha:
        if name in "RGB":
            assert np.allclose(cha[name], chb[name], atol=1e-3), name
        else:
            assert np.array_equal(cha[name], chb[name]), f"label channel {name} differs between processes"
