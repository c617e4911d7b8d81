"""A structured-light depth sensor model (Kinect v1 class), applied to exact z-depth.

What it does to an exact depth map (z along the optical axis, metres; 0 = no return), in this order:

1. **Missing depth** where the sensor returns none: z outside [``z_min_m``, ``z_max_m``], or an incidence angle θ
   (between the viewing ray and the surface normal) above ``max_incidence_deg``.
2. **Lateral noise at edges**: a pixel next to a depth discontinuity (a 4-neighbour whose depth differs by more
   than ``edge_jump`` relative, or which has no depth) reads the depth of the pixel displaced by
   round(N(0, σ_L²)) along each image axis, σ_L = ``sigma_lateral_px``: the jagged, shifted silhouettes of
   structured-light edges. Away from edges lateral noise moves a point along the surface and is not modelled.
3. **Axial noise**: z ← z + N(0, σ_z²) with σ_z(z) = ``axial_a_m`` + ``axial_b_per_m`` · (z − ``axial_z0_m``)²
   (Nguyen et al.'s fit, which grows like z² over the working range).
4. **Disparity quantisation**: the depth is converted to the disparity d = f_d · b / z (px) of a camera with
   focal length f_d = ``disparity_focal_px`` and baseline b = ``baseline_m``, rounded to the nearest
   1/``disparity_subpixel`` px, and converted back: z = f_d · b / round(d · s) · s⁻¹ with s = ``disparity_subpixel``.
   The depth steps are then Δz ≈ z² / (f_d · b · s): 2.9 mm at 1 m, 11.5 mm at 2 m for the defaults.

Parameters and sources (the defaults, :data:`KINECT_V1`):

* σ_z(z) = 0.0012 + 0.0019 (z − 0.4)² m, σ_L = 0.8 px: C. V. Nguyen, S. Izadi, D. Lovell, "Modeling Kinect
  Sensor Noise for Improved 3D Reconstruction and Tracking", 3DIMPVT 2012 (their eq. for θ < 60°, with the
  angle-dependent terms left out; lateral σ_L ≈ 0.8 px is their constant term).
* Disparity quantised to 1/8 px, baseline 7.5 cm, IR focal length 580 px, depth from disparity z = f b / d:
  K. Khoshelham, S. O. Elberink, "Accuracy and Resolution of Kinect Depth Data for Indoor Mapping
  Applications", Sensors 12(2), 2012 (§2–3; the Kinect stores disparity in 1/8-px units).
* Range 0.4–4.0 m: the range over which Nguyen et al. fit σ_z (its origin 0.4 m) and the Kinect v1's specified
  maximum of 4 m; no return beyond 70° incidence: Nguyen et al. measured to about 70° and report the depth
  breaking up beyond it (our choice of threshold, from their figure, not a fitted value).

The disparity quantisation uses the sensor's own f_d, not the rendered image's K: a depth image rendered at a
lower resolution stands for the native sensor's depth, downsampled.

Randomness comes only from the ``generator`` argument (seeded by the caller); the model has no gradient (it
makes the measurements a method is then given).
"""

from __future__ import annotations

import dataclasses
import math

import torch

from method._check import check_shape
from method.geometry.projection import pixel_rays

__all__ = ["StructuredLight", "KINECT_V1", "axial_sigma"]


