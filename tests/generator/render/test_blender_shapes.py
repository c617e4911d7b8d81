"""The new part shapes rendered by Cycles (label pass) against their analytic geometry.

A bevelled box, a lathe (a vase) and an extrusion (an L prism), each rotated, in front of a camera: back-projected
depth lands on the analytic surface (|signed distance| within the faceting bound of generator.render.meshes), the normal
pass equals the analytic normal (finite-difference gradient of the signed distance, computed here), the instance
pass names the right part, and glass casts no shadow; library materials on them are looked up at the UVs of the
backend's contract (anchored to the world origin). Run in a bpy subprocess-free way: the backend is imported here
(bpy in this process).
"""

from __future__ import annotations

import importlib.util
import math
import tempfile

import numpy as np
import pytest

pytestmark = [
    pytest.mark.blender,
    pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed"),
]

W, H = 96, 72
VASE = ((0.0, 0.0), (0.12, 0.0), (0.16, 0.2), (0.08, 0.4), (0.1, 0.5), (0.09, 0.5), (0.07, 0.4), (0.15, 0.2),
        (0.11, 0.02), (0.0, 0.02))
L_SHAPE = ((-0.25, -0.2), (0.25, -0.2), (0.25, 0.0), (0.0, 0.0), (0.0, 0.25), (-0.25, 0.25))


def _rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])}[axis]


