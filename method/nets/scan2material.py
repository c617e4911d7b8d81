"""Scan2Material (thesis §5.3): per-point SVBRDF of a scene from an RGB-D sequence, trained end to end.

Pipeline (thesis Fig. 33):
1. **Per-frame input** (B·L images of 5 channels): log(1 + rgb) (linear colour tone-mapped), depth / ``depth_scale_m``
   (z along the optical axis, metres), and the cosine of the viewing zenith angle,
   ``cos θ(u) = N(u) · (−r(u) / |r(u)|)``, ``r(u) = K⁻¹ [u, v, 1]ᵀ`` — the cosine between the surface normal
   N (camera frame, central differences of the vertex map, facing the camera) and the direction from the
   surface point back to the camera; 0 where there is no depth or no valid normal.
2. **Embeddings** Z_t (B·L, m, H, W) from one shared U-Net (:class:`method.nets.unet.UNet`).
3. **Fusion** by ∇PointFusion (``method.PointFusion``, ground-truth poses by default): the embedding is fused
   with the element-wise max (``feature_rules["embedding"] = "max"``, thesis eq. after Fig. 32), the
   ground-truth material passes alongside with the mean (the vertex-fusion rule), so prediction and
   target live on the same points.
4. **BRDF prediction** by a point-voxel network (:class:`method.nets.pvconv.PointVoxelNet`) on the fused
   points (world frame), normals and embeddings: per-point diffuse (3), specular (3), roughness (1) in (0, 1).

Gradients flow from a loss on the points through the PVCNN and PointFusion into the U-Net.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from method._check import check_shape
from method.nets.pvconv import PointVoxelNet
from method.nets.unet import UNet

POINT_MAPS = {"diffuse": 3, "specular": 3, "roughness": 1}
"""What Scan2Material predicts per point, with channel counts (normals come from the reconstruction)."""


@dataclasses.dataclass(frozen=True)
class Scan2MaterialConfig:
    """Widths and fusion options (defaults sized for CPU)."""

    unet_widths: tuple[int, ...] = (8, 16, 32)
    """U-Net channels per level."""
    embedding: int = 16
    """m, channels of the per-pixel embedding that is max-fused."""
    pv_widths: tuple[int, ...] = (32, 32)
    """Channels of the PVConv layers."""
    pv_resolutions: tuple[int, ...] = (16, 8)
    """Voxel grid side of each PVConv layer."""
    head_width: int = 32
    """Hidden width of the point-wise head."""
    depth_scale_m: float = 4.0
    """Depth is divided by this before entering the U-Net (metres)."""
    odom: str = "gt"
    """PointFusion odometry: "gt" (the dataset's poses), "icp" or "gradicp"."""


@dataclasses.dataclass
class Scan2MaterialOutput:
    """Per-point results on the fused cloud (padded layout, ``valid`` marks real points)."""

    points: torch.Tensor
    """(B, N, 3) fused points, world frame (m)."""
    normals: torch.Tensor
    """(B, N, 3) fused unit normals, world frame."""
    valid: torch.Tensor
    """(B, N) bool."""
    pred: dict[str, torch.Tensor]
    """{"diffuse": (B, N, 3), "specular": (B, N, 3), "roughness": (B, N, 1)} in (0, 1)."""
    target: dict[str, torch.Tensor]
    """The same maps fused from the ground-truth passes (those given), or {}."""
    pointclouds: object
    """The ``method.Pointclouds`` that PointFusion returned."""


def viewing_cosine(normals_cam: torch.Tensor, K: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Cosine of the viewing zenith angle per pixel (see the module docstring).

    Args:
        normals_cam: (B, H, W, 3) unit normals in the camera frame, facing the camera.
        K: (B, 3, 3) intrinsics (OpenCV: pixel (col, row) centred at (col, row)).
        valid: (B, H, W) bool, pixels with a valid normal.

    Returns:
        (B, H, W, 1) cos θ in [−1, 1] (≥ 0 for normals facing the camera), 0 where invalid.
    """
    check_shape(normals_cam, "B H W 3", "normals_cam")
    B, H, W, _ = normals_cam.shape
    rows, cols = torch.meshgrid(torch.arange(H, dtype=normals_cam.dtype, device=normals_cam.device),
                                torch.arange(W, dtype=normals_cam.dtype, device=normals_cam.device), indexing="ij")
    pix = torch.stack([cols, rows, torch.ones_like(cols)], dim=-1)  # (H, W, 3)
    rays = torch.einsum("bij,hwj->bhwi", torch.linalg.inv(K.to(normals_cam.dtype)), pix)  # (B, H, W, 3)
    to_camera = -rays / rays.norm(dim=-1, keepdim=True)
    cos = (normals_cam * to_camera).sum(-1, keepdim=True)  # (B, H, W, 1)
    return cos * valid[..., None].to(cos.dtype)


class Scan2Material(nn.Module):
    """See the module docstring.

    Shapes:
        ``forward(frames: RGBDImages with poses (B, L, H, W), material: {name: (B, L, H, W, C)} | None)``
        → :class:`Scan2MaterialOutput`. ``material`` holds the ground-truth passes to fuse as targets
        (any of diffuse, specular, roughness); without poses only ``odom != "gt"`` works.
    """

    def __init__(self, config: Scan2MaterialConfig = Scan2MaterialConfig()):
        super().__init__()
        self.config = config
        self.unet = UNet(5, config.embedding, widths=config.unet_widths)
        self.pvcnn = PointVoxelNet(3 + config.embedding, POINT_MAPS, widths=config.pv_widths,
                                   resolutions=config.pv_resolutions, head_width=config.head_width)

    def embed(self, frames) -> torch.Tensor:
        """Per-pixel embeddings (B, L, H, W, m) of every frame (steps 1–2)."""
        B, L, H, W = frames.shape
        _, normals, ok = frames.vertex_normal_maps()  # (B, L, H, W, 3), (B, L, H, W)
        K = frames.K[:, None].expand(B, L, 3, 3).reshape(B * L, 3, 3)
        cos = viewing_cosine(normals.reshape(B * L, H, W, 3), K, ok.reshape(B * L, H, W))  # (B*L, H, W, 1)
        x = torch.cat([torch.log1p(frames.rgb.clamp_min(0)).reshape(B * L, H, W, 3),
                       frames.depth.reshape(B * L, H, W, 1) / self.config.depth_scale_m, cos], dim=-1)
        z, _ = self.unet(x.permute(0, 3, 1, 2))  # (B*L, m, H, W)
        return z.permute(0, 2, 3, 1).reshape(B, L, H, W, -1)

    def forward(self, frames, material: dict[str, torch.Tensor] | None = None) -> Scan2MaterialOutput:
        from method.fusion.pointfusion import PointFusion
        from method.structures.rgbdimages import RGBDImages

        material = {k: v for k, v in (material or {}).items() if k in POINT_MAPS}
        features = {"embedding": self.embed(frames), **material}
        fused_in = RGBDImages(frames.rgb, frames.depth, frames.intrinsics, frames.poses, features)
        rules = {"embedding": "max", **{k: "mean" for k in material}}
        slam = PointFusion(odom=self.config.odom, feature_rules=rules)
        pcl, _ = slam(fused_in)
        points, normals = pcl.points_padded, pcl.normals_padded  # (B, N, 3)
        valid = pcl.padded_mask  # (B, N)
        emb = pcl.feature("embedding")  # (B, N, m)
        pred = self.pvcnn(points, torch.cat([normals, emb], dim=-1), valid)
        target = {k: pcl.feature(k) for k in material}
        return Scan2MaterialOutput(points=points, normals=normals, valid=valid, pred=pred, target=target,
                                   pointclouds=pcl)