@dataclasses.dataclass(frozen=True)
class StructuredLight:
    """Parameters of the structured-light model (module docstring); lengths in metres, angles in degrees."""

    z_min_m: float = 0.4
    """Nearest depth returned (m)."""
    z_max_m: float = 4.0
    """Farthest depth returned (m)."""
    max_incidence_deg: float = 70.0
    """No return where the angle between the viewing ray and the surface normal exceeds this (degrees)."""
    axial_a_m: float = 0.0012
    """σ_z's constant term (m)."""
    axial_b_per_m: float = 0.0019
    """σ_z's quadratic coefficient (m⁻¹): σ_z = a + b (z − z0)²."""
    axial_z0_m: float = 0.4
    """σ_z's origin z0 (m)."""
    sigma_lateral_px: float = 0.8
    """σ_L of the lateral displacement at edges (pixels)."""
    edge_jump: float = 0.05
    """Relative depth difference to a 4-neighbour that makes a pixel an edge pixel."""
    baseline_m: float = 0.075
    """Projector–camera baseline b (m)."""
    disparity_focal_px: float = 580.0
    """Focal length f_d (px) of the camera the disparity is measured in."""
    disparity_subpixel: int | None = 8
    """Disparity steps per pixel (8: 1/8-px quantisation); None = no quantisation."""

    def __post_init__(self):
        if not 0 < self.z_min_m < self.z_max_m:
            raise ValueError(f"z_min_m, z_max_m: expected 0 < z_min_m < z_max_m, got {self.z_min_m}, {self.z_max_m}")
        if self.disparity_subpixel is not None and self.disparity_subpixel < 1:
            raise ValueError(f"disparity_subpixel: expected None or ≥ 1, got {self.disparity_subpixel}")

    def apply(self, depth: torch.Tensor, normals_cam: torch.Tensor, K: torch.Tensor, generator: torch.Generator
              ) -> torch.Tensor:
        """Measured depth of exact depth maps.

        Args:
            depth: (B, H, W, 1) exact z-depth (m), 0 where nothing is hit.
            normals_cam: (B, H, W, 3) unit surface normals, camera frame (OpenCV; any orientation: θ uses |n·r|).
            K: (B, 3, 3) or (3, 3) intrinsics of the rendered image (for the viewing rays).
            generator: the only source of randomness (on depth's device).

        Returns:
            (B, H, W, 1) measured z-depth (m), 0 where the sensor returns none; same dtype and device as depth.
        """
        check_shape(depth, "B H W 1", "depth")
        check_shape(normals_cam, "B H W 3", "normals_cam")
        B, H, W, _ = depth.shape
        z = depth[..., 0]  # (B, H, W)
        rays = pixel_rays(K.to(depth.dtype).expand(B, 3, 3), H, W)  # (B, H, W, 3), z = 1
        cos_inc = (normals_cam * rays).sum(-1).abs() / rays.norm(dim=-1)  # (B, H, W) |cos θ|
        ok = (z >= self.z_min_m) & (z <= self.z_max_m) & (cos_inc >= math.cos(math.radians(self.max_incidence_deg)))
        z = torch.where(ok, z, torch.zeros_like(z))
        z = self._lateral(z, generator)
        ok = z > 0
        noisy = z + axial_sigma(z, self) * torch.randn(z.shape, generator=generator, dtype=z.dtype, device=z.device)
        if self.disparity_subpixel is not None:
            fb, s = self.disparity_focal_px * self.baseline_m, float(self.disparity_subpixel)
            d = torch.round(fb / noisy.clamp_min(1e-6) * s) / s  # (B, H, W) px; the clamp only guards z ≤ 0
            noisy = fb / d.clamp_min(1.0 / s)  # d ≥ one step: z ≤ f_d·b·s (348 m), never reached in range
        return torch.where(ok & (noisy > 0), noisy, torch.zeros_like(noisy))[..., None]

    def _lateral(self, z: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """z (B, H, W) with every edge pixel's depth read from a pixel displaced by round(N(0, σ_L²)) per axis."""
        B, H, W = z.shape
        edge = torch.zeros_like(z, dtype=torch.bool)
        for dim in (1, 2):  # 4-neighbours along rows and columns
            a, b = z.narrow(dim, 0, z.shape[dim] - 1), z.narrow(dim, 1, z.shape[dim] - 1)
            jump = ((a - b).abs() > self.edge_jump * torch.minimum(a, b).clamp_min(1e-9)) | ((a > 0) != (b > 0))
            edge.narrow(dim, 0, z.shape[dim] - 1).logical_or_(jump)
            edge.narrow(dim, 1, z.shape[dim] - 1).logical_or_(jump)
        shift = torch.round(self.sigma_lateral_px * torch.randn((2, B, H, W), generator=generator, dtype=z.dtype,
                                                                device=z.device)).long()  # (2, B, H, W) px
        rows = torch.arange(H, device=z.device)[None, :, None] + shift[0]
        cols = torch.arange(W, device=z.device)[None, None, :] + shift[1]
        rows, cols = rows.clamp(0, H - 1), cols.clamp(0, W - 1)  # the image border repeats
        flat = (torch.arange(B, device=z.device)[:, None, None] * H + rows) * W + cols  # (B, H, W)
        moved = z.reshape(-1).index_select(0, flat.reshape(-1)).reshape(B, H, W)
        return torch.where(edge, moved, z)


KINECT_V1 = StructuredLight()
"""The defaults: a Kinect v1 (module docstring for the sources)."""


def axial_sigma(z: torch.Tensor, model: StructuredLight = KINECT_V1) -> torch.Tensor:
    """σ_z (m) of the axial noise at z-depths z (...) (m): ``a + b (z − z0)²``."""
    return model.axial_a_m + model.axial_b_per_m * (z - model.axial_z0_m) ** 2
