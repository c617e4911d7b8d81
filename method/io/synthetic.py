"""The analytic scenes of the tests, the examples and the geometry benchmark: exact ray casting, no renderer.

A scene is a list of primitives in world coordinates (metres, z up): the inside of an axis-aligned room
box, axis-aligned boxes and spheres seen from outside, and infinite planes. Rays go through the pixel
centres of an OpenCV camera (integer pixel centres, ``method.geometry.projection.pixel_rays``); every
pixel sees the nearest surface in front of the camera, its depth is z along the optical axis (0 where
nothing is hit), its normal is unit length and faces the camera.

Scenes: :func:`box_room` (4 × 3 × 2.5 m, two boxes and a sphere: every view constrains all 6 DOF),
:func:`orbit_room` (4 × 4 × 2.5 m with one box), :func:`box_interior` (an empty box) and
:func:`single_plane` (degenerate for point-to-plane ICP). Paths: :func:`orbit_trajectory` (smooth) and
:func:`jerky_trajectory` (a random direction every frame, fixed step sizes) and :func:`handheld_trajectory` (a
long loop around the room with a hand's smooth wobble). :func:`scene_frames` turns
a scene and poses into :class:`~method.structures.rgbdimages.RGBDImages` with a procedural colour;
:func:`room_frames` is the orbit of :func:`orbit_room` used by the examples and fusion timing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from method._check import check_shape
from method.geometry.projection import pixel_rays
from method.structures.rgbdimages import RGBDImages

__all__ = ["Primitive", "box_room", "orbit_room", "box_interior", "single_plane", "intrinsics", "look_at", "render",
           "colour", "surface_distance", "scene_frames", "orbit_trajectory", "jerky_trajectory", "handheld_trajectory",
           "room_frames",
           "ROOM", "OBJECT"]

_NO_HIT = float("inf")
_DIR_EPS = 1e-12
"""Ray direction components (and plane incidence cosines) below this are treated as this (no division by 0)."""

ROOM = ((-2.0, -2.0, 0.0), (2.0, 2.0, 2.5))
"""Inside of :func:`orbit_room` (m)."""
OBJECT = ((-0.4, -0.4, 0.0), (0.4, 0.4, 0.8))
"""The box inside :func:`orbit_room` (m)."""


@dataclasses.dataclass(frozen=True)
class Primitive:
    """kind: "room" (inside of a box), "box" (outside), "sphere" or "plane"; params in metres."""

    kind: str
    params: tuple[float, ...]
    """room/box: (xmin, ymin, zmin, xmax, ymax, zmax); sphere: (cx, cy, cz, radius);
    plane: (nx, ny, nz, d) for n·x = d."""


def box_room() -> list[Primitive]:
    """A 4 × 3 × 2.5 m room with two boxes and a sphere: every view of it constrains all 6 DOF."""
    return [
        Primitive("room", (-2.0, -1.5, 0.0, 2.0, 1.5, 2.5)),
        Primitive("box", (0.6, 0.3, 0.0, 1.2, 0.9, 0.7)),
        Primitive("box", (-1.3, -1.0, 0.0, -0.7, -0.2, 1.1)),
        Primitive("sphere", (0.2, -0.8, 0.5, 0.35)),
    ]


def orbit_room() -> list[Primitive]:
    """The room of :func:`room_frames`: the inside of :data:`ROOM` with the box :data:`OBJECT`."""
    return [Primitive("room", ROOM[0] + ROOM[1]), Primitive("box", OBJECT[0] + OBJECT[1])]


def box_interior(lo=(-1.0, -1.0, 0.0), hi=(1.0, 1.0, 2.0)) -> list[Primitive]:
    """The inside of the box [lo, hi] alone (three faces and their creases from a corner view)."""
    return [Primitive("room", tuple(lo) + tuple(hi))]


def single_plane() -> list[Primitive]:
    """The plane z = 0 only (point-to-plane ICP cannot fix in-plane translation and rotation about z)."""
    return [Primitive("plane", (0.0, 0.0, 1.0, 0.0))]


def intrinsics(H: int, W: int, fov_x_deg: float = 70.0, *, dtype=torch.float32, device=None) -> torch.Tensor:
    """(3, 3) OpenCV K of a centred pinhole camera: fx = fy = (W/2)/tan(fov_x/2), cx = W/2 − 0.5, cy = H/2 − 0.5."""
    fx = 0.5 * W / math.tan(math.radians(fov_x_deg) / 2)
    return torch.tensor([[fx, 0.0, W / 2 - 0.5], [0.0, fx, H / 2 - 0.5], [0.0, 0.0, 1.0]], dtype=dtype, device=device)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> torch.Tensor:
    """OpenCV ``T_world_cam`` (4, 4) float64 of a camera at ``eye`` (3,) looking at ``target`` (3,), world ``up``.

    Camera z points at the target, x = z × up (image right), y = z × x (image down).

    Example:
        >>> T = look_at((0.0, 0.0, 1.0), (1.0, 0.0, 1.0))
        >>> T[:3, 2].tolist(), T[:3, 1].tolist()  # forward = +x, down = −z
        ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0])
    """
    eye = torch.as_tensor(eye, dtype=torch.float64)
    target = torch.as_tensor(target, dtype=torch.float64)
    z = (target - eye) / (target - eye).norm()
    x = torch.linalg.cross(z, torch.as_tensor(up, dtype=torch.float64))
    x = x / x.norm()
    T = torch.eye(4, dtype=torch.float64)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, torch.linalg.cross(z, x), z, eye
    return T


def _slabs(o, d, lo, hi):
    """Slab entry/exit parameters and the axis of each, for rays o + t d (..., 3) and a box [lo, hi]."""
    inv = 1.0 / torch.where(d.abs() < _DIR_EPS, torch.full_like(d, _DIR_EPS), d)
    t1, t2 = (lo - o) * inv, (hi - o) * inv
    tmin, tmax = torch.minimum(t1, t2), torch.maximum(t1, t2)
    t_in, ax_in = tmin.max(-1)
    t_out, ax_out = tmax.min(-1)
    return t_in, ax_in, t_out, ax_out


def _axis_normal(d, axis):
    """−sign(d_axis) e_axis: the normal of an axis-aligned face facing the incoming ray."""
    n = torch.zeros_like(d)
    comp = torch.gather(d, -1, axis[..., None])
    return n.scatter(-1, axis[..., None], -torch.sign(comp))


def _hit(prim: Primitive, o, d):
    """Ray parameter t (...,), facing normal (..., 3) and hit mask (...,) of one primitive."""
    p = torch.tensor(prim.params, dtype=d.dtype, device=d.device)
    if prim.kind in ("room", "box"):
        t_in, ax_in, t_out, ax_out = _slabs(o, d, p[:3], p[3:])
        if prim.kind == "room":
            return t_out, _axis_normal(d, ax_out), (t_in < 0) & (t_out > 0)  # camera inside the room
        return t_in, _axis_normal(d, ax_in), (t_in > 0) & (t_in < t_out)
    if prim.kind == "sphere":
        c, r = p[:3], p[3]
        oc = o - c
        a = (d * d).sum(-1)
        bq = (oc * d).sum(-1)
        disc = bq * bq - a * ((oc * oc).sum(-1) - r * r)
        t_near = (-bq - disc.clamp_min(0).sqrt()) / a
        t_far = (-bq + disc.clamp_min(0).sqrt()) / a
        t = torch.where(t_near > 0, t_near, t_far)  # from inside the sphere, the far root
        n = torch.nn.functional.normalize(o + t[..., None] * d - c, dim=-1)
        n = n * (-torch.sign((n * d).sum(-1)))[..., None]  # facing the camera
        return t, n, (disc > 0) & (t > 0)
    if prim.kind == "plane":
        nrm, off = p[:3] / p[:3].norm(), p[3] / p[:3].norm()
        den = (d * nrm).sum(-1)
        t = (off - (o * nrm).sum(-1)) / torch.where(den.abs() < _DIR_EPS, torch.full_like(den, _DIR_EPS), den)
        return t, (-torch.sign(den))[..., None] * nrm.expand_as(d), (t > 0) & (den.abs() >= _DIR_EPS)
    raise ValueError(f"scene: unknown primitive kind {prim.kind!r}")


def render(scene: list[Primitive], T_world_cam: torch.Tensor, K: torch.Tensor, H: int, W: int
           ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Ray-cast a scene.

    Args:
        scene: primitives.
        T_world_cam: (B, 4, 4) camera poses (camera-to-world).
        K: (B, 3, 3) or (3, 3) intrinsics.
        H, W: image size.

    Returns:
        depth (B, H, W, 1) (z, m; 0 where nothing is hit), normals_cam (B, H, W, 3) (unit, towards the camera,
        0 where nothing is hit), valid (B, H, W) bool.

    Example:
        >>> K = intrinsics(3, 4, dtype=torch.float64)
        >>> depth, n, ok = render(single_plane(), look_at((0.0, 0.0, 2.0), (0.0, 0.001, 0.0))[None], K, 3, 4)
        >>> round(depth[0, 1, 1, 0].item(), 3), n[0, 1, 1, 2].item() < -0.99  # facing the camera: n_z < 0
        (2.0, True)
    """
    check_shape(T_world_cam, "B 4 4", "T_world_cam")
    B = T_world_cam.shape[0]
    K = K.to(T_world_cam.dtype).expand(B, 3, 3)
    d_cam = pixel_rays(K, H, W)  # (B, H, W, 3), z = 1 ⇒ the ray parameter is the depth
    R = T_world_cam[:, None, None, :3, :3]
    d = (R @ d_cam[..., None])[..., 0]  # world directions
    o = T_world_cam[:, None, None, :3, 3].expand_as(d)
    best_t = torch.full(d.shape[:-1], _NO_HIT, dtype=d.dtype, device=d.device)
    best_n = torch.zeros_like(d)
    for prim in scene:
        t, n, hit = _hit(prim, o, d)
        closer = hit & (t < best_t)
        best_t = torch.where(closer, t, best_t)
        best_n = torch.where(closer[..., None], n, best_n)
    valid = torch.isfinite(best_t)
    depth = torch.where(valid, best_t, torch.zeros_like(best_t))[..., None]
    normals_cam = (R.transpose(-1, -2) @ best_n[..., None])[..., 0]
    return depth, normals_cam, valid


