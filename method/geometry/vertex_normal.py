"""Vertex and normal maps of depth images (central differences), batched and differentiable.

Normals point towards the camera (n · v < 0 for a visible surface point v) and are unit length where
valid, 0 elsewhere. A pixel's normal is valid only if the pixel and its four neighbours have depth, it
is not on the image border, no neighbour jumps in depth by more than ``max_depth_jump`` (relative) —
a depth discontinuity — and, if ``max_bend_deg`` is given, the one-sided differences on either side
bend by at most that angle (masks creases such as box edges, where a central difference mixes two
faces; off by default because sensor noise makes one-sided differences of real depth unreliable).
With ``one_sided=True`` a pixel needs only one counting neighbour per axis: where the other is missing (the
border, a hole, a depth jump) the one-sided difference takes the central one's place.

Two layouts of the same maps: channel-last (B, H, W, 3) (:func:`vertex_map`, :func:`normal_map`), and
channel-first planes (B, 3, H, W) (:func:`vertex_planes`, :func:`normal_planes`), which is where the work is
done: on CPU, element-wise ops and reductions over a trailing axis of size 3 run several times slower than
the same ops over whole planes (docs/methods.md, *Structures*). The channel-last functions wrap the planes.
"""

from __future__ import annotations

import math

import torch

from method._check import check_shape
from method.geometry.projection import pixel_ray_planes, unproject_depth

__all__ = ["vertex_map", "vertex_planes", "normal_map", "normal_planes", "NORMAL_EPS", "DEFAULT_MAX_DEPTH_JUMP"]

NORMAL_EPS = 1e-20
"""Squared-norm floor of the cross product: normals whose |dx × dy|² is below it are marked invalid
(and divided by the floor, never by 0, so gradients stay finite)."""

DEFAULT_MAX_DEPTH_JUMP = 0.05
"""|z_neighbour − z_centre| > 0.05·z_centre marks a depth discontinuity. A plane reaches this slope only
beyond ~86° of incidence at f = 300 px (Δz/z per pixel ≈ tan θ / f)."""


