"""Batches of surfel point clouds: ``Pointclouds`` (padded and packed, pytorch3d/gradslam naming).

A batch of B clouds with N_b points each is stored *packed* (all points of cloud 0, then cloud 1, …);
padded and list views are derived on demand:

    ============== ================== ============================================================
    view           shape              notes
    ============== ================== ============================================================
    *_packed       (P, C), P = ΣN_b   canonical storage; ``packed_to_cloud_idx()`` (P,) gives b
    *_padded       (B, N, C)          N = max N_b; rows past N_b are 0 (``padded_mask`` (B, N))
    *_list         [(N_b, C)] * B     views into the packed tensor
    ============== ================== ============================================================

Per-point attributes: ``points`` (world frame, metres), ``normals`` (unit, world frame), ``colors``,
``confidence`` (accumulated fusion weight, ≥ 0), ``radius`` (surfel disk radius, metres),
``first_seen`` (index of the frame that created the point) and named ``features`` {name: (P, C)}.
Every attribute but ``points`` is optional (None); all present ones share P, device and dtype.
"""

from __future__ import annotations

import torch

from method._check import check_shape

__all__ = ["Pointclouds"]

_SCALAR = ("confidence", "radius", "first_seen")
_VECTOR = ("normals", "colors")


def _to_packed(x, name: str, lengths: torch.Tensor | None, channels: str):
    """list of (N_b, C) or padded (B, N, C) → packed (P, C) (scalars: (N_b,) / (B, N) → (P,))."""
    scalar = channels == ""
    if isinstance(x, (list, tuple)):
        for i, xi in enumerate(x):
            check_shape(xi, "N" if scalar else f"N {channels}", f"{name}[{i}]")
        return torch.cat(list(x), 0), None
    check_shape(x, "B N" if scalar else f"B N {channels}", name)
    B, N = x.shape[:2]
    if lengths is None:
        lengths = torch.full((B,), N, dtype=torch.long, device=x.device)
    mask = torch.arange(N, device=x.device)[None] < lengths[:, None]  # (B, N)
    return x[mask], lengths