def surface_distance(scene: list[Primitive], points_world: torch.Tensor) -> torch.Tensor:
    """Unsigned distance (m) from world points (N, 3) to the nearest surface of a scene: (N,).

    Exact for every primitive (|signed distance| of a box — the room's inside shares its faces —, of a sphere
    and of a plane), so a reconstructed point's value is its true surface error, independent of how the
    ground truth is sampled. Faces hidden by other primitives (a box's base on the floor) count as surface.

    Example:
        >>> surface_distance(box_room(), torch.tensor([[0.0, 0.0, 2.4], [1.5, 0.6, 0.3]], dtype=torch.float64))
        tensor([0.1000, 0.3000], dtype=torch.float64)
    """
    check_shape(points_world, "N 3", "points_world")
    best = torch.full(points_world.shape[:1], _NO_HIT, dtype=points_world.dtype, device=points_world.device)
    for prim in scene:
        par = torch.tensor(prim.params, dtype=points_world.dtype, device=points_world.device)
        if prim.kind in ("room", "box"):
            centre, half = 0.5 * (par[:3] + par[3:]), 0.5 * (par[3:] - par[:3])
            e = (points_world - centre).abs() - half  # (N, 3) > 0 outside along an axis
            d = e.clamp_min(0).norm(dim=-1) + e.max(-1).values.clamp_max(0)  # signed distance to the box
        elif prim.kind == "sphere":
            d = (points_world - par[:3]).norm(dim=-1) - par[3]
        elif prim.kind == "plane":
            d = (points_world @ par[:3] - par[3]) / par[:3].norm()
        else:
            raise ValueError(f"scene: unknown primitive kind {prim.kind!r}")
        best = torch.minimum(best, d.abs())
    return best


