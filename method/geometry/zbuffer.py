"""The one projection-to-pixel and z-buffer primitive of fusion, odometry and splatting.

Rounding rule (one for every caller):
    A camera-frame point projects to continuous (u, v) = (column, row) with OpenCV's integer pixel
    centres (:func:`method.geometry.projection.project_points`; DESIGN.md) and lands in the pixel whose
    centre is nearest: ``col = floor(u + 0.5)``, ``row = floor(v + 0.5)`` (an exact half-pixel goes to
    the right / lower pixel). It counts only if z > ``min_depth`` (in front of the camera), (u, v) is
    finite and 0 ≤ col < W, 0 ≤ row < H.

Tie rule (deterministic):
    Per pixel the landing element with the smallest *score* wins (the depth z for a z-buffer, or any
    other per-element key, e.g. the distance to a live vertex for Keller's index map); among equal
    scores the lowest element index wins. Implemented with two ``scatter_reduce`` passes ("amin" on the
    score, then "amin" on the index of the elements that reach it), so the result does not depend on the
    order in which the hardware visits the elements. For float32 (and narrower) scores one pass suffices:
    the score's bits, mapped to an order-preserving int32, and the element index are packed into one int64
    key (score in the high 32 bits, index in the low 32), whose "amin" is the same winner (−0 counts as +0).
    A pixel reached by a NaN score stays empty, in both passes.

Everything here is piecewise constant and runs without autograd (indices only); callers gather the
values they need and gradients flow through those gathers.
"""

from __future__ import annotations

import torch

from method._check import check_shape
from method.geometry.projection import project_xyz

__all__ = ["pixel_index", "zbuffer", "splat_points", "SPLAT_MIN_DEPTH"]

SPLAT_MIN_DEPTH = 1e-6
"""Points with z ≤ this (metres; behind or on the camera plane) are not splatted."""