class Pointclouds:
    """B point clouds of surfels with optional normals, colours, confidence, radius and features.

    Args:
        points: list of B tensors (N_b, 3) or a padded tensor (B, N, 3) (with ``lengths``), world frame.
        normals, colors: like ``points`` (C = 3).
        confidence, radius, first_seen: list of (N_b,) or padded (B, N).
        features: ``{name: list of (N_b, C) | padded (B, N, C)}``.
        lengths: (B,) long, number of valid rows per padded cloud (default: all N).

    Example:
        >>> emb = [torch.ones(2, 4), torch.ones(3, 4)]
        >>> pc = Pointclouds([torch.zeros(2, 3), torch.ones(3, 3)], features={"emb": emb})
        >>> pc.points_padded.shape, pc.num_points_per_pointcloud().tolist(), pc.feature("emb").shape
        (torch.Size([2, 3, 3]), [2, 3], torch.Size([2, 3, 4]))
    """

    def __init__(self, points, normals=None, colors=None, confidence=None, radius=None, first_seen=None,
                 features: dict | None = None, lengths: torch.Tensor | None = None):
        packed, plen = _to_packed(points, "points", lengths, "3")
        if plen is None:
            plen = torch.tensor([p.shape[0] for p in points], dtype=torch.long, device=packed.device)
        attrs = {"points": packed}
        given = {"normals": normals, "colors": colors, "confidence": confidence, "radius": radius,
                 "first_seen": first_seen}
        for name, x in given.items():
            if x is not None:
                attrs[name] = _to_packed(x, name, plen, "" if name in _SCALAR else "3")[0]
        feats = {}
        for name, x in (features or {}).items():
            feats[name] = _to_packed(x, f"features[{name!r}]", plen, "C")[0]
        self._init_packed(attrs, feats, plen, validate=True)

    @classmethod
    def from_packed(cls, attrs: dict[str, torch.Tensor], features: dict[str, torch.Tensor],
                    lengths: torch.Tensor, *, timestep: int = 0) -> Pointclouds:
        """Wrap packed tensors without copying (``attrs`` must hold "points"; used by fusion)."""
        self = cls.__new__(cls)
        self._init_packed(dict(attrs), dict(features), lengths, validate=False)
        self.timestep = timestep
        return self

    @classmethod
    def empty(cls, B: int, *, device=None, dtype=torch.float32, features: dict[str, int] | None = None,
              with_attributes: bool = True) -> Pointclouds:
        """B empty clouds (the map before the first frame); ``features`` gives {name: channels}."""
        z = lambda *s: torch.zeros(*s, device=device, dtype=dtype)  # noqa: E731
        attrs = {"points": z(0, 3)}
        if with_attributes:
            attrs.update(normals=z(0, 3), colors=z(0, 3), confidence=z(0), radius=z(0), first_seen=z(0))
        feats = {k: z(0, c) for k, c in (features or {}).items()}
        return cls.from_packed(attrs, feats, torch.zeros(B, dtype=torch.long, device=device))

    def _init_packed(self, attrs, feats, lengths, *, validate: bool):
        self._attrs, self._features, self._lengths = attrs, feats, lengths
        self._padded_cache: dict[str, torch.Tensor] = {}
        self.timestep = 0
        if not validate:
            return
        ref = attrs["points"]
        P = ref.shape[0]
        if int(lengths.sum()) != P:
            raise ValueError(f"lengths: expected to sum to the {P} points, got {lengths.tolist()}")
        for name, x in list(attrs.items()) + [(f"features[{k!r}]", v) for k, v in feats.items()]:
            if x.shape[0] != P:
                raise ValueError(f"{name}: expected {P} points (as points), got {x.shape[0]}")
            if x.device != ref.device or x.dtype != ref.dtype:
                raise ValueError(f"{name}: expected {ref.dtype} on {ref.device} (as points), "
                                 f"got {x.dtype} on {x.device}")
        if not torch.isfinite(ref.detach()).all():
            raise ValueError("points: expected finite coordinates")

    # -- sizes and indexing ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return self._lengths.shape[0]

    def num_points_per_pointcloud(self) -> torch.Tensor:
        """(B,) long: N_b."""
        return self._lengths

    @property
    def device(self) -> torch.device:
        return self._attrs["points"].device

    @property
    def dtype(self) -> torch.dtype:
        return self._attrs["points"].dtype

    @property
    def has_points(self) -> bool:
        return self._attrs["points"].shape[0] > 0

    def packed_to_cloud_idx(self) -> torch.Tensor:
        """(P,) long: the cloud index b of every packed point."""
        return torch.repeat_interleave(torch.arange(len(self), device=self.device), self._lengths)

    def cloud_to_packed_first_idx(self) -> torch.Tensor:
        """(B,) long: packed index of each cloud's first point."""
        return torch.cumsum(self._lengths, 0) - self._lengths

    @property
    def padded_mask(self) -> torch.Tensor:
        """(B, N) bool: True for real points, False for padding."""
        N = int(self._lengths.max()) if len(self) else 0
        return torch.arange(N, device=self.device)[None] < self._lengths[:, None]

    def _pad(self, key: str, x: torch.Tensor) -> torch.Tensor:
        if key not in self._padded_cache:
            mask = self.padded_mask  # (B, N)
            out = x.new_zeros(mask.shape + x.shape[1:])  # (B, N, ...)
            self._padded_cache[key] = out.index_put((mask,), x)  # differentiable w.r.t. x
        return self._padded_cache[key]

    def _list(self, x: torch.Tensor) -> list[torch.Tensor]:
        return list(torch.split(x, self._lengths.tolist(), 0))

    def attribute_packed(self, name: str) -> torch.Tensor | None:
        """Packed (P, …) tensor of "points", "normals", "colors", "confidence", "radius" or "first_seen"."""
        return self._attrs.get(name)

    # -- points / normals / colours / confidence / radius ------------------------------------------------
    points_packed = property(lambda self: self._attrs["points"], doc="(P, 3) world-frame points.")
    points_padded = property(lambda self: self._pad("points", self._attrs["points"]), doc="(B, N, 3).")
    points_list = property(lambda self: self._list(self._attrs["points"]), doc="[(N_b, 3)] * B.")

    def _opt(self, name, view):
        x = self._attrs.get(name)
        if x is None:
            return None
        return x if view == "packed" else self._pad(name, x) if view == "padded" else self._list(x)

    normals_packed = property(lambda self: self._opt("normals", "packed"), doc="(P, 3) unit normals or None.")
    normals_padded = property(lambda self: self._opt("normals", "padded"), doc="(B, N, 3) or None.")
    normals_list = property(lambda self: self._opt("normals", "list"))
    colors_packed = property(lambda self: self._opt("colors", "packed"), doc="(P, 3) or None.")
    colors_padded = property(lambda self: self._opt("colors", "padded"), doc="(B, N, 3) or None.")
    colors_list = property(lambda self: self._opt("colors", "list"))
    confidence_packed = property(lambda self: self._opt("confidence", "packed"), doc="(P,) or None.")
    confidence_padded = property(lambda self: self._opt("confidence", "padded"), doc="(B, N) or None.")
    radius_packed = property(lambda self: self._opt("radius", "packed"), doc="(P,) metres or None.")
    radius_padded = property(lambda self: self._opt("radius", "padded"), doc="(B, N) or None.")
    first_seen_packed = property(lambda self: self._opt("first_seen", "packed"), doc="(P,) frame index or None.")

    # -- features --------------------------------------------------------------------------------------
    @property
    def feature_names(self) -> list[str]:
        """Names of the feature channels, in the order of ``features_padded``."""
        return list(self._features)

    def feature_packed(self, name: str) -> torch.Tensor:
        """(P, C) packed feature ``name``."""
        if name not in self._features:
            raise KeyError(f"feature {name!r}: not in this point cloud (has {self.feature_names})")
        return self._features[name]

    def feature(self, name: str) -> torch.Tensor:
        """(B, N, C) padded feature ``name``."""
        return self._pad(f"feature:{name}", self.feature_packed(name))

    @property
    def features_packed(self) -> torch.Tensor | None:
        """(P, F): every feature channel concatenated in ``feature_names`` order, or None."""
        if not self._features:
            return None
        return torch.cat(list(self._features.values()), -1)

    @property
    def features_padded(self) -> torch.Tensor | None:
        """(B, N, F): every feature channel concatenated in ``feature_names`` order, or None."""
        if not self._features:
            return None
        return self._pad("features", self.features_packed)

    @property
    def feature_slices(self) -> dict[str, slice]:
        """Where each named feature lies along F of ``features_padded``."""
        out, i = {}, 0
        for k, v in self._features.items():
            out[k] = slice(i, i + v.shape[-1])
            i += v.shape[-1]
        return out

    # -- conversion ------------------------------------------------------------------------------------
    def to(self, device=None, dtype=None) -> Pointclouds:
        return Pointclouds.from_packed({k: v.to(device=device, dtype=dtype) for k, v in self._attrs.items()},
                                       {k: v.to(device=device, dtype=dtype) for k, v in self._features.items()},
                                       self._lengths.to(device), timestep=self.timestep)

    def detach(self) -> Pointclouds:
        return Pointclouds.from_packed({k: v.detach() for k, v in self._attrs.items()},
                                       {k: v.detach() for k, v in self._features.items()},
                                       self._lengths, timestep=self.timestep)

    def to_open3d(self, i: int = 0):
        """Cloud ``i`` as an ``open3d.geometry.PointCloud`` (points, normals, colours clipped to [0, 1])."""
        import open3d as o3d

        start = int(self.cloud_to_packed_first_idx()[i])
        sl = slice(start, start + int(self._lengths[i]))
        pc = o3d.geometry.PointCloud()
        np64 = lambda x: x[sl].detach().cpu().double().numpy()  # noqa: E731
        pc.points = o3d.utility.Vector3dVector(np64(self.points_packed))
        if self.normals_packed is not None:
            pc.normals = o3d.utility.Vector3dVector(np64(self.normals_packed))
        if self.colors_packed is not None:
            pc.colors = o3d.utility.Vector3dVector(np64(self.colors_packed).clip(0.0, 1.0))
        return pc

    def __repr__(self) -> str:
        present = [k for k in self._attrs]
        return (f"Pointclouds(B={len(self)}, N={self._lengths.tolist()}, attributes={present}, "
                f"features={ {k: v.shape[-1] for k, v in self._features.items()} })")