def colour(points_world: torch.Tensor) -> torch.Tensor:
    """Procedural linear colour (..., 3) in [0.1, 0.9] of world points (..., 3): smooth stripes."""
    p = points_world
    s = torch.stack([torch.sin(3.1 * p[..., 0] + 1.3 * p[..., 2]), torch.sin(2.3 * p[..., 1] - 2.9 * p[..., 2]),
                     torch.cos(1.7 * p[..., 0] + 2.1 * p[..., 1])], -1)
    return 0.5 + 0.4 * s


def scene_frames(scene: list[Primitive], T_world_cam: torch.Tensor, H: int, W: int, *, fov_x_deg: float = 70.0,
                 dtype=torch.float32, device=None) -> RGBDImages:
    """RGBDImages (1, L, H, W) of a scene seen from poses (L, 4, 4), with exact depth and :func:`colour`.

    Rendered in float64 and cast to ``dtype``; K is :func:`intrinsics`; the ground-truth poses are attached.
    """
    check_shape(T_world_cam, "L 4 4", "T_world_cam")
    T = T_world_cam.to(torch.float64)
    K = intrinsics(H, W, fov_x_deg, dtype=torch.float64)
    depth, _, valid = render(scene, T, K, H, W)
    rays_world = (T[:, None, None, :3, :3] @ pixel_rays(K[None], H, W)[..., None])[..., 0]  # (L, H, W, 3)
    p = T[:, None, None, :3, 3] + depth * rays_world
    rgb = torch.where(valid[..., None], colour(p), torch.zeros_like(p))
    K4 = torch.eye(4, dtype=torch.float64)
    K4[:3, :3] = K
    cast = dict(dtype=dtype, device=device)
    return RGBDImages(rgb[None].to(**cast), depth[None].to(**cast), K4[None, None].to(**cast), T[None].to(**cast))