def vertex_map(depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Camera-frame vertex map: the point each pixel sees.

    Args:
        depth: (B, H, W, 1) z-depth in metres (0 = hole).
        K: (B, 3, 3) intrinsics (OpenCV, integer pixel centres).

    Returns:
        (B, H, W, 3) points_cam, 0 at holes. Valid pixels are ``depth[..., 0] > 0``.
    """
    return unproject_depth(depth, K)


def vertex_planes(depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """:func:`vertex_map` as channel-first planes: depth (B, H, W) z-depth (m) → (B, 3, H, W) points_cam."""
    check_shape(depth, "B H W", "depth")
    xn, yn = pixel_ray_planes(K, depth.shape[1], depth.shape[2])  # (B, H, W) each
    return torch.stack([depth * xn, depth * yn, depth], dim=1)


def normal_map(
    vertices: torch.Tensor,
    valid: torch.Tensor,
    *,
    max_depth_jump: float = DEFAULT_MAX_DEPTH_JUMP,
    max_bend_deg: float | None = None,
    one_sided: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Normals by central differences of a vertex map.

    n = normalize((V[v+1,u] − V[v−1,u]) × (V[v,u+1] − V[v,u−1])), which faces the camera in OpenCV axes.

    Args:
        vertices: (B, H, W, 3) camera-frame points (from :func:`vertex_map`).
        valid: (B, H, W) bool, pixels with depth.
        max_depth_jump: relative depth change to a 4-neighbour that counts as a discontinuity.
        max_bend_deg: if given, also invalid where the forward and backward differences (along u or v)
            differ in direction by more than this angle (creases). Collinear on any plane, so planes pass.
        one_sided: where only one neighbour along an axis counts (the image border, a hole, a depth jump),
            use that one-sided difference (V[u+1] − V[u] or V[u] − V[u−1]) instead of marking the pixel
            invalid; a pixel then needs one neighbour per axis. The crease test applies where both count.
            First-order accurate there (central differences are second-order).

    Returns:
        normals (B, H, W, 3) unit, camera frame, 0 where invalid; valid (B, H, W) bool.
    """
    check_shape(vertices, "B H W 3", "vertices")
    N, ok = normal_planes(vertices.permute(0, 3, 1, 2).contiguous(), valid, max_depth_jump=max_depth_jump,
                          max_bend_deg=max_bend_deg, one_sided=one_sided)
    return N.permute(0, 2, 3, 1).contiguous(), ok


def normal_planes(
    vertices: torch.Tensor,
    valid: torch.Tensor,
    *,
    max_depth_jump: float = DEFAULT_MAX_DEPTH_JUMP,
    max_bend_deg: float | None = None,
    one_sided: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`normal_map` on channel-first planes: vertices (B, 3, H, W) → normals (B, 3, H, W), valid (B, H, W)."""
    check_shape(vertices, "B 3 H W", "vertices")
    B, _, H, W = vertices.shape
    check_shape(valid, f"{B} {H} {W}", "valid")
    if one_sided:
        return _one_sided_normals(vertices, valid, max_depth_jump, max_bend_deg)
    if H < 3 or W < 3:  # no interior pixel
        return torch.zeros_like(vertices), torch.zeros_like(valid)
    # every quantity on the interior (…, H−2, W−2), read through slices: the border has no central difference
    inner = lambda x, dv, du: x[..., 1 + dv:H - 1 + dv, 1 + du:W - 1 + du]  # noqa: E731  neighbour (dv, du)
    centre = inner(vertices, 0, 0)
    z = centre[:, 2].detach()
    ok = inner(valid, 0, 0).clone()
    for nbv in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        ok &= inner(valid, *nbv)
        ok &= (inner(vertices, *nbv)[:, 2].detach() - z).abs() <= max_depth_jump * z
    right, left, down, up = (inner(vertices, 0, 1), inner(vertices, 0, -1), inner(vertices, 1, 0),
                             inner(vertices, -1, 0))
    if max_bend_deg is not None:
        for fwd, bwd in ((right - centre, centre - left), (down - centre, centre - up)):
            ok &= _straight(fwd, bwd, max_bend_deg)
    n, ok = _unit_normals(down - up, right - left, ok)  # (B, 3, H−2, W−2)
    return torch.nn.functional.pad(n, (1, 1, 1, 1)), torch.nn.functional.pad(ok, (1, 1, 1, 1))


def _straight(fwd: torch.Tensor, bwd: torch.Tensor, max_bend_deg: float) -> torch.Tensor:
    """(B, ...) bool: the forward and backward differences (B, 3, ...) bend by at most ``max_bend_deg`` (no crease)."""
    fwd, bwd = fwd.detach(), bwd.detach()
    norm = lambda x: (x * x).sum(1).sqrt()  # noqa: E731  (linalg's norm over dim 1 is much slower here)
    return (fwd * bwd).sum(1) >= math.cos(math.radians(max_bend_deg)) * norm(fwd) * norm(bwd)


def _unit_normals(d_v: torch.Tensor, d_u: torch.Tensor, ok: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit normals d_v × d_u (B, 3, ...) (facing the camera) of the row and column differences, 0 and invalid
    where ``ok`` (B, ...) is False or |d_v × d_u|² ≤ NORMAL_EPS; the valid mask."""
    a0, a1, a2 = d_v.unbind(1)
    b0, b1, b2 = d_u.unbind(1)
    n = torch.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], dim=1)
    sq = (n * n).sum(1, keepdim=True)
    ok = ok & (sq[:, 0].detach() > NORMAL_EPS)
    n = n / sq.clamp_min(NORMAL_EPS).sqrt()
    return torch.where(ok[:, None], n, torch.zeros_like(n)), ok


def _one_sided_normals(vertices, valid, max_depth_jump, max_bend_deg):
    """:func:`normal_planes` with ``one_sided=True``."""
    z = vertices[:, 2].detach()
    H, W = vertices.shape[-2:]
    pad_v, pad_ok = (torch.nn.functional.pad(x, (1, 1, 1, 1)) for x in (vertices, valid))  # padded once
    shift = lambda x, dv, du: x[..., 1 + dv:1 + dv + H, 1 + du:1 + du + W]  # noqa: E731  x[v + dv, u + du], 0 outside

    def counts(nb, offset):  # the neighbour nb (shifted by offset) exists, has depth and no jump
        return shift(pad_ok, *offset) & ((nb[:, 2].detach() - z).abs() <= max_depth_jump * z)

    diffs, ok = [], valid.clone()
    for fwd_off, bwd_off in (((1, 0), (-1, 0)), ((0, 1), (0, -1))):  # rows (down − up), then columns
        fwd, bwd = shift(pad_v, *fwd_off), shift(pad_v, *bwd_off)
        ok_f, ok_b = counts(fwd, fwd_off), counts(bwd, bwd_off)
        both = ok_f & ok_b
        d = torch.where(both[:, None], fwd - bwd, torch.where(ok_f[:, None], fwd - vertices, vertices - bwd))
        ok &= ok_f | ok_b
        if max_bend_deg is not None:  # the crease test where both neighbours count
            ok &= ~both | _straight(fwd - vertices, vertices - bwd, max_bend_deg)
        diffs.append(d)
    return _unit_normals(diffs[0], diffs[1], ok)
