"""Hand-built scenes through the real worker: faithfulness of the passes to the beauty render, emitter mask.

Every reference is computed here, independently of the generator: rays from the camera's K and pose,
analytic shadow and light intersections, and a float64 numpy transcription of the thesis' BRDF (eq. 14,
DESIGN.md) — not method.brdf and not generator.svbrdf.materials.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dataformat import EXPOSURE_ATTRIBUTE, read_exr_header, read_radiance
from dataformat.exr import read_exr
from generator.spec import (
    CameraSpec,
    LightSpec,
    MaterialSpec,
    ObjectSpec,
    PartSpec,
    RenderSpec,
    RoomSceneSpec,
    RoomSpec,
    TextureSpec,
    WorldSpec,
)
from generator.spec.passes import plan_passes

pytestmark = [
    pytest.mark.blender,
    pytest.mark.slow,  # worker processes: ~1–2 s each on 2 idle cores, more on a shared machine
    pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed"),
]
REPO = Path(__file__).resolve().parents[3]


WHITE = (1.0, 1.0, 1.0)


# ------------------------------------------------------------------------------------------------ scene helpers
def rigid(R=None, t=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, t
    return tuple(tuple(float(x) for x in row) for row in T)


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """OpenCV camera-to-world pose at ``eye`` looking at ``target`` (x right, y down, z forward)."""
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    return rigid(np.stack([x, np.cross(z, x), z], axis=1), eye)


def facing(direction, t):
    """Light frame whose local −z points along ``direction`` (world), placed at ``t``."""
    z = -np.asarray(direction, float) / np.linalg.norm(direction)
    a = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return rigid(np.stack([x, np.cross(z, x), z], axis=1), t)


def material(base=(0.5, 0.5, 0.5), rough=0.5, *, metallic=0.0, level=0.5, texture=None, emission=0.0):
    return MaterialSpec.of(
        "metal" if metallic else ("emissive" if emission else "dielectric"),
        base_color=tuple(base),
        metallic=metallic,
        roughness=rough,
        ior=1.5,
        specular_ior_level=level,
        specular_tint=(1.0, 1.0, 1.0),
        transmission=0.0,
        emission_color=(1.0, 0.9, 0.8) if emission else (0.0, 0.0, 0.0),
        emission_strength=emission,
        texture=texture,
    )


def obj(instance, name, mat, shape, dims, t, category="sphere"):
    part = PartSpec.of(shape, T_world_part=rigid(t=t), dims=tuple(float(d) for d in dims))
    return ObjectSpec(instance=instance, name=name, category=category, material=mat, support=0, parts=(part,))


def room_spec(
    objects, materials, lights, poses, *, width, height, samples, lens=30.0, seed=11, world=None, max_bounces=0,
    surfaces=None,
):
    spec = RoomSceneSpec(
        family="room",
        scene_id="room_9000",
        seed=seed,
        render=RenderSpec(
            width=width,
            height=height,
            samples=samples,
            denoise=False,
            max_bounces=max_bounces,
            label_samples=1,
            cycles_seed=seed,
        ),
        passes=(),
        implied={},
        room=RoomSpec(size=(6.0, 6.0, 3.0), wall_thickness=0.1, openings=()),
        objects=tuple(objects),
        materials=materials,
        lights=tuple(lights),
        world=world or WorldSpec(color=(0.0, 0.0, 0.0), strength=0.0),
        camera=CameraSpec(lens_mm=lens, sensor_width_mm=36.0, T_world_cam=tuple(poses)),
        surfaces=surfaces or {},
    )
    plan = plan_passes(spec)
    spec = replace(spec, passes=tuple(plan.passes), implied=plan.implied)
    spec.validate()
    return spec


def run_worker(spec, scene_dir: Path) -> list[dict]:
    scene_dir.mkdir(parents=True, exist_ok=True)
    (scene_dir / "scene.json").write_text(spec.to_json())
    proc = subprocess.run(
        [sys.executable, "-m", "generator.pipeline.worker", str(scene_dir)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return [json.loads(line[6:]) for line in proc.stdout.splitlines() if line.startswith("FRAME ")]


def pixel_rays(K, T_world_cam, H, W):
    """World-space ray origin (3,) and unit directions (H, W, 3) through the pixel centres (col, row)."""
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    d = d_cam @ T_world_cam[:3, :3].T
    return T_world_cam[:3, 3], d / np.linalg.norm(d, axis=-1, keepdims=True)


def interior(instance, r=1, *, values=None, tol=0.0):
    """Pixels whose (2r+1)² neighbourhood holds one instance (no edge blending from the pixel filter) and,
    if ``values`` (H, W, C) is given, values within ``tol`` of the centre (no texture discontinuity)."""
    H, W = instance.shape
    pad = np.pad(instance, r, mode="edge")
    vpad = None if values is None else np.pad(values, ((r, r), (r, r), (0, 0)), mode="edge")
    same = np.ones_like(instance, dtype=bool)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            same &= pad[dy : dy + H, dx : dx + W] == instance
            if vpad is not None:
                same &= np.abs(vpad[dy : dy + H, dx : dx + W] - values).max(-1) <= tol
    return same


# ------------------------------------------------------------------------------------------------ eq. 14 (float64)
def brdf_eq14(n, D, R, S, l, v):
    """f = D/π + ¼·F·D_ggx / ((n·l(1−k)+k)(n·v(1−k)+k)), k = R²/2, D_ggx = R⁴/(π((n·h)²(R⁴−1)+1)²),
    F = S + (1−S)·2^(−5.55473(v·h)²−6.98316(v·h)); all (..., 3) except R (..., 1). Naive float64."""
    h = l + v
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    nl, nv, nh, vh = (np.clip((a * b).sum(-1, keepdims=True), 0.0, None) for a, b in ((n, l), (n, v), (n, h), (v, h)))
    a2 = R**4
    d_ggx = a2 / (np.pi * (nh**2 * (a2 - 1.0) + 1.0) ** 2)
    k = R**2 / 2.0
    F = S + (1.0 - S) * 2.0 ** (-5.55473 * vh**2 - 6.98316 * vh)
    return D / np.pi + 0.25 * F * d_ggx / ((nl * (1.0 - k) + k) * (nv * (1.0 - k) + k))


def test_eq14_reference_analytic():
    """The in-test reference itself at n = l = v, R = 1, S = 0 (values derived by hand below)."""
    n = l = v = np.array([[0.0, 0.0, 1.0]])
    D, S, R = np.full((1, 3), 0.3), np.zeros((1, 3)), np.ones((1, 1))
    # n·h = 1, R = 1: D_ggx = 1/π; k = 1/2: denominators 1; v·h = 1: F = 2^(−12.53789)
    expected = 0.3 / np.pi + 0.25 * 2.0 ** (-12.53789) / np.pi
    assert np.allclose(brdf_eq14(n, D, R, S, l, v), expected, rtol=1e-12)


# ------------------------------------------------------------------------------------------------ faithfulness
SUN_TOWARD = np.array([0.35, -0.8, 0.9]) / np.linalg.norm([0.35, -0.8, 0.9])  # unit vector towards the sun
SUN_IRRADIANCE = 3.0  # W/m² (Blender sun strength = irradiance on a surface facing the sun)
SPHERES = {  # instance: (material key, centre, radius)
    2: ("dielectric", (-0.9, 0.3, 0.4), 0.4),
    3: ("metal", (0.0, 0.6, 0.4), 0.4),
    4: ("glossy", (0.9, 0.3, 0.4), 0.4),
    5: ("textured", (0.0, -0.5, 0.3), 0.3),
}


@pytest.fixture(scope="module")
def faithful_scene(tmp_path_factory):
    tex = TextureSpec.of(
        "sines",
        target="both",
        color_b=(0.1, 0.5, 0.8),
        roughness_b=0.9,
        scale=0.0,
        wavevectors=((4.0, 1.0, 2.5), (-2.0, 4.0, 1.0)),
        amplitudes=(0.3, 0.2),
        phases=(0.3, 1.2),
    )
    checker = TextureSpec.of(
        "checker",
        target="base_color",
        color_b=(0.2, 0.3, 0.6),
        roughness_b=1.0,
        scale=1.5,
        wavevectors=(),
        amplitudes=(),
        phases=(0.25, 0.6, 0.1),
    )
    bands = TextureSpec.of(
        "bands",
        target="roughness",
        color_b=(0.0, 0.0, 0.0),
        roughness_b=0.6,
        scale=0.0,
        wavevectors=((0.0, 8.0, 5.0), (4.0, 0.0, 2.0)),
        amplitudes=(0.5, 1.5),
        phases=(0.2, 2.0),
    )
    mats = {
        "floor": material((0.6, 0.5, 0.4), 1.0, level=0.0, texture=checker),  # F0 = 0: pure Lambert
        "dielectric": material((0.7, 0.2, 0.1), 0.5),  # F0 = 0.04
        "metal": material((1.0, 0.782, 0.344), 0.3, metallic=1.0),  # gold
        "glossy": material((0.1, 0.3, 0.6), 0.2, level=1.0, texture=bands),  # F0 = 0.08
        "textured": material((0.8, 0.7, 0.2), 0.3, texture=tex),
    }
    objects = [obj(1, "floor", "floor", "plane", (8.0, 8.0), (0, 0, 0), category="floor")]
    objects += [obj(i, key, key, "sphere", (r,), c) for i, (key, c, r) in SPHERES.items()]
    sun = LightSpec.of(
        "sun",
        T_world_light=facing(-SUN_TOWARD, (0, 0, 5)),
        size=1e-3,
        power=SUN_IRRADIANCE,
        color=(1.0, 1.0, 1.0),
        visible=False,
    )
    spec = room_spec(
        objects, mats, [sun], [look_at((0.3, -3.0, 1.6), (0.0, 0.2, 0.3))], width=128, height=96, samples=64
    )
    out = tmp_path_factory.mktemp("faithful")
    run_worker(spec, out)
    return spec, out


def test_faithful_direct_light(faithful_scene):
    """Re-rendering the passes with eq. 14 × sun irradiance × cos reproduces the beauty (direct light only).

    Measured (128×96, 64 spp, max_bounces 0, Principled distribution GGX), median beauty / reference over
    lit interior pixels (p90 relative error): Lambert floor with a checker (F0 = 0) 0.9998 (0.04 %);
    dielectrics F0 = 0.04: 0.953 (8 %), textured 0.954 (7 %), F0 = 0.08: 0.915 (11 %) — Blender attenuates
    the diffuse lobe by the specular layer's albedo and uses the exact dielectric Fresnel, eq. 14 adds D/π
    unattenuated with Schlick's; gold R = 0.3: 1.065 (14 %) — Blender's exact Smith G and F82-tint Fresnel vs
    eq. 14's Schlick-GGX k = R²/2 and spherical-Gaussian Schlick (with the exact Smith G in place of
    k = R²/2 the gold ratio is 1.029: about half the gap is eq. 14's G approximation).
    """
    _, out = faithful_scene
    cams = json.loads((out / "cameras.json").read_text())
    K, T = np.array(cams["K"]), np.array(cams["T_world_cam"][0])
    ch = read_exr(out / "frames" / "000000.exr")
    H, W = ch["depth.Z"].shape
    rgb = read_radiance(out / "frames" / "000000.exr").astype(np.float64)  # the exposure divided out
    o, d = pixel_rays(K, T, H, W)
    # depth is z along the optical axis: the hit is at o + d·depth/(d·z_cam)
    p = o + d * (ch["depth.Z"].astype(np.float64) / (d @ T[:3, 2]))[..., None]
    n_cam = np.stack([ch[f"normal.{c}"] for c in "XYZ"], -1).astype(np.float64)
    n = n_cam @ T[:3, :3].T
    D = np.stack([ch[f"diffuse.{c}"] for c in "RGB"], -1).astype(np.float64)
    S = np.stack([ch[f"specular.{c}"] for c in "RGB"], -1).astype(np.float64)
    R = ch["roughness.Y"].astype(np.float64)[..., None]
    l = np.broadcast_to(SUN_TOWARD, n.shape)
    v = -d
    with np.errstate(invalid="ignore", divide="ignore"):  # background pixels (n = 0) are masked out below
        ref = brdf_eq14(n, D, R, S, l, v) * SUN_IRRADIANCE * np.clip((n * l).sum(-1, keepdims=True), 0, None)
    # analytic shadows of the spheres (5 % margin on the radius for the tessellation)
    lit = np.ones((H, W), bool)
    for _, c, r in SPHERES.values():
        oc = p - np.asarray(c)
        b = (oc * SUN_TOWARD).sum(-1)
        disc = b**2 - ((oc**2).sum(-1) - (1.05 * r) ** 2)
        lit &= ~((disc > 0) & (-b + np.sqrt(np.maximum(disc, 0)) > 1e-4) & ((oc**2).sum(-1) > (1.05 * r) ** 2))
    inst = ch["instance.Y"]
    ok = (
        interior(inst, values=np.concatenate([D, S, R], -1), tol=0.1)
        & lit
        & ((n * l).sum(-1) > 0.2)
        & ((n * v).sum(-1) > 0.2)
    )
    stats = {}
    for i in np.unique(inst[inst > 0]).astype(int):
        m = ok & (inst == i)
        ratio = rgb[m].sum(-1) / ref[m].sum(-1)
        rel = np.abs(rgb[m] - ref[m]).sum(-1) / ref[m].sum(-1)
        stats[i] = (int(m.sum()), float(np.median(ratio)), float(np.percentile(rel, 90)))
    print("instance: (pixels, median beauty/eq14, p90 rel. error)", stats)
    assert all(s[0] >= 20 for s in stats.values()), stats
    assert abs(stats[1][1] - 1.0) < 2e-3 and stats[1][2] < 1e-2, stats  # Lambert: the light/geometry/pass chain
    # measured ± 0.03: dielectrics' diffuse sits under Blender's energy-conserving specular layer (the more F0,
    # the more it is attenuated); gold differs by eq. 14's Smith G and Fresnel approximations
    for i, measured in ((2, 0.953), (5, 0.954), (4, 0.915), (3, 1.065)):
        assert abs(stats[i][1] - measured) < 0.03, (i, stats[i])
    assert stats[4][1] < min(stats[2][1], stats[5][1])  # F0 = 0.08 attenuates more than F0 = 0.04


LIB_SPHERES = {  # instance: (library family, centre, radius)
    2: ("plastic", (-0.9, 0.3, 0.4), 0.4),
    3: ("brushed_metal", (0.0, 0.6, 0.4), 0.4),
    4: ("leather", (0.9, 0.3, 0.4), 0.4),
}


@pytest.fixture(scope="module")
def library_scene(tmp_path_factory):
    """The sun-lit scene above with library materials (generator.svbrdf): a tiled floor at 24 texels per metre and
    three spheres at 8 (4 and 12.5 cm texels, larger than a pixel's footprint, so that many pixels see one texel)."""
    from generator.spec import SurfaceSpec
    from generator.svbrdf import sample_material

    fams = {1: "tiles"} | {i: f for i, (f, _, _) in LIB_SPHERES.items()}
    surfaces = {
        f"lib{i}": SurfaceSpec(sample_material(np.random.default_rng(40 + i), family=f), 64, 24.0 if i == 1 else 8.0)
        for i, f in fams.items()
    }
    objects = [obj(1, "floor", "lib1", "plane", (8.0, 8.0), (0, 0, 0), category="floor")]
    objects += [obj(i, f"sphere{i}", f"lib{i}", "sphere", (r,), c) for i, (_, c, r) in LIB_SPHERES.items()]
    sun = LightSpec.of(
        "sun",
        T_world_light=facing(-SUN_TOWARD, (0, 0, 5)),
        size=1e-3,
        power=SUN_IRRADIANCE,
        color=(1.0, 1.0, 1.0),
        visible=False,
    )
    spec = room_spec(
        objects, {}, [sun], [look_at((0.3, -3.0, 1.6), (0.0, 0.2, 0.3))], width=128, height=96, samples=64,
        surfaces=surfaces,
    )
    out = tmp_path_factory.mktemp("faithful_library")
    run_worker(spec, out)
    return spec, out


def test_faithful_direct_light_library_materials(library_scene):
    """Library materials (image textures, normal maps) re-rendered from their passes with eq. 14 reproduce the
    beauty as the constant ones do: the same chain as test_faithful_direct_light on a tiled floor (glaze F0 0.04
    and grout), a plastic (F0 0.04-0.05), a brushed metal and a leather sphere, at interior pixels of locally
    uniform texels. Measured (128×96, 64 spp), median beauty / eq. 14 (p90 relative error): tiles 0.926 (12 %),
    plastic 0.944 (8 %), leather 0.958 (24 %: strong relief, the normal varies within the pixel), brushed metal
    1.053 (16 %) — the dielectrics where the constant ones are (0.915..0.954: Blender's energy-conserving specular
    layer), the metal where gold is (1.065: eq. 14's Smith G and Fresnel)."""
    spec, out = library_scene
    assert spec.implied["ior"] is None and not spec.materials
    cams = json.loads((out / "cameras.json").read_text())
    K, T = np.array(cams["K"]), np.array(cams["T_world_cam"][0])
    ch = read_exr(out / "frames" / "000000.exr")
    H, W = ch["depth.Z"].shape
    rgb = read_radiance(out / "frames" / "000000.exr").astype(np.float64)
    o, d = pixel_rays(K, T, H, W)
    p = o + d * (ch["depth.Z"].astype(np.float64) / (d @ T[:3, 2]))[..., None]
    n = np.stack([ch[f"normal.{c}"] for c in "XYZ"], -1).astype(np.float64) @ T[:3, :3].T
    D = np.stack([ch[f"diffuse.{c}"] for c in "RGB"], -1).astype(np.float64)
    S = np.stack([ch[f"specular.{c}"] for c in "RGB"], -1).astype(np.float64)
    R = ch["roughness.Y"].astype(np.float64)[..., None]
    l = np.broadcast_to(SUN_TOWARD, n.shape)
    v = -d
    with np.errstate(invalid="ignore", divide="ignore"):
        ref = brdf_eq14(n, D, R, S, l, v) * SUN_IRRADIANCE * np.clip((n * l).sum(-1, keepdims=True), 0, None)
    lit = np.ones((H, W), bool)
    for _, c, r in LIB_SPHERES.values():
        oc = p - np.asarray(c)
        b = (oc * SUN_TOWARD).sum(-1)
        disc = b**2 - ((oc**2).sum(-1) - (1.05 * r) ** 2)
        lit &= ~((disc > 0) & (-b + np.sqrt(np.maximum(disc, 0)) > 1e-4) & ((oc**2).sum(-1) > (1.05 * r) ** 2))
    inst = ch["instance.Y"]
    # texels constant over the pixel's 3x3 neighbourhood (the beauty's filter spans 1.5 px)
    values = np.concatenate([D, S, R], -1)
    ok = interior(inst, values=values, tol=0.02) & lit & ((n * l).sum(-1) > 0.2) & ((n * v).sum(-1) > 0.2)
    stats = {}
    for i in np.unique(inst[inst > 0]).astype(int):
        m = ok & (inst == i)
        if m.sum() < 20:
            stats[i] = (int(m.sum()), float("nan"), float("nan"))
            continue
        ratio = rgb[m].sum(-1) / ref[m].sum(-1)
        rel = np.abs(rgb[m] - ref[m]).sum(-1) / ref[m].sum(-1)
        stats[i] = (int(m.sum()), float(np.median(ratio)), float(np.percentile(rel, 90)))
    print("library instance: (pixels, median beauty/eq14, p90 rel. error)", stats)
    assert all(s[0] >= 20 for s in stats.values()), stats
    for i, measured in ((1, 0.926), (2, 0.944), (4, 0.958), (3, 1.053)):  # measured +- 0.03, as above
        assert abs(stats[i][1] - measured) < 0.03, (i, stats[i])


def test_point_light_convention(tmp_path):
    """A small point light of power P (W) has radiant intensity P/(4π) W/sr: a Lambert floor (F0 = 0) at
    distance d renders D/π · cosθ · P/(4π d²). Measured: median ratio 1.0002, p10–p90 0.998–1.005."""
    light_pos, power = np.array([0.3, 0.5, 1.2]), 40.0
    spec = room_spec(
        [obj(1, "floor", "floor", "plane", (8.0, 8.0), (0, 0, 0), category="floor")],
        {"floor": material((0.6, 0.5, 0.4), 1.0, level=0.0)},
        [
            LightSpec.of(
                "point",
                T_world_light=rigid(t=light_pos),
                size=0.01,
                power=power,
                color=(1.0, 1.0, 1.0),
                visible=False,
            )
        ],
        [look_at((0.0, -2.5, 1.5), (0.0, 0.5, 0.0))],
        width=64,
        height=48,
        samples=64,
    )
    run_worker(spec, tmp_path)
    cams = json.loads((tmp_path / "cameras.json").read_text())
    K, T = np.array(cams["K"]), np.array(cams["T_world_cam"][0])
    ch = read_exr(tmp_path / "frames" / "000000.exr")
    o, d = pixel_rays(K, T, *ch["depth.Z"].shape)
    p = o + d * (ch["depth.Z"].astype(np.float64) / (d @ T[:3, 2]))[..., None]
    to_light = light_pos - p
    dist = np.linalg.norm(to_light, axis=-1)
    D = np.stack([ch[f"diffuse.{c}"] for c in "RGB"], -1)
    ref = D / np.pi * (to_light[..., 2] / dist)[..., None] * power / (4 * np.pi) / dist[..., None] ** 2
    m = ch["instance.Y"] == 1
    assert m.sum() > 1000
    # the stored beauty is exposed (generator.render.exposure): 2**stops times the radiance, stops a float header
    # attribute
    _, attrs = read_exr_header(tmp_path / "frames" / "000000.exr")
    stops = attrs[EXPOSURE_ATTRIBUTE]
    assert isinstance(stops, float) and stops != 0.0 and stops * 8 == round(stops * 8), stops  # 1/8-stop steps
    np.testing.assert_allclose(np.stack([ch[c] for c in "RGB"], -1),
                               read_radiance(tmp_path / "frames" / "000000.exr") * 2.0**stops, rtol=1e-6)
    ratio = read_radiance(tmp_path / "frames" / "000000.exr")[m].sum(-1) / ref[m].sum(-1)
    assert abs(np.median(ratio) - 1.0) < 5e-3 and np.percentile(np.abs(ratio - 1.0), 90) < 0.03, np.percentile(
        ratio, [10, 50, 90]
    )


def test_specular_f0_near_normal(tmp_path):
    """The exported F0 is the one the Principled BSDF reflects with: black-based planes (specular lobe only), each
    seen in its own frame from the same relative viewpoint 22° off the normal, lit by a sun mirrored about the
    normal (near normal incidence Blender's Fresnel and eq. 14's agree); beauty / eq. 14 per channel.
    Planes: ior 1.5 with IOR Level 1 (F0 = 0.08), ior 2 with IOR Level 0.25 (F0 = 1/9 · 0.5 = 0.056), and a
    metal with F0 = base colour (0.9, 0.6, 0.3). Measured at 64 spp: median ratios 1.0135–1.0151 for every plane
    and channel (the 1.5 % is the Smith G and Fresnel differences, the same for all three); an F0 that ignored
    IOR Level would give ratios of 2 and 0.5, a wrong metal channel order ratios off by 50 %.
    """
    mats = {
        "a": replace(material((0.0, 0.0, 0.0), 0.5, level=1.0), ior=1.5),
        "b": replace(material((0.0, 0.0, 0.0), 0.5, level=0.25), ior=2.0),
        "metal": material((0.9, 0.6, 0.3), 0.5, metallic=1.0),
    }
    xs = (-2.0, 0.0, 2.0)  # plane centres; frame k looks at plane k
    objects = [
        obj(i + 1, key, key, "plane", (1.5, 4.0), (x, 0.0, 0.0), category="floor")
        for i, (key, x) in enumerate(zip(("a", "b", "metal"), xs))
    ]
    eye, target = np.array([0.0, -0.6, 2.0]), np.array([0.0, 0.2, 0.0])
    view = (eye - target) / np.linalg.norm(eye - target)
    toward = view * np.array([-1.0, -1.0, 1.0])  # the view direction mirrored about the floor normal +z
    E = 3.0
    sun = LightSpec.of(
        "sun", T_world_light=facing(-toward, (0, 0, 5)), size=1e-3, power=E, color=(1.0, 1.0, 1.0), visible=False
    )
    poses = [look_at(eye + [x, 0, 0], target + [x, 0, 0]) for x in xs]
    spec = room_spec(objects, mats, [sun], poses, width=64, height=48, samples=64)
    run_worker(spec, tmp_path)
    cams = json.loads((tmp_path / "cameras.json").read_text())
    want_f0 = {1: [0.08] * 3, 2: [1 / 18] * 3, 3: [0.9, 0.6, 0.3]}  # written here, not from generator.svbrdf.materials
    ratios = {}
    for k, (i, f0) in enumerate(want_f0.items()):
        K, T = np.array(cams["K"]), np.array(cams["T_world_cam"][k])
        ch = read_exr(tmp_path / "frames" / f"{k:06d}.exr")
        _, d = pixel_rays(K, T, *ch["depth.Z"].shape)
        n = np.broadcast_to([0.0, 0.0, 1.0], d.shape)  # the planes' normal, not the pass
        S = np.stack([ch[f"specular.{c}"] for c in "RGB"], -1).astype(np.float64)
        R = ch["roughness.Y"].astype(np.float64)[..., None]
        ref = brdf_eq14(n, np.zeros_like(S), R, S, np.broadcast_to(toward, d.shape), -d) * E * toward[2]
        rgb = read_radiance(tmp_path / "frames" / f"{k:06d}.exr").astype(np.float64)
        m = interior(ch["instance.Y"]) & (ch["instance.Y"] == i)
        assert m.sum() > 500, (i, m.sum())
        np.testing.assert_allclose(S[m], np.broadcast_to(f0, S[m].shape), rtol=1e-6)
        ratios[i] = np.median(rgb[m] / ref[m], axis=0)  # (3,) per channel
    print("median beauty / eq. 14 per plane and channel:", {i: r.round(4).tolist() for i, r in ratios.items()})
    allr = np.concatenate(list(ratios.values()))
    assert np.all(np.abs(allr - 1.0) < 0.06) and np.ptp(allr) < 0.01, ratios


def test_material_passes_match_numpy_textures(faithful_scene):
    """Every texture type at the pixel centres: passes == generator.svbrdf.materials.evaluate_material(p_obj).

    p_obj = p_world − centre for the (unrotated) spheres and p_world for the floor, from back-projected depth.
    """
    from generator.svbrdf.materials import evaluate_material

    spec, out = faithful_scene
    cams = json.loads((out / "cameras.json").read_text())
    K, T = np.array(cams["K"]), np.array(cams["T_world_cam"][0])
    ch = read_exr(out / "frames" / "000000.exr")
    H, W = ch["depth.Z"].shape
    o, d = pixel_rays(K, T, H, W)
    p = o + d * (ch["depth.Z"].astype(np.float64) / (d @ T[:3, 2]))[..., None]
    inst = ch["instance.Y"]
    centres = {1: (0.0, 0.0, 0.0)} | {i: c for i, (_, c, _) in SPHERES.items()}
    for o_spec in spec.objects:
        m = inst == o_spec.instance
        mat = spec.materials[o_spec.material]
        ref = evaluate_material(mat, p[m] - np.asarray(centres[o_spec.instance]))
        for name, chans in (("diffuse", "RGB"), ("specular", "RGB"), ("roughness", "Y")):
            got = np.stack([ch[f"{name}.{c}"][m] for c in chans], -1)
            err = np.abs(got - ref[name]).max(-1)
            if mat.texture is None:
                assert err.max() < 1e-6, (o_spec.name, name, err.max())
            elif mat.texture.type == "checker":  # a cell edge within the ±0.005 px sample jitter may flip a pixel
                assert (err > 1e-5).mean() < 0.01, (o_spec.name, name, (err > 1e-5).mean())
            else:
                assert err.max() < 5e-3, (o_spec.name, name, err.max())
    assert np.ptp(ch["roughness.Y"][inst == 4]) > 0.1 and np.ptp(ch["diffuse.B"][inst == 1]) > 0.1  # textures vary


# ------------------------------------------------------------------------------------------------ emitter mask
def test_emitter_mask(tmp_path):
    """emitter = 1 exactly on emissive objects and on camera-visible lights (analytic ray–light hits)."""
    mats = {
        "floor": material((0.5, 0.5, 0.5), 0.8),
        "box": material((0.2, 0.6, 0.3), 0.4),
        "panel": material((0.1, 0.1, 0.1), 0.6, emission=5.0),
    }
    objects = [
        obj(1, "floor", "floor", "plane", (8.0, 8.0), (0, 0, 0), category="floor"),
        obj(2, "box", "box", "box", (0.6, 0.6, 0.6), (-0.7, 0.5, 0.3), category="box"),
        obj(3, "panel", "panel", "box", (0.5, 0.1, 0.5), (0.7, 0.5, 0.25), category="panel"),
        obj(4, "wall", "box", "box", (1.2, 0.1, 1.2), (0.0, 2.0, 1.3), category="wall"),  # behind the area light
    ]
    eye, target = np.array([0.0, -2.5, 0.8]), np.array([0.0, 0.5, 0.6])
    area_c, point_c = np.array([0.0, 1.0, 1.3]), np.array([-0.8, 1.2, 1.0])
    lights = [
        LightSpec.of(
            "area",
            T_world_light=facing(eye - area_c, area_c),
            size=0.4,
            power=50.0,
            color=(1.0, 1.0, 1.0),
            visible=True,
        ),
        LightSpec.of(
            "point", T_world_light=rigid(t=point_c), size=0.15, power=30.0, color=(1.0, 1.0, 1.0), visible=True
        ),
        LightSpec.of(
            "point",
            T_world_light=rigid(t=(0.9, 1.2, 1.1)),
            size=0.08,
            power=30.0,
            color=(1.0, 1.0, 1.0),
            visible=False,
        ),
    ]
    # a lit world: the background the camera sees is not an emitter (Cycles puts it in the Environment pass)
    world = WorldSpec(color=(0.8, 0.8, 0.8), strength=0.5)
    spec = room_spec(objects, mats, lights, [look_at(eye, target)], width=80, height=60, samples=4, world=world)
    assert "emitter" in spec.passes
    run_worker(spec, tmp_path)
    cams = json.loads((tmp_path / "cameras.json").read_text())
    K, T = np.array(cams["K"]), np.array(cams["T_world_cam"][0])
    ch = read_exr(tmp_path / "frames" / "000000.exr")
    H, W = ch["emitter.Y"].shape
    o, d = pixel_rays(K, T, H, W)
    emitter, inst = ch["emitter.Y"], ch["instance.Y"]
    assert set(np.unique(emitter)) <= {0.0, 1.0}
    # analytic ray hits on the visible lights: (hit, margin-safe)
    Ta = np.array(lights[0].T_world_light)
    t = ((area_c - o) @ Ta[:3, 2]) / (d @ Ta[:3, 2])
    q = (o + d * t[..., None] - area_c) @ Ta[:3, :3]  # (H, W, 3) in the light's frame
    px = np.linalg.norm(area_c - o) / K[0, 0]  # metres per pixel at the light
    a_in = (t > 0) & (np.abs(q[..., :2]).max(-1) < 0.2 - 1.5 * px)
    a_out = (t <= 0) | (np.abs(q[..., :2]).max(-1) > 0.2 + 1.5 * px)
    oc = o - point_c
    b = d @ oc
    dist = np.sqrt(np.maximum((oc @ oc) - b**2, 0))  # ray–centre distance
    px = np.linalg.norm(oc) / K[0, 0]
    p_in, p_out = dist < 0.15 - 1.5 * px, dist > 0.15 + 1.5 * px
    assert a_in.sum() > 10 and p_in.sum() > 3, (a_in.sum(), p_in.sum())
    assert (emitter[a_in] == 1).all() and (emitter[p_in] == 1).all()
    # a light occludes what lies behind it (the wall): no depth, instance or material there (worker docstring)
    for c in ("depth.Z", "instance.Y", "diffuse.G", "normal.Z"):
        assert (ch[c][a_in] == 0).all(), c
    core = interior(inst)
    panel = (inst == 3) & core & a_out & p_out
    assert panel.sum() > 20 and (emitter[panel] == 1).all()
    others = np.isin(inst, [0, 1, 2, 4]) & core & a_out & p_out
    assert (others & (inst == 4)).sum() > 20  # the wall around the light
    assert others.sum() > 1000 and (emitter[others] == 0).all()
    background = (inst == 0) & core & a_out & p_out
    rgb = read_radiance(tmp_path / "frames" / "000000.exr")  # world radiance 0.8 * 0.5 = 0.4
    assert background.sum() > 100 and (rgb[background] > 0.1).all()  # it is lit


# ------------------------------------------------------------------------------------------------ glass
def test_glass_passes(tmp_path):
    """Transmissive materials: the label is the glass itself (the first hit), not what is seen through it.

    A glass box (ior 1.52, R 0.05) in front of an emissive panel and a glass sphere (ior 1.45, R 0.1): at their
    interior pixels ior = the spec's ior, diffuse = 0 (base·(1 − transmission)), specular = ((ior − 1)/(ior + 1))²
    (values written here), roughness as given, emitter = 0 although the panel shines through in the beauty.
    """
    glass = {
        "glass_box": material((0.95, 0.95, 0.95), 0.05).as_kind("glass", transmission=1.0, ior=1.52),
        "glass_ball": material((0.9, 1.0, 0.9), 0.1).as_kind("glass", transmission=1.0, ior=1.45),
    }
    mats = {"floor": material((0.5, 0.5, 0.5), 0.8), "panel": material((0.1, 0.1, 0.1), 0.6, emission=5.0), **glass}
    objects = [
        obj(1, "floor", "floor", "plane", (8.0, 8.0), (0, 0, 0), category="floor"),
        obj(2, "glass_box", "glass_box", "box", (0.6, 0.1, 0.6), (-0.4, 0.0, 0.5), category="pane"),
        obj(3, "panel", "panel", "box", (1.0, 0.05, 1.0), (-0.4, 0.6, 0.5), category="panel"),
        obj(4, "glass_ball", "glass_ball", "sphere", (0.3,), (0.5, 0.0, 0.3), category="glass"),
    ]
    sun = LightSpec.of(
        "sun", T_world_light=facing((0.2, 0.5, -1.0), (0, 0, 5)), size=0.01, power=3.0, color=WHITE, visible=False
    )
    pose = look_at((0.0, -2.5, 0.8), (0.0, 0.0, 0.4))
    spec = room_spec(objects, mats, [sun], [pose], width=64, height=48, samples=4, max_bounces=4)
    assert "ior" in spec.passes and "emitter" in spec.passes
    run_worker(spec, tmp_path)
    ch = read_exr(tmp_path / "frames" / "000000.exr")
    inst = ch["instance.Y"]
    core = interior(inst)
    rgb = read_radiance(tmp_path / "frames" / "000000.exr")
    for i, key in ((2, "glass_box"), (4, "glass_ball")):
        m = core & (inst == i)
        assert m.sum() > 30, (key, m.sum())
        ior, rough = glass[key].ior, glass[key].roughness
        f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
        np.testing.assert_allclose(ch["ior.Y"][m], ior, rtol=1e-6)
        np.testing.assert_allclose(ch["roughness.Y"][m], rough, rtol=1e-6)
        for c in "RGB":
            assert (ch[f"diffuse.{c}"][m] == 0).all(), key
            np.testing.assert_allclose(ch[f"specular.{c}"][m], f0, rtol=1e-5)
        assert (ch["emitter.Y"][m] == 0).all(), key
    through = core & (inst == 2)
    assert rgb[through].mean() > 1.0  # the emissive panel (strength 5) shines through the box in the beauty
    panel = core & (inst == 3)
    assert panel.sum() > 10 and (ch["emitter.Y"][panel] == 1).all()