def orbit_trajectory(n: int, *, radius: float = 1.5, height: float = 1.4, step_deg: float = 1.5,
                     start_deg: float = 200.0, dtype=torch.float32, device=None) -> torch.Tensor:
    """(n, 4, 4) camera-to-world poses circling the room centre on an ellipse (radius × 0.8·radius), looking
    at (0, 0, 0.5).

    Consecutive frames differ by ``step_deg`` of yaw and radius·step of translation (a hand-held pace:
    1.5° and 4 cm by default). The view holds the floor, walls, both boxes and the sphere of :func:`box_room`.
    """
    poses = []
    for i in range(n):
        a = math.radians(start_deg + step_deg * i)
        poses.append(look_at((radius * math.cos(a), 0.8 * radius * math.sin(a), height), (0.0, 0.0, 0.5)))
    return torch.stack(poses).to(dtype=dtype, device=device)


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix (angles < π)."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    a = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w * (0.5 / np.sinc(a / np.pi)) if a > 1e-12 else 0.5 * w


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def jerky_trajectory(n: int, step_deg: float, step_m: float, rng: np.random.Generator, *,
                     start: torch.Tensor | None = None, dtype=torch.float32, device=None) -> torch.Tensor:
    """(n, 4, 4) poses whose every frame-to-frame motion is exactly ``step_deg`` of rotation and ``step_m`` of
    camera travel, each in a fresh random direction (a hand-held camera shaken hard).

    Frame i+1: R ← Rot(a, step_deg)·R and c ← c + step_m·u, with the axis a and the direction u drawn
    uniformly on the sphere from ``rng`` and flipped where they point away from the start pose (a ≠ the
    side that increases the rotation offset from the start, u ≠ the side that increases the distance from
    it): the path stays within about one step of ``start`` (default: the first pose of
    :func:`orbit_trajectory`, which sees all of :func:`box_room`) instead of drifting out of the room.
    """
    T0 = (orbit_trajectory(1, dtype=torch.float64)[0] if start is None else start.to(torch.float64)).numpy()
    R, c = T0[:3, :3].copy(), T0[:3, 3].copy()
    poses = []
    for _ in range(n):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, c
        poses.append(T)
        a, u = _unit(rng), _unit(rng)
        if a @ _rotvec(R @ T0[:3, :3].T) > 0:
            a = -a
        if u @ (c - T0[:3, 3]) > 0:
            u = -u
        R = _axis_angle(a, math.radians(step_deg)) @ R
        c = c + step_m * u
    return torch.as_tensor(np.stack(poses), dtype=dtype, device=device)


