"""Analytic test scenes ray-cast into exact depth, vertex and normal maps (for tests and the geometry benchmark).

A scene is a list of primitives in world coordinates (metres): the inside of an axis-aligned room box,
axis-aligned boxes and spheres seen from outside, and infinite planes. Rays go through the pixel centres
of an OpenCV camera (integer pixel centres, depth = z along the optical axis); every pixel sees the
nearest surface in front of the camera. Normals are unit length and point towards the camera side of
the surface.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from method._check import check_shape

__all__ = ["Primitive", "box_room", "single_plane", "render", "intrinsics", "orbit_trajectory"]

_NO_HIT = float("inf")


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


def single_plane() -> list[Primitive]:
    """The plane z = 0 only (point-to-plane ICP cannot fix in-plane translation and rotation about z)."""
    return [Primitive("plane", (0.0, 0.0, 1.0, 0.0))]


def intrinsics(H: int, W: int, fov_x_deg: float = 70.0, *, dtype=torch.float32, device=None) -> torch.Tensor:
    """(3, 3) OpenCV K of a centred pinhole camera with horizontal field of view ``fov_x_deg``."""
    fx = 0.5 * W / math.tan(math.radians(fov_x_deg) / 2)
    return torch.tensor([[fx, 0.0, W / 2 - 0.5], [0.0, fx, H / 2 - 0.5], [0.0, 0.0, 1.0]], dtype=dtype, device=device)


def _slabs(o, d, lo, hi):
    """Slab entry/exit parameters and the axis of each, for rays o + t d (..., 3) and a box [lo, hi]."""
    inv = 1.0 / torch.where(d.abs() < 1e-12, torch.full_like(d, 1e-12), d)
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
    """
    check_shape(T_world_cam, "B 4 4", "T_world_cam")
    B = T_world_cam.shape[0]
    K = K.expand(B, 3, 3)
    dtype, device = T_world_cam.dtype, T_world_cam.device
    v, u = torch.meshgrid(torch.arange(H, dtype=dtype, device=device), torch.arange(W, dtype=dtype, device=device),
                          indexing="ij")
    yn = (v[None] - K[:, 1, 2, None, None]) / K[:, 1, 1, None, None]
    xn = (u[None] - K[:, 0, 2, None, None]) / K[:, 0, 0, None, None]
    d_cam = torch.stack([xn, yn, torch.ones_like(xn)], -1)  # (B, H, W, 3), z = 1 ⇒ ray parameter = depth
    R = T_world_cam[:, None, None, :3, :3]
    d = (R @ d_cam[..., None])[..., 0]  # world directions
    o = T_world_cam[:, None, None, :3, 3].expand_as(d)
    best_t = torch.full(d.shape[:-1], _NO_HIT, dtype=dtype, device=device)
    best_n = torch.zeros_like(d)
    for prim in scene:
        p = torch.tensor(prim.params, dtype=dtype, device=device)
        if prim.kind in ("room", "box"):
            t_in, ax_in, t_out, ax_out = _slabs(o, d, p[:3], p[3:])
            if prim.kind == "room":
                t, n = t_out, _axis_normal(d, ax_out)
                hit = (t_in < 0) & (t_out > 0)  # camera inside the room
            else:
                t, n = t_in, _axis_normal(d, ax_in)
                hit = (t_in > 0) & (t_in < t_out)
        elif prim.kind == "sphere":
            c, r = p[:3], p[3]
            oc = o - c
            a = (d * d).sum(-1)
            bq = (oc * d).sum(-1)
            disc = bq * bq - a * ((oc * oc).sum(-1) - r * r)
            t_near = (-bq - disc.clamp_min(0).sqrt()) / a
            t_far = (-bq + disc.clamp_min(0).sqrt()) / a
            t = torch.where(t_near > 0, t_near, t_far)  # from inside the sphere, the far root
            hit = (disc > 0) & (t > 0)
            n = torch.nn.functional.normalize(o + t[..., None] * d - c, dim=-1)
            n = n * (-torch.sign((n * d).sum(-1)))[..., None]  # facing the camera
        elif prim.kind == "plane":
            nrm, off = p[:3] / p[:3].norm(), p[3] / p[:3].norm()
            den = (d * nrm).sum(-1)
            t = (off - (o * nrm).sum(-1)) / torch.where(den.abs() < 1e-12, torch.full_like(den, 1e-12), den)
            hit = (t > 0) & (den.abs() >= 1e-12)
            n = (-torch.sign(den))[..., None] * nrm.expand_as(d)
        else:
            raise ValueError(f"scene: unknown primitive kind {prim.kind!r}")
        closer = hit & (t < best_t)
        best_t = torch.where(closer, t, best_t)
        best_n = torch.where(closer[..., None], n, best_n)
    valid = torch.isfinite(best_t)
    depth = torch.where(valid, best_t, torch.zeros_like(best_t))[..., None]
    normals_cam = (R.transpose(-1, -2) @ best_n[..., None])[..., 0]
    return depth, normals_cam, valid


def orbit_trajectory(n: int, *, radius: float = 1.5, height: float = 1.4, step_deg: float = 1.5,
                     start_deg: float = 200.0, dtype=torch.float32, device=None) -> torch.Tensor:
    """(n, 4, 4) camera-to-world poses circling the room centre at ``radius`` (m), looking at (0, 0, 0.5).

    Consecutive frames differ by ``step_deg`` of yaw and radius·step of translation (a hand-held pace:
    1.5° and 4 cm by default). The view holds the floor, walls, both boxes and the sphere of :func:`box_room`.
    """
    poses = []
    look = torch.tensor([0.0, 0.0, 0.5], dtype=torch.float64)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    for i in range(n):
        a = math.radians(start_deg + step_deg * i)
        pos = torch.tensor([radius * math.cos(a), 0.8 * radius * math.sin(a), height], dtype=torch.float64)
        fwd = look - pos
        fwd = fwd / fwd.norm()  # camera z (OpenCV forward)
        right = torch.linalg.cross(fwd, up)
        right = right / right.norm()  # camera x
        down = torch.linalg.cross(fwd, right)  # camera y
        T = torch.eye(4, dtype=torch.float64)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, down, fwd, pos
        poses.append(T)
    return torch.stack(poses).to(dtype=dtype, device=device)
