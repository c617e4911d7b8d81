"""An analytic synthetic scene: a box room with a box inside, ray-cast exactly (no renderer needed).

Used by the examples (when no ``--data`` is given) and for timing fusion; tests build their own scenes.
World frame: z up, metres. The room is the inside of [−2, 2] × [−2, 2] × [0, 2.5]; the object is the
outside of [−0.4, 0.4] × [−0.4, 0.4] × [0, 0.8]. The camera orbits the centre at radius ``orbit_m``
and height 1.2 m, looking at (0, 0, 0.5); frame l sits at angle ``l · step_deg``.
"""

from __future__ import annotations

import math

import torch

from method.geometry.projection import pixel_rays
from method.structures.rgbdimages import RGBDImages

__all__ = ["look_at", "room_frames", "ROOM", "OBJECT"]

ROOM = ((-2.0, -2.0, 0.0), (2.0, 2.0, 2.5))
OBJECT = ((-0.4, -0.4, 0.0), (0.4, 0.4, 0.8))


def look_at(eye: torch.Tensor, target: torch.Tensor, up=(0.0, 0.0, 1.0)) -> torch.Tensor:
    """OpenCV ``T_world_cam`` (4, 4) of a camera at ``eye`` (3,) looking at ``target`` (3,), world z up."""
    z = target - eye
    z = z / z.norm()
    x = torch.linalg.cross(z, torch.tensor(up, dtype=eye.dtype, device=eye.device))
    x = x / x.norm()
    y = torch.linalg.cross(z, x)  # down in the image
    T = torch.eye(4, dtype=eye.dtype, device=eye.device)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def _slab(o, d, lo, hi):
    """Entry and exit ray parameters (…,) of rays o + t d through the axis-aligned box [lo, hi]."""
    inv = 1.0 / torch.where(d.abs() < 1e-12, torch.full_like(d, 1e-12), d)
    t0, t1 = (lo - o) * inv, (hi - o) * inv
    return torch.minimum(t0, t1).amax(-1), torch.maximum(t0, t1).amin(-1)


def _colour(p: torch.Tensor) -> torch.Tensor:
    """Procedural linear colour (…, 3) in [0.1, 0.9] of world points p (…, 3): smooth stripes."""
    s = torch.stack([torch.sin(3.1 * p[..., 0] + 1.3 * p[..., 2]), torch.sin(2.3 * p[..., 1] - 2.9 * p[..., 2]),
                     torch.cos(1.7 * p[..., 0] + 2.1 * p[..., 1])], -1)
    return 0.5 + 0.4 * s


def room_frames(H: int = 240, W: int = 320, L: int = 8, *, step_deg: float = 5.0, orbit_m: float = 1.2,
                fov_deg: float = 70.0, dtype=torch.float32, device=None) -> RGBDImages:
    """L frames (B = 1) of the analytic room, with ground-truth poses and exact z-depth.

    Returns:
        RGBDImages (1, L, H, W); K has fx = fy = (W/2)/tan(fov/2), cx = (W − 1)/2, cy = (H − 1)/2.
    """
    f = (W / 2) / math.tan(math.radians(fov_deg) / 2)
    K = torch.tensor([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]], dtype=torch.float64)
    rays_cam = pixel_rays(K[None], H, W)[0]  # (H, W, 3), z = 1
    room_lo, room_hi = torch.tensor(ROOM[0], dtype=torch.float64), torch.tensor(ROOM[1], dtype=torch.float64)
    obj_lo, obj_hi = torch.tensor(OBJECT[0], dtype=torch.float64), torch.tensor(OBJECT[1], dtype=torch.float64)
    rgbs, depths, poses = [], [], []
    for i in range(L):
        a = math.radians(i * step_deg)
        eye = torch.tensor([orbit_m * math.cos(a), orbit_m * math.sin(a), 1.2], dtype=torch.float64)
        T = look_at(eye, torch.tensor([0.0, 0.0, 0.5], dtype=torch.float64))
        d = rays_cam @ T[:3, :3].T  # (H, W, 3): depth-t parametrisation, p = eye + t d has z_cam = t
        _, t_room = _slab(eye, d, room_lo, room_hi)
        t_in, t_out = _slab(eye, d, obj_lo, obj_hi)
        hit_obj = (t_in <= t_out) & (t_in > 0)
        t = torch.where(hit_obj, t_in, t_room)
        p = eye + t[..., None] * d
        rgbs.append(_colour(p))
        depths.append(t[..., None])
        poses.append(T)
    K4 = torch.eye(4, dtype=torch.float64)
    K4[:3, :3] = K
    cast = dict(dtype=dtype, device=device)
    return RGBDImages(torch.stack(rgbs)[None].to(**cast), torch.stack(depths)[None].to(**cast),
                      K4[None, None].to(**cast), torch.stack(poses)[None].to(**cast))