@torch.no_grad()
def pixel_index(points_cam: torch.Tensor, K: torch.Tensor, H: int, W: int, *, min_depth: float = 0.0
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """The pixel each camera-frame point lands in (rounding rule of the module docstring).

    Args:
        points_cam: (..., 3) camera-frame points (m), OpenCV axes.
        K: (..., 3, 3) intrinsics aligned with the leading dims of ``points_cam`` (as in ``project_points``).
        H, W: image size (px).
        min_depth: points with z ≤ this (m) do not land.

    Returns:
        pix (...,) long ``row · W + col`` (0 where not landed) and ok (...,) bool (landed).

    Example:
        >>> K = torch.tensor([[10.0, 0, 2.0], [0, 10.0, 1.0], [0, 0, 1]])
        >>> pixel_index(torch.tensor([[0.049, 0, 1], [0.05, 0.1, 1], [0, 0, -1]]), K, 3, 5)
        (tensor([ 7, 13,  0]), tensor([ True,  True, False]))
    """
    check_shape(points_cam, "* 3", "points_cam")
    check_shape(K, "* 3 3", "K")
    x, y, z = points_cam.unbind(-1)
    in_front = z > min_depth
    u, v = project_xyz(x, y, torch.where(in_front, z, torch.ones_like(z)), K)
    col, row = torch.floor(u + 0.5), torch.floor(v + 0.5)
    # NaN fails every comparison and ±inf one of each pair, so the bounds also demand a finite (col, row)
    ok = in_front & (col >= 0) & (col < W) & (row >= 0) & (row < H)
    pix = torch.where(ok, row * W + col, torch.zeros_like(col)).long()
    return pix, ok


@torch.no_grad()
def zbuffer(pixel: torch.Tensor, score: torch.Tensor, valid: torch.Tensor, num_pixels: int) -> torch.Tensor:
    """Per pixel, the index of the landing element with the smallest score (tie rule of the module docstring).

    Args:
        pixel: (N,) long pixel id of each element in [0, num_pixels) (any value where not ``valid``).
        score: (N,) float key (e.g. depth z); smaller wins.
        valid: (N,) bool, elements that take part.
        num_pixels: size of the buffer (e.g. B·H·W for a batch with ids b·H·W + row·W + col).

    Returns:
        (num_pixels,) long element index, −1 where no element landed.

    Example:
        >>> zbuffer(torch.tensor([1, 1, 0, 1]), torch.tensor([2.0, 1.0, 5.0, 1.0]), torch.tensor([True] * 4), 3)
        tensor([ 2,  1, -1])
    """
    check_shape(pixel, "N", "pixel")
    N = pixel.shape[0]
    check_shape(score, f"{N}", "score")
    check_shape(valid, f"{N}", "valid")
    if score.dtype != torch.float64 and N < 2**32:
        return _zbuffer_packed(pixel, score.float(), valid, num_pixels)
    idx = valid.nonzero()[:, 0]  # (M,) taking part
    pix, s = pixel.index_select(0, idx), score.index_select(0, idx)
    best = torch.full((num_pixels,), float("inf"), dtype=s.dtype, device=s.device).scatter_reduce(0, pix, s, "amin")
    front = s == best.index_select(0, pix)  # (M,) at the front of their pixel
    winner = torch.full((num_pixels,), N, dtype=torch.long, device=s.device)
    winner = winner.scatter_reduce(0, pix[front], idx[front], "amin")  # lowest index among the front elements
    return torch.where(winner < N, winner, torch.full_like(winner, -1))


_EMPTY = torch.iinfo(torch.long).max
"""Key of a pixel no element reached (above every packed key: its high half would be a NaN's)."""
_NAN = torch.iinfo(torch.long).min
"""Key of a NaN score (below every packed key), so that a pixel it reaches comes out empty."""


def _zbuffer_packed(pixel: torch.Tensor, score: torch.Tensor, valid: torch.Tensor, num_pixels: int) -> torch.Tensor:
    """:func:`zbuffer` for float32 scores (N,) and N < 2^32 elements in one "amin" pass over packed int64 keys."""
    N = pixel.shape[0]
    bits = (score + 0.0).view(torch.int32).long()  # + 0.0 turns −0 into +0
    ordered = bits ^ ((bits >> 31) & 0x7FFFFFFF)  # int32 with the order of the floats (negatives flipped)
    key = (ordered << 32) | torch.arange(N, device=pixel.device)  # (N,) score first, then index
    key = torch.where(torch.isnan(score), torch.full_like(key, _NAN), key)
    key = torch.where(valid, key, torch.full_like(key, _EMPTY))
    best = torch.full((num_pixels,), _EMPTY, dtype=torch.long, device=pixel.device)
    best = best.scatter_reduce(0, torch.where(valid, pixel, torch.zeros_like(pixel)), key, "amin")
    filled = (best != _EMPTY) & (best != _NAN)
    return torch.where(filled, best & 0xFFFFFFFF, torch.full_like(best, -1))


def splat_points(
    points_world: torch.Tensor,
    values: torch.Tensor,
    K: torch.Tensor,
    T_world_cam: torch.Tensor,
    H: int,
    W: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Z-buffered nearest-pixel splat of per-point values (rounding and tie rules of the module docstring).

    Args:
        points_world: (N, 3) points in the world frame (m).
        values: (N, C) per-point values (e.g. predicted diffuse albedo); gradients flow to the winners.
        K: (3, 3) intrinsics [[fx, s, cx], [0, fy, cy], [0, 0, 1]] (px).
        T_world_cam: (4, 4) camera-to-world pose (maps camera points to the world).
        H, W: image size (px).

    Returns:
        image (C, H, W) with the front point's value per pixel (0 where no point lands), and
        mask (H, W) bool, True where a point landed.

    Example:
        >>> img, mask = splat_points(torch.tensor([[0., 0., 2.]]), torch.tensor([[7.]]),
        ...                          torch.tensor([[1., 0., 1.], [0., 1., 1.], [0., 0., 1.]]), torch.eye(4), 3, 3)
        >>> img[0, 1, 1].item(), int(mask.sum())
        (7.0, 1)
    """
    check_shape(points_world, "N 3", "points_world")
    N = points_world.shape[0]
    check_shape(values, f"{N} C", "values")
    check_shape(K, "3 3", "K")
    check_shape(T_world_cam, "4 4", "T_world_cam")
    if H <= 0 or W <= 0:
        raise ValueError(f"H, W: expected a positive image size, got {H}×{W}")
    C = values.shape[1]
    with torch.no_grad():
        T_cam_world = torch.linalg.inv(T_world_cam.detach().to(points_world.dtype))
        points_cam = points_world.detach() @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]  # (N, 3)
        pix, ok = pixel_index(points_cam, K.detach().to(points_world.dtype), H, W, min_depth=SPLAT_MIN_DEPTH)
        winner = zbuffer(pix, points_cam[:, 2], ok, H * W)  # (H·W,)
    mask = winner >= 0
    image = values.new_zeros(H * W, C)
    image = image.index_put((mask.nonzero()[:, 0],), values.index_select(0, winner[mask]))
    return image.T.reshape(C, H, W), mask.reshape(H, W)
