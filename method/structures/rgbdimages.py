"""Batched RGB-D sequences: ``RGBDImages`` (gradslam's shapes, channels last).

Layout (B sequences of L frames, H × W pixels):

    ========== ======================== =====================================================
    field      shape                    meaning
    ========== ======================== =====================================================
    rgb        (B, L, H, W, 3)          linear colour (any scale; our data: scene-referred)
    depth      (B, L, H, W, 1)          z-depth along the optical axis, metres; 0 = hole
    intrinsics (B, 1, 4, 4)             ``K`` in the top-left 3×3, OpenCV integer pixel centres
    poses      (B, L, 4, 4) or None     ``T_world_cam``: maps points_cam to points_world
    features   {name: (B, L, H, W, C)}  extra per-pixel channels (material passes, embeddings)
    ========== ======================== =====================================================

Everything is validated once, here (house style §3); operations on the frames trust it.
"""

from __future__ import annotations

import torch

from method._check import check_shape
from method.geometry.vertex_normal import DEFAULT_MAX_DEPTH_JUMP, normal_planes, vertex_planes

__all__ = ["RGBDImages"]

_POSE_TOL = 1e-4
"""|bottom row − [0, 0, 0, 1]| above this rejects a pose (it is not a rigid transform)."""


class RGBDImages:
    """A batch of RGB-D sequences with intrinsics, optional camera-to-world poses and feature maps.

    Args:
        rgb: (B, L, H, W, 3) floating point colour.
        depth: (B, L, H, W, 1) z-depth in metres, finite and ≥ 0 (0 = no measurement).
        intrinsics: (B, 1, 4, 4) homogeneous intrinsics; K = intrinsics[..., :3, :3].
        poses: (B, L, 4, 4) ``T_world_cam`` (camera-to-world) or None.
        features: optional ``{name: (B, L, H, W, C)}`` per-pixel channels.

    Raises:
        ValueError naming the argument on a wrong shape, dtype or device, NaN/inf or negative depth,
        singular intrinsics, a non-rigid pose, empty dimensions or a frame without any depth.

    Example:
        >>> K = torch.eye(4)[None, None].clone(); K[..., 0, 0] = K[..., 1, 1] = 50.0
        >>> f = RGBDImages(torch.rand(1, 2, 8, 8, 3), torch.ones(1, 2, 8, 8, 1), K)
        >>> f.shape, f[:, 1:].shape
        ((1, 2, 8, 8), (1, 1, 8, 8))
    """

    def __init__(
        self,
        rgb: torch.Tensor,
        depth: torch.Tensor,
        intrinsics: torch.Tensor,
        poses: torch.Tensor | None = None,
        features: dict[str, torch.Tensor] | None = None,
        *,
        _validated: bool = False,
    ):
        self.rgb, self.depth, self.intrinsics, self.poses = rgb, depth, intrinsics, poses
        self.features = dict(features or {})
        if not _validated:
            self._validate()
        self._cache: dict[tuple, tuple[torch.Tensor, ...]] = {}

    def _validate(self) -> None:
        check_shape(self.rgb, "B L H W 3", "rgb")
        B, L, H, W, _ = self.rgb.shape
        if min(B, L, H, W) == 0:
            raise ValueError(f"rgb: expected non-empty (B, L, H, W, 3), got {tuple(self.rgb.shape)}")
        ref = self.rgb
        if not ref.is_floating_point():
            raise ValueError(f"rgb: expected a floating point tensor, got {ref.dtype}")
        named = [("depth", self.depth, f"{B} {L} {H} {W} 1"), ("intrinsics", self.intrinsics, f"{B} 1 4 4")]
        if self.poses is not None:
            named.append(("poses", self.poses, f"{B} {L} 4 4"))
        named += [(f"features[{k!r}]", v, f"{B} {L} {H} {W} C") for k, v in self.features.items()]
        for name, x, shape in named:
            check_shape(x, shape, name)
            if x.device != ref.device:
                raise ValueError(f"{name}: expected device {ref.device} (as rgb), got {x.device}")
            if x.dtype != ref.dtype:
                raise ValueError(f"{name}: expected dtype {ref.dtype} (as rgb), got {x.dtype}")
        d = self.depth.detach()
        if not torch.isfinite(d).all():
            raise ValueError(f"depth: expected finite values, found {(~torch.isfinite(d)).sum().item()} NaN/inf")
        if (d < 0).any():
            raise ValueError(f"depth: expected ≥ 0 (0 = hole), found {(d < 0).sum().item()} negative values "
                             f"(min {d.min().item():.4g})")
        empty = ~(d > 0).flatten(2).any(-1)  # (B, L)
        if empty.any():
            b, l = empty.nonzero()[0].tolist()
            raise ValueError(f"depth: frame (b={b}, l={l}) has no valid (> 0) pixel; drop empty frames")
        if not torch.isfinite(self.rgb.detach()).all():
            raise ValueError("rgb: expected finite values, found NaN/inf")
        K = self.intrinsics.detach()[:, 0, :3, :3]
        if not torch.isfinite(self.intrinsics.detach()).all():
            raise ValueError("intrinsics: expected finite values")
        bottom = K.new_tensor([0.0, 0.0, 1.0])
        if (K[:, 2] - bottom).abs().amax() > 0 or (K[:, 1, 0] != 0).any():
            raise ValueError("intrinsics: expected K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in the top-left 3×3")
        bad = (K[:, 0, 0] <= 0) | (K[:, 1, 1] <= 0)
        if bad.any():
            b = bad.nonzero()[0].item()
            raise ValueError(f"intrinsics: expected fx > 0 and fy > 0 (non-singular K), got fx="
                             f"{K[b, 0, 0].item():.4g}, fy={K[b, 1, 1].item():.4g} at b={b}")
        if self.poses is not None:
            P = self.poses.detach()
            if not torch.isfinite(P).all():
                raise ValueError("poses: expected finite values")
            bottom = P.new_tensor([0.0, 0.0, 0.0, 1.0])
            if (P[..., 3, :] - bottom).abs().amax() > _POSE_TOL:
                raise ValueError("poses: expected rigid 4×4 T_world_cam with bottom row [0, 0, 0, 1]")

    # -- shape and access ----------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(B, L, H, W)."""
        return tuple(self.rgb.shape[:4])

    def __len__(self) -> int:
        return self.rgb.shape[0]

    @property
    def device(self) -> torch.device:
        return self.rgb.device

    @property
    def dtype(self) -> torch.dtype:
        return self.rgb.dtype

    @property
    def K(self) -> torch.Tensor:
        """(B, 3, 3) intrinsics."""
        return self.intrinsics[:, 0, :3, :3]

    def __getitem__(self, index) -> RGBDImages:
        """Slice batch and sequence dims (e.g. ``frames[:, 3:4]``); always keeps both dims."""
        if not isinstance(index, tuple):
            index = (index,)
        if len(index) > 2 or any(not isinstance(i, slice) for i in index):
            raise ValueError(f"index: expected slices over (B, L) such as frames[:, 2:3], got {index!r}")
        ib = index[0]
        il = index[1] if len(index) > 1 else slice(None)
        poses = None if self.poses is None else self.poses[ib, il]
        return RGBDImages(self.rgb[ib, il], self.depth[ib, il], self.intrinsics[ib], poses,
                          {k: v[ib, il] for k, v in self.features.items()}, _validated=True)

    def with_poses(self, poses: torch.Tensor | None) -> RGBDImages:
        """The same frames with other poses (B, L, 4, 4), e.g. the ones odometry estimated.

        The camera-frame maps do not depend on the pose: the new object shares this one's cache of them."""
        if poses is not None:
            check_shape(poses, f"{self.shape[0]} {self.shape[1]} 4 4", "poses")
        out = RGBDImages(self.rgb, self.depth, self.intrinsics, poses, self.features, _validated=True)
        out._cache = self._cache
        return out

    def to(self, device=None, dtype=None) -> RGBDImages:
        f = lambda x: None if x is None else x.to(device=device, dtype=dtype)  # noqa: E731
        return RGBDImages(f(self.rgb), f(self.depth), f(self.intrinsics), f(self.poses),
                          {k: f(v) for k, v in self.features.items()}, _validated=True)

    # -- derived maps --------------------------------------------------------------------------------
    @property
    def valid(self) -> torch.Tensor:
        """(B, L, H, W) bool: pixels with depth > 0."""
        return self.depth[..., 0] > 0

    def vertex_normal_maps(
        self, *, max_depth_jump: float = DEFAULT_MAX_DEPTH_JUMP, max_bend_deg: float | None = None,
        one_sided: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Camera-frame vertex and normal maps of every frame (cached per option set; the options are
        :func:`method.geometry.vertex_normal.normal_map`'s).

        Returns:
            vertices (B, L, H, W, 3), normals (B, L, H, W, 3) facing the camera, valid (B, L, H, W) bool
            (depth present and a valid normal, see :func:`method.geometry.vertex_normal.normal_map`).
        """
        key = ("maps", max_depth_jump, max_bend_deg, one_sided)
        if key not in self._cache:
            V, N, ok = self.vertex_normal_planes(max_depth_jump=max_depth_jump, max_bend_deg=max_bend_deg,
                                                 one_sided=one_sided)
            last = lambda x: x.permute(0, 1, 3, 4, 2).contiguous()  # noqa: E731  (B, L, 3, H, W) → (B, L, H, W, 3)
            self._cache[key] = (last(V), last(N), ok)
        return self._cache[key]

    def vertex_normal_planes(
        self, *, max_depth_jump: float = DEFAULT_MAX_DEPTH_JUMP, max_bend_deg: float | None = None,
        one_sided: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`vertex_normal_maps` as channel-first planes (cached; what fusion reads): vertices and normals
        (B, L, 3, H, W), valid (B, L, H, W) bool."""
        key = ("planes", max_depth_jump, max_bend_deg, one_sided)
        if key not in self._cache:
            B, L, H, W = self.shape
            K = self.K[:, None].expand(B, L, 3, 3).reshape(B * L, 3, 3)
            V = vertex_planes(self.depth.reshape(B * L, H, W), K)  # (B·L, 3, H, W)
            N, ok = normal_planes(V, self.depth.reshape(B * L, H, W) > 0, max_depth_jump=max_depth_jump,
                                  max_bend_deg=max_bend_deg, one_sided=one_sided)
            self._cache[key] = (V.reshape(B, L, 3, H, W), N.reshape(B, L, 3, H, W), ok.reshape(B, L, H, W))
        return self._cache[key]

    def __repr__(self) -> str:
        feats = {k: v.shape[-1] for k, v in self.features.items()}
        return (f"RGBDImages(B, L, H, W={self.shape}, poses={'yes' if self.poses is not None else 'no'}, "
                f"features={feats}, {self.dtype}, {self.device})")