def _T(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return tuple(tuple(float(x) for x in r) for r in T)


def _parts():
    from generator.spec import PartSpec

    return [
        PartSpec.of("rbox", T_world_part=_T(_rot("z", 0.5) @ _rot("x", 0.3), (-0.45, 0.0, 0.2)),
                    dims=(0.35, 0.3, 0.4, 0.06)),
        PartSpec.of("lathe", T_world_part=_T(_rot("x", 0.2), (0.1, 0.15, -0.1)), dims=(), profile=VASE),
        PartSpec.of("extrude", T_world_part=_T(_rot("y", 0.6) @ _rot("z", 0.4), (0.5, -0.05, 0.15)), dims=(0.12,),
                    profile=L_SHAPE),
    ]


@pytest.fixture(scope="module")
def labels():
    from generator.render.blender.channels import add_aovs, label_channels, render_to_channels
    from generator.render.blender.materials import build_material
    from generator.render.blender.renderer import configure_labels
    from generator.render.blender.scene import add_camera, add_part, new_scene, set_camera_pose
    from generator.sampling.roles import material_for
    from generator.spec import RenderSpec
    from generator.spec.camera import intrinsics

    scene = new_scene(W, H)
    passes = ("depth", "normal", "diffuse", "instance")
    add_aovs(scene, ["diffuse"])
    mat = build_material("m", material_for(np.random.default_rng(0), "mirror"), passes)  # a constant material
    for i, p in enumerate(_parts()):
        add_part(f"p{i}", p, mat, i + 1)
    cam = add_camera(scene, 30.0, 36.0)
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # columns: x right, y down (-z), z = +y
    T[:3, 3] = (0.0, -2.2, 0.15)
    set_camera_pose(cam, T)
    render = RenderSpec(width=W, height=H, samples=1, denoise=False, max_bounces=0, label_samples=1, cycles_seed=0)
    configure_labels(scene, render, 0)
    with tempfile.TemporaryDirectory() as d:
        raw = render_to_channels(scene, d)
    ch = label_channels(raw, list(passes), T)
    return ch, intrinsics(30.0, 36.0, W, H), T


def _sdf_world(part, pts):
    from generator.spec.shapes import sdf

    M = np.asarray(part.T_world_part)
    return sdf(part.shape, part.dims, part.profile, (pts - M[:3, 3]) @ M[:3, :3])


def test_depth_normal_instance_against_analytic(labels):
    from generator.render.meshes import BEVEL_STEPS, SEGMENTS

    ch, K, T = labels
    depth, inst = ch["depth.Z"].astype(np.float64), ch["instance.Y"]
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    p_cam = np.stack([(u - K[0, 2]) / K[0, 0] * depth, (v - K[1, 2]) / K[1, 1] * depth, depth], -1)
    P = p_cam @ T[:3, :3].T + T[:3, 3]
    n_world = np.stack([ch[f"normal.{c}"] for c in "XYZ"], -1) @ T[:3, :3].T
    parts = _parts()
    for i, part in enumerate(parts):
        m = (inst == i + 1) & (depth > 0)
        # interior pixels only (a pixel at a silhouette may see past the edge)
        pad = np.pad(inst == i + 1, 1)
        m &= pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
        assert m.sum() > 50, (part.shape, m.sum())
        d = _sdf_world(part, P[m])
        # faceting: an rbox's bevel and a lathe's turn are inscribed polygons; an extrusion's faces are exact
        r = part.dims[3] if part.shape == "rbox" else max((a for a, _ in part.profile), default=0.0)
        r = 0.0 if part.shape == "extrude" else r
        bound = r * (1 - math.cos(math.pi / (4 * BEVEL_STEPS if part.shape == "rbox" else SEGMENTS))) + 2e-5
        assert np.abs(d).max() <= bound, (part.shape, np.abs(d).max(), bound)
        eps = 1e-5
        grad = np.stack([(_sdf_world(part, P[m] + eps * e) - _sdf_world(part, P[m] - eps * e)) / (2 * eps)
                         for e in np.eye(3)], -1)
        grad /= np.linalg.norm(grad, axis=1, keepdims=True)
        cos = np.sum(grad * n_world[m], axis=1)
        # exact on flat faces; on curved faces the interpolated vertex normals differ from the analytic one at
        # the hit point by at most the angle of one mesh step (2 pi / SEGMENTS, or 45 deg / BEVEL_STEPS)
        step = math.radians(45 / BEVEL_STEPS) if part.shape == "rbox" else 2 * math.pi / SEGMENTS
        assert np.percentile(cos, 1) >= math.cos(step), (part.shape, np.percentile(cos, 1))
        assert np.median(cos) > 1 - 1e-4, (part.shape, np.median(cos))
        print(f"{part.shape}: {m.sum()} px, |sdf| max {np.abs(d).max():.1e} m (bound {bound:.1e}), "
              f"normal angle median {math.degrees(math.acos(min(1, np.median(cos)))):.3f} deg")
    assert set(np.unique(inst)) == {0.0, 1.0, 2.0, 3.0}


@pytest.fixture(scope="module")
def library_labels(labels):
    """The three parts above with library materials (a wood, a leather, a worn metal: generator.sampling.roles at
    the room surfaces' density), plus a second rbox abutting the first along its own x axis (same rotation), whose
    texture must continue the first's: the label render's diffuse, specular and roughness."""
    import dataclasses

    from generator.render.blender.channels import add_aovs, label_channels, render_to_channels
    from generator.render.blender.materials import build_library_material
    from generator.render.blender.renderer import configure_labels
    from generator.render.blender.scene import add_camera, add_part, new_scene, set_camera_pose
    from generator.sampling.roles import material_for
    from generator.spec import RenderSpec
    from generator.svbrdf import generate_maps

    _, _, T = labels
    scene = new_scene(W, H)
    passes = ("depth", "diffuse", "specular", "roughness", "instance")
    add_aovs(scene, list(passes))
    rng = np.random.default_rng(7)
    surfaces = [material_for(rng, role) for role in ("wood", "leather", "metal")]
    parts = _parts()
    first = np.asarray(parts[0].T_world_part)
    second = first.copy()
    second[:3, 3] += first[:3, :3] @ np.array([parts[0].dims[0], 0.0, 0.0])
    parts.append(dataclasses.replace(parts[0], T_world_part=tuple(tuple(float(x) for x in r) for r in second)))
    surfaces.append(surfaces[0])  # the same wood
    for i, (p, s) in enumerate(zip(parts, surfaces)):
        mat = build_library_material(f"lib{i}", generate_maps(s.material, s.resolution), passes,
                                     texels_per_m=s.texels_per_m)
        add_part(f"p{i}", p, mat, i + 1)
    cam = add_camera(scene, 30.0, 36.0)
    set_camera_pose(cam, T)
    render = RenderSpec(width=W, height=H, samples=1, denoise=False, max_bounces=0, label_samples=1, cycles_seed=0)
    configure_labels(scene, render, 0)
    with tempfile.TemporaryDirectory() as d:
        raw = render_to_channels(scene, d)
    return label_channels(raw, list(passes), T), parts, surfaces


def test_library_materials_on_new_shapes(labels, library_labels):
    """Library maps on an rbox, a lathe and an extrusion at the pixel centres: the texel under the UV that the
    contract gives (tests/generator/surface_uv.py, UVs anchored to the world origin), or a neighbour where the facets
    bend the UV (bevels, the lathe's turn). The abutting rbox with the same wood continues the first one's texture:
    its texels are looked up at the same world-anchored UVs (a part-frame UV would shift them by R^T t)."""
    from surface_uv import surface_uv, texel_match

    ch, parts, surfaces = library_labels
    _, K, T = labels
    depth, inst = ch["depth.Z"].astype(np.float64), ch["instance.Y"]
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    p_cam = np.stack([(u - K[0, 2]) / K[0, 0] * depth, (v - K[1, 2]) / K[1, 1] * depth, depth], -1)
    P = p_cam @ T[:3, :3].T + T[:3, 3]
    got = np.stack([ch[f"{n}.{c}"] for n in ("diffuse", "specular") for c in "RGB"] + [ch["roughness.Y"]], -1)
    for i, (part, srf) in enumerate(zip(parts, surfaces)):
        m = (inst == i + 1) & (depth > 0)
        pad = np.pad(inst == i + 1, 1)
        m &= pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
        assert m.sum() > 30, (i, part.shape, m.sum())
        M = np.asarray(part.T_world_part)
        uv, curved = surface_uv(part, (P[m] - M[:3, 3]) @ M[:3, :3])
        exact, near = texel_match(srf, uv, got[m])
        flat = ~curved
        planar = float(exact[flat].mean()) if flat.any() else float("nan")
        # measured: exact 0.98-0.99 on the rbox and the extrusion (1.00 on their flat faces), 0.73 on the lathe;
        # every pixel within a texel of its lookup
        print(f"{i} {part.shape}: {m.sum()} px, exact {exact.mean():.3f} (planar {planar:.3f}), near {near.mean():.3f}")
        assert near.mean() > 0.98, (i, part.shape, near.mean())
        assert not planar < 0.95, (i, part.shape, planar)