HANDHELD_WOBBLE_M = 0.03
"""Amplitude (m) of each of the hand-held path's three position wobbles (:func:`handheld_trajectory`)."""
HANDHELD_WOBBLE_DEG = 2.0
"""Amplitude (degrees) of each of its three viewing-direction wobbles."""
HANDHELD_PERIODS = (23.0, 61.0)
"""Range (frames) of the wobbles' periods: 0.8–2 s at 30 frames/s, a hand's sway."""


def handheld_trajectory(n: int, rng: np.random.Generator, *, step_deg: float = 1.2, radius: float = 1.5,
                        height: float = 1.4, start_deg: float = 200.0, dtype=torch.float32,
                        device=None) -> torch.Tensor:
    """(n, 4, 4) camera-to-world poses of a hand-held loop around :func:`box_room`: :func:`orbit_trajectory`'s
    ellipse (``step_deg`` of yaw per frame: 300 frames make one full turn at 1.2°) with a smooth wobble.

    The eye moves by the sum, per axis, of sinusoids of amplitude :data:`HANDHELD_WOBBLE_M` and the looked-at
    point by ones of an angle :data:`HANDHELD_WOBBLE_DEG` at the eye's distance, with periods drawn uniformly in
    :data:`HANDHELD_PERIODS` frames and random phases from ``rng`` (the only randomness): consecutive frames move
    by about 1.2° and 3 cm plus up to ~0.5° and 0.8 cm of wobble, like a hand-held camera walked around a room.
    """
    periods = rng.uniform(*HANDHELD_PERIODS, size=(2, 3))
    phases = rng.uniform(0.0, 2 * math.pi, size=(2, 3))
    poses = []
    for i in range(n):
        a = math.radians(start_deg + step_deg * i)
        eye = np.array([radius * math.cos(a), 0.8 * radius * math.sin(a), height])
        target = np.array([0.0, 0.0, 0.5])
        wob = np.sin(2 * math.pi * i / periods + phases)  # (2, 3) in [-1, 1]
        eye = eye + HANDHELD_WOBBLE_M * wob[0]
        target = target + np.linalg.norm(target - eye) * math.tan(math.radians(HANDHELD_WOBBLE_DEG)) * wob[1]
        poses.append(look_at(tuple(eye), tuple(target)))
    return torch.stack(poses).to(dtype=dtype, device=device)


def room_frames(H: int = 240, W: int = 320, L: int = 8, *, step_deg: float = 5.0, orbit_m: float = 1.2,
                fov_deg: float = 70.0, dtype=torch.float32, device=None) -> RGBDImages:
    """L frames (B = 1) of :func:`orbit_room` on a circular orbit, with ground-truth poses and exact z-depth.

    The camera orbits the centre at radius ``orbit_m`` and height 1.2 m, looking at (0, 0, 0.5); frame l
    sits at angle ``l · step_deg``. K is :func:`intrinsics` (cx = (W − 1)/2, cy = (H − 1)/2).
    """
    poses = []
    for i in range(L):
        a = math.radians(i * step_deg)
        poses.append(look_at((orbit_m * math.cos(a), orbit_m * math.sin(a), 1.2), (0.0, 0.0, 0.5)))
    return scene_frames(orbit_room(), torch.stack(poses), H, W, fov_x_deg=fov_deg, dtype=dtype, device=device)
