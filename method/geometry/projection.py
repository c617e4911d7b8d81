"""Pinhole projection and depth unprojection with OpenCV's pixel convention.

Convention:
    Camera frame is OpenCV's: x right, y down, z forward. ``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]``
    (skew ``s`` is honoured; it is 0 for every dataset we read). Pixel (col, row) has its centre at the
    *integer* coordinates (u, v) = (col, row), so the image spans u ∈ [−0.5, W − 0.5] (DESIGN.md; TUM,
    ICL-NUIM, Open3D and gradslam assume the same). ``depth`` is the distance along the optical axis (z),
    not along the ray; 0 marks a hole.

Batching:
    ``K`` aligns with the *leading* dims of the points: a (B, 3, 3) ``K`` applies to points of shape
    (B, 3), (B, N, 3) or (B, H, W, 3) (singleton dims are inserted after B).
"""

from __future__ import annotations

import torch

from method._check import check_shape

__all__ = ["project_points", "project_xyz", "unproject_depth", "pixel_axes", "pixel_grid", "pixel_rays",
           "pixel_ray_planes", "broadcast_K"]


def broadcast_K(K: torch.Tensor, points_dim: int) -> torch.Tensor:
    """View ``K`` (..., 3, 3) so that it broadcasts against points with ``points_dim`` dims (..., X, 3).

    Singleton dims are inserted after K's leading dims (batch-first alignment).
    """
    missing = points_dim - 1 - (K.dim() - 2)
    if missing < 0:
        raise ValueError(f"K: expected at most {points_dim - 1} leading dims for points of {points_dim} dims, "
                         f"got shape {tuple(K.shape)}")
    return K.reshape(K.shape[:-2] + (1,) * missing + (3, 3))


def project_points(points_cam: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Project camera-frame points to continuous pixel coordinates.

    Args:
        points_cam: (..., 3) points in the camera frame (metres), OpenCV axes.
        K: (..., 3, 3) intrinsics; its leading dims align with the leading dims of ``points_cam``.

    Returns:
        (..., 2) pixel coordinates (u, v) = (column, row); integer values are pixel centres.

    .. note:: z > 0 is assumed (points in front of the camera). z = 0 gives inf, z < 0 a mirrored
       position; mask such points before using the result.

    Example:
        >>> K = torch.tensor([[100.0, 0, 1.5], [0, 100.0, 0.5], [0, 0, 1]])
        >>> project_points(torch.tensor([0.0, 0.0, 2.0]), K)
        tensor([1.5000, 0.5000])
    """
    check_shape(points_cam, "* 3", "points_cam")
    check_shape(K, "* 3 3", "K")
    return torch.stack(project_xyz(*points_cam.unbind(-1), K), dim=-1)


def project_xyz(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor, K: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`project_points` on the coordinates given apart: x, y, z (...) (m) → u, v (...) (px).

    The one projection formula (``project_points`` stacks its result); callers that hold the coordinates
    apart (e.g. with z replaced where it is invalid) skip building and splitting (..., 3) and (..., 2)
    tensors. ``K`` (..., 3, 3) aligns with the leading dims of x as in ``project_points``.

    Example:
        >>> K = torch.tensor([[100.0, 0, 1.5], [0, 100.0, 0.5], [0, 0, 1]])
        >>> project_xyz(torch.tensor(0.02), torch.tensor(0.0), torch.tensor(2.0), K)
        (tensor(2.5000), tensor(0.5000))
    """
    K = broadcast_K(K, x.dim() + 1)
    xn, yn = x / z, y / z
    u = K[..., 0, 0] * xn + K[..., 0, 1] * yn + K[..., 0, 2]
    v = K[..., 1, 1] * yn + K[..., 1, 2]
    return u, v


def pixel_axes(H: int, W: int, *, device=None, dtype=torch.float32) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel-centre columns u (1, 1, W) and rows v (1, H, 1) as floats (OpenCV centres), which broadcast
    against (B, 1, 1) camera parameters to (B, H, W) planes."""
    return (torch.arange(W, device=device, dtype=dtype)[None, None, :],
            torch.arange(H, device=device, dtype=dtype)[None, :, None])


def pixel_grid(H: int, W: int, *, device=None, dtype=torch.float32) -> torch.Tensor:
    """Pixel-centre coordinates (H, W, 2) holding (u, v) = (column, row) as floats (OpenCV centres)."""
    v, u = torch.meshgrid(torch.arange(H, device=device, dtype=dtype), torch.arange(W, device=device, dtype=dtype),
                          indexing="ij")
    return torch.stack([u, v], dim=-1)  # (H, W, 2)


def pixel_rays(K: torch.Tensor, H: int, W: int) -> torch.Tensor:
    """Rays ``K⁻¹ [u, v, 1]ᵀ`` through every pixel centre, with z = 1 (not unit length).

    Args:
        K: (B, 3, 3) intrinsics.
        H, W: image size in pixels.

    Returns:
        (B, H, W, 3) camera-frame directions with z component 1.
    """
    xn, yn = pixel_ray_planes(K, H, W)
    return torch.stack([xn, yn, torch.ones_like(xn)], dim=-1)  # (B, H, W, 3)


def pixel_ray_planes(K: torch.Tensor, H: int, W: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The x and y components (B, H, W) each of :func:`pixel_rays` (z is 1), as contiguous planes."""
    check_shape(K, "B 3 3", "K")
    u, v = pixel_axes(H, W, device=K.device, dtype=K.dtype)  # (1, 1, W), (1, H, 1)
    fx, s, cx = K[:, 0, 0, None, None], K[:, 0, 1, None, None], K[:, 0, 2, None, None]  # (B, 1, 1)
    fy, cy = K[:, 1, 1, None, None], K[:, 1, 2, None, None]
    yn = ((v - cy) / fy).expand(-1, H, W)  # (B, H, W)
    xn = (u - cx - s * yn) / fx
    return xn, yn.contiguous()


def unproject_depth(depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Back-project a z-depth map to camera-frame points.

    Args:
        depth: (B, H, W, 1) depth along the optical axis (metres); 0 = hole (gives the point 0).
        K: (B, 3, 3) intrinsics.

    Returns:
        points_cam (B, H, W, 3): ``depth · K⁻¹ [u, v, 1]ᵀ`` for pixel centres (u, v) = (col, row).

    Example:
        >>> K = torch.tensor([[[100.0, 0, 1.0], [0, 100.0, 1.0], [0, 0, 1]]])
        >>> unproject_depth(torch.full((1, 3, 3, 1), 2.0), K)[0, 0, 0]
        tensor([-0.0200, -0.0200,  2.0000])
    """
    check_shape(depth, "B H W 1", "depth")
    check_shape(K, "B 3 3", "K")
    return depth * pixel_rays(K, depth.shape[1], depth.shape[2])
