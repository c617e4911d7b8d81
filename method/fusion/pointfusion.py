"""∇PointFusion: differentiable surfel fusion (Keller et al. 2013; thesis §3.3–3.4) with feature fusion.

Benchmark entry points (geometry track): ``PointFusion(odom="gt")(frames) -> (Pointclouds, poses)`` for a
sequence, ``fuse_frame(pointclouds, frame, T_world_cam, config)`` for one frame, and
``method.fusion.timing.time_fusion(H, W, L)`` (seconds per frame and map size on the analytic room).

Per live frame (all vectorised over pixels, points and the batch):

1. Vertex and normal maps of the live frame (central differences; holes, depth discontinuities and,
   optionally, creases masked), confidence α (radial falloff) and surfel radius per pixel
   (:mod:`method.fusion.surfel`).
2. Projective association (:mod:`method.fusion.associate`, no autograd): each valid pixel either
   matches one map point (distance and normal-angle gates) or becomes a new point; optionally
   (``association="soft"``, :mod:`method.fusion.soft`) it fuses into every candidate of its neighbourhood
   with differentiable weights, and (``new_point_voxel_m``, :mod:`method.fusion.voxelgroup`) the new points
   of a frame that share a world voxel become one.
3. Fusion of matched pixels into their map point with confidence weights:
   x̄ ← (c̄ x̄ + Σ αᵢ xᵢ) / (c̄ + Σ αᵢ) for points, normals (re-normalised afterwards, unlike gradslam),
   colours, radius and "mean" features; x̄ ← max(x̄, maxᵢ xᵢ) element-wise for "max" features
   (embeddings, thesis §5.3); c̄ ← c̄ + Σ αᵢ.
4. Optional removal of unstable points: confidence < ``stable_confidence`` once ``unstable_after``
   frames have passed since the point was created.

Gradients flow from every fused attribute to depth, colour, features, poses and intrinsics (through
the vertex map, α and the radius, and with the soft association through its weights); the hard
association and the new-point decision are piecewise constant. Hard is the default (the thesis's soft
association, §3.3.2–3.3.3, measured 4.0× slower per frame: docs/methods.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from method._check import check_shape
from method.fusion.associate import associate, candidates, transform_planes
from method.fusion.soft import soft_weights
from method.fusion.surfel import DEFAULT_SIGMA, radial_confidence, radius_of
from method.fusion.voxelgroup import group_by_voxel
from method.geometry.se3 import se3_inverse
from method.geometry.vertex_normal import DEFAULT_MAX_DEPTH_JUMP
from method.structures.pointclouds import Pointclouds
from method.structures.rgbdimages import RGBDImages

__all__ = ["ASSOCIATIONS", "FusionConfig", "PointFusion", "fuse_frame", "FEATURE_RULES", "NORMAL_FLOOR", "PRESETS"]

FEATURE_RULES = ("mean", "max")
"""How a feature channel fuses: confidence-weighted mean (geometry, colour, material) or element-wise max."""

ASSOCIATIONS = ("hard", "soft")
"""Data association of fusion: one winner per live pixel, or the soft weights of :mod:`method.fusion.soft`."""

NORMAL_FLOOR = 1e-12
"""Norm floor when re-normalising averaged normals (opposite normals cannot match: the angle gate)."""


@dataclass(frozen=True)
class FusionConfig:
    """Options of ∇PointFusion (keyword arguments of :class:`PointFusion`).

    The defaults merge: a live pixel fuses into a map point within ρ along the surface over a 5×5
    neighbourhood, ρ = 1 cm held between 0.82 and 1.37 pixel footprints at 2 m (14.4 mm at 120×160, 10 mm at
    240×320, 6.0 mm at 480×640), a frame's new points are grouped per voxel of edge ρ, border and depth-edge
    pixels enter with one-sided normals and crease pixels (one-sided differences bending > 30°) are left out.
    On the analytic room (exact depth, 32 frames) that gives 0.46×, 0.34× and 0.29× gradslam 0.1.0's points at
    120×160, 240×320 and 480×640, each at a higher recall@1 cm and a lower exact surface error, for 1.3–1.4× the
    CPU time per frame of the plain fusion (``PRESETS["plain"]``: Keller's rules, one point per unmatched pixel,
    3×3 search). Reproduce: ``python -m bench.baselines.map_sweep --sizes 120x160 240x320 480x640 --frames 32
    --radii --presets default plain --gradslam`` and ``python -m method.fusion.timing --presets plain default``
    (docs/methods.md, *Defaults and the plain preset*). The crease mask assumes exact depth: on
    noisy depth one-sided differences bend everywhere (``FusionConfig.preset("plain")`` or a larger
    ``max_bend_deg`` there).
    """

    dist_th: float = 0.05
    """Largest 3-D distance (metres) between a live vertex and the map point it fuses into."""
    angle_th_deg: float = 20.0
    """Largest angle (degrees) between their normals."""
    sigma: float = DEFAULT_SIGMA
    """σ of the radial confidence falloff α = exp(−γ²/2σ²)."""
    search_px: int = 2
    """Half-size of the pixel neighbourhood searched for a map point (1: 3×3, 2: 5×5)."""
    max_depth_jump: float = DEFAULT_MAX_DEPTH_JUMP
    """Relative depth jump to a neighbour that masks a pixel's normal (depth discontinuity)."""
    max_bend_deg: float | None = 30.0
    """If set, also mask normals at creases bending more than this (degrees; the pixels on a crease, whose
    central difference mixes two faces, then do not enter the map). Fusion only: odometry's normals mask
    holes and depth jumps alone."""
    one_sided_normals: bool = True
    """If set, live pixels on the image border and next to holes or depth jumps get one-sided-difference
    normals and enter the map (``normal_map(one_sided=True)``) instead of being left out. Odometry keeps
    the central-difference normals."""
    unstable_after: int | None = None
    """If set, drop points still below ``stable_confidence`` this many frames after they were created."""
    stable_confidence: float = 3.0
    """Accumulated confidence at which a point counts as stable (α ≤ 1 per observation)."""
    merge_radius_px: float | None = 0.82
    """If set, a live pixel fuses only into a map point within this many pixel footprints (z/f at its depth)
    along the surface, else it becomes a new point (rule 3' of :mod:`method.fusion.associate`)."""
    merge_radius_m: float = 0.01
    """The merge radius sought (m; used with ``merge_radius_px``), held between ``merge_radius_px`` and
    ``merge_radius_max_px`` pixel footprints: ρ = max(px · fp, min(merge_radius_m, max_px · fp)), fp the footprint
    z/f. Without ``merge_radius_max_px`` it is a floor: the map's density stops growing below this spacing."""
    merge_radius_max_px: float | None = 1.37
    """If set, the merge radius is at most this many pixel footprints (where ``merge_radius_m`` would exceed it):
    a finer camera keeps a finer map. At 480×640 (fp = 4.4 mm at 2 m) the radius is then 6.0 mm instead of 1 cm,
    which is what holds the map's recall and exact surface error at gradslam's there (``python -m
    bench.baselines.map_sweep --sizes 480x640 --frames 32 --radii 0.0072 0.006``: 7.2 mm gave recall 0.999898
    against gradslam's 0.999944, 6 mm 0.999963 at 0.29× its points)."""
    merge_reference_depth_m: float | None = 2.0
    """If set, the footprints of the merge radius are counted at this depth (m) instead of each pixel's own: one
    radius per camera, fp = z_ref / f, that follows the image's resolution (a coarser camera merges over a larger
    radius) but not the distance to the surface."""
    association: str = "hard"
    """"hard" (one map point per live pixel, hard gates) or "soft" (thesis §3.3: every candidate of the
    neighbourhood weighted by its distance from the viewing ray and logistic gates; :mod:`method.fusion.soft`)."""
    soft_sigma_px: float = 0.5
    """Soft association: σ of the ray-distance Gaussian, in pixel footprints at the live depth."""
    soft_gate_width: float = 0.1
    """Soft association: width of the logistic gates relative to their thresholds."""
    new_point_voxel_m: float | str | None = "merge"
    """If set, a frame's unmatched pixels that share a world voxel of this edge (m) become one new point
    (:mod:`method.fusion.voxelgroup`) instead of one point each; "merge": the edge is the frame's merge radius ρ
    (needs ``merge_radius_px`` and ``merge_reference_depth_m``: one ρ per camera, so that a cloud's voxels share
    one edge), so that new points are as dense as the merge rule keeps the map."""

    def __post_init__(self):
        for name in ("dist_th", "angle_th_deg", "sigma"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: expected > 0, got {getattr(self, name)}")
        if self.search_px < 0:
            raise ValueError(f"search_px: expected ≥ 0, got {self.search_px}")
        if self.association not in ASSOCIATIONS:
            raise ValueError(f"association: expected one of {ASSOCIATIONS}, got {self.association!r}")
        for name in ("soft_sigma_px", "soft_gate_width"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: expected > 0, got {getattr(self, name)}")
        if self.merge_reference_depth_m is not None and not self.merge_reference_depth_m > 0:
            raise ValueError(f"merge_reference_depth_m: expected None or > 0, got {self.merge_reference_depth_m}")
        v = self.new_point_voxel_m
        if v == "merge":
            if self.merge_radius_px is None or self.merge_reference_depth_m is None:
                raise ValueError('new_point_voxel_m: "merge" needs merge_radius_px and merge_reference_depth_m (one '
                                 'merge radius per camera for its voxels to follow)')
        elif v is not None and (isinstance(v, str) or not v > 0):
            raise ValueError(f'new_point_voxel_m: expected None, "merge" or > 0, got {v!r}')
        if self.merge_radius_max_px is not None and not self.merge_radius_max_px > 0:
            raise ValueError(f"merge_radius_max_px: expected None or > 0, got {self.merge_radius_max_px}")

    @classmethod
    def preset(cls, name: str, **overrides) -> FusionConfig:
        """The named option set of :data:`PRESETS` with ``overrides`` (FusionConfig fields) on top."""
        if name not in PRESETS:
            raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {name!r}")
        return cls(**(PRESETS[name] | overrides))


PRESETS: dict[str, dict] = {
    "default": {},
    "plain": {"search_px": 1, "max_bend_deg": None, "one_sided_normals": False, "merge_radius_px": None,
              "merge_radius_m": 0.0, "merge_radius_max_px": None, "merge_reference_depth_m": None,
              "new_point_voxel_m": None},
}
"""Named option sets (FusionConfig fields over the defaults): "default" (the merging defaults) and "plain"
(Keller's fusion: every unmatched live pixel a new point, the 3×3 neighbourhood, central-difference normals
only, no crease mask; the defaults before merging was the default)."""


def _planes(x: torch.Tensor | None) -> torch.Tensor | None:
    """A packed attribute (P, C) as channel-first planes (C, P) ((P,) stays): free for maps that fusion wrote
    (their (P, C) tensors are transposed views of (C, P) planes), one copy for any other."""
    return x if x is None or x.dim() == 1 else x.T.contiguous()


def _take(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Columns idx of planes (C, N), or elements of (N,)."""
    return x.index_select(x.dim() - 1, idx)


def _live_surfels(frame: RGBDImages, T_world_cam: torch.Tensor, cfg: FusionConfig):
    """Valid pixels of a one-frame RGBDImages as world-frame surfels: planes (3, Q) and vectors (Q,)."""
    B, L, H, W = frame.shape
    V, N, ok = frame.vertex_normal_planes(max_depth_jump=cfg.max_depth_jump, max_bend_deg=cfg.max_bend_deg,
                                          one_sided=cfg.one_sided_normals)
    V, N, ok = V[:, 0], N[:, 0], ok[:, 0]  # (B, 3, H, W), (B, H, W)
    K = frame.K
    q = ok.reshape(-1).nonzero()[:, 0]  # (Q,) flat pixel index b·HW + row·W + col
    bq = q // (H * W)
    flat = lambda x: x.reshape(3, H * W) if B == 1 else x.transpose(0, 1).reshape(3, B * H * W)  # noqa: E731
    V_q, N_q = flat(V).index_select(1, q), flat(N).index_select(1, q)  # (3, Q) camera frame
    alpha = radial_confidence(K, H, W, cfg.sigma).reshape(-1).index_select(0, q)  # (Q,)
    f = 0.5 * (K[:, 0, 0] + K[:, 1, 1])  # (B,) focal length (px)
    f = f if B == 1 else f.index_select(0, bq)  # (Q,) each pixel's camera ((1,) broadcasts for one camera)
    live = {
        "points": transform_planes(T_world_cam, V_q, bq),
        "normals": transform_planes(T_world_cam, N_q, bq, rotate_only=True),
        "colors": frame.rgb[:, 0].reshape(-1, 3).T.index_select(1, q),
        "radius": radius_of(V_q[2], N_q[2], f),
        "depth": V_q[2],
        "focal": f,
    }
    feats = {k: x[:, 0].reshape(-1, x.shape[-1]).T.index_select(1, q) for k, x in frame.features.items()}
    return live, feats, alpha, q, bq, V


def passes_angle(n_map: torch.Tensor, n_live: torch.Tensor, angle_th_deg: float) -> torch.Tensor:
    """(Q, C) bool: candidate normals (Q, C, 3) within the angle gate of the live normals (Q, 3)."""
    return (n_map * n_live[:, None]).sum(-1) > math.cos(math.radians(angle_th_deg))


def merge_radius(live: dict, cfg: FusionConfig) -> torch.Tensor | None:
    """The merge radius ρ (m) of each live pixel, (Q,) (or (1,) for one camera at a reference depth), or None
    without rule 3': ρ = max(px · fp, min(merge_radius_m, max_px · fp)), fp = z / f the pixel footprint at the
    pixel's depth or at ``merge_reference_depth_m`` (FusionConfig)."""
    if cfg.merge_radius_px is None:
        return None
    f = live["focal"].detach()  # (Q,) or (1,) focal length (px)
    z = live["depth"].detach() if cfg.merge_reference_depth_m is None else cfg.merge_reference_depth_m
    fp = z / f  # (Q,) or (1,) m
    rho = torch.full_like(fp, cfg.merge_radius_m)
    if cfg.merge_radius_max_px is not None:
        rho = torch.minimum(rho, cfg.merge_radius_max_px * fp)
    return torch.maximum(rho, cfg.merge_radius_px * fp)


def _pairs(old, live, alpha, q, bq, cloud_idx, frame, T_world_cam, V, cfg: FusionConfig, merge):
    """Fusion pairs: live rows (M,), map rows (M,), weights (M,) and the new-point mask (Q,) of the live rows;
    ``merge`` the live pixels' merge radii (:func:`merge_radius`)."""
    T_cam_world = se3_inverse(T_world_cam.detach())
    pts, nrm, K = old["points"].detach(), old["normals"].detach(), frame.K.detach()
    f = live["focal"]  # (Q,) or (1,) focal length (px)
    if cfg.association == "hard":
        match = associate(pts, nrm, cloud_idx, T_cam_world, K, V.detach(), live["points"].detach(),
                          live["normals"].detach(), q, dist_th=cfg.dist_th, angle_th_deg=cfg.angle_th_deg,
                          search_px=cfg.search_px, merge_radius=merge)
        rows = (match >= 0).nonzero()[:, 0]  # live rows that fuse
        return rows, match.index_select(0, rows), alpha.index_select(0, rows), match < 0
    cand = candidates(pts, cloud_idx, T_cam_world, K, V.detach(), q, search_px=cfg.search_px)  # (Q, C)
    has = cand >= 0
    safe = cand.clamp_min(0)
    x_live, n_live = live["points"].T, live["normals"].T  # (Q, 3) views
    x_map, n_map = old["points"].T[safe], old["normals"].T[safe]  # (Q, C, 3)
    a, passes = soft_weights(x_live, n_live, T_world_cam[:, :3, 3].index_select(0, bq),
                             cfg.soft_sigma_px * live["depth"] / f, x_map, n_map,
                             dist_th=cfg.dist_th, angle_th_deg=cfg.angle_th_deg, gate_width=cfg.soft_gate_width)
    if merge is not None:  # the hard rule 3': within the merge radius along the surface, the gate along the normal
        e = x_map.detach() - x_live.detach()[:, None]  # (Q, C, 3)
        dn = (e * n_live.detach()[:, None]).sum(-1)
        passes = ((e * e).sum(-1) - dn * dn <= merge[:, None] ** 2) & (dn * dn < cfg.dist_th**2) & passes_angle(
            n_map.detach(), n_live.detach(), cfg.angle_th_deg)
    is_new = ~(passes & has).any(-1)  # (Q,) exactly the hard rule's new points
    keep = has & ~is_new[:, None]  # (Q, C) pairs that fuse
    rows, col = keep.nonzero().unbind(-1)
    return rows, cand[rows, col], alpha.index_select(0, rows) * a[rows, col], is_new


def _touched_rows(m: torch.Tensor, P: int) -> tuple[torch.Tensor, ...]:
    """``torch.unique(m, sorted=True, return_inverse=True)`` for map rows m (M,) in [0, P): the sorted touched
    rows (U,) and each pair's position among them (M,), by a mark and a running count (O(P + M), no sort);
    also the mark (P,) bool and every row's position among the touched ones (P,) (valid where marked)."""
    hit = torch.zeros(P, dtype=torch.bool, device=m.device).index_fill_(0, m, True)
    pos = torch.cumsum(hit, 0) - 1
    return hit.nonzero()[:, 0], pos.index_select(0, m), hit, pos


def fuse_frame(
    pointclouds: Pointclouds,
    frame: RGBDImages,
    T_world_cam: torch.Tensor,
    config: FusionConfig = FusionConfig(),
    feature_rules: dict[str, str] | None = None,
) -> Pointclouds:
    """Fuse one live frame into the map.

    Args:
        pointclouds: the map (B clouds, world frame); may be empty (see ``Pointclouds.empty``).
        frame: RGBDImages with L = 1 (its ``features`` are fused into the map's features).
        T_world_cam: (B, 4, 4) pose of the live camera (camera-to-world).
        config: fusion options.
        feature_rules: {feature name: "mean" | "max"}; unnamed features use "mean".

    Returns:
        The new map; ``timestep`` is one more than the input's. Its packed (P, C) attributes and features are
        transposed views of channel-first (C, P) tensors (the layout fusion computes in; see
        :mod:`method.fusion.associate`), so the next frame reads them without a copy.
    """
    check_shape(T_world_cam, f"{len(frame)} 4 4", "T_world_cam")
    if frame.shape[1] != 1:
        raise ValueError(f"frame: expected one frame (L = 1), got L = {frame.shape[1]}")
    if len(pointclouds) != len(frame):
        raise ValueError(f"pointclouds: expected {len(frame)} clouds (as frame), got {len(pointclouds)}")
    rules = dict(feature_rules or {})
    for k, r in rules.items():
        if r not in FEATURE_RULES:
            raise ValueError(f"feature_rules[{k!r}]: expected one of {FEATURE_RULES}, got {r!r}")
    t = pointclouds.timestep
    B, _, H, W = frame.shape
    live, lfeats, alpha, q, bq, V = _live_surfels(frame, T_world_cam, config)
    old = {k: _planes(pointclouds.attribute_packed(k)) for k in ("points", "normals", "colors", "confidence",
                                                                 "radius", "first_seen")}
    if pointclouds.has_points:
        missing = [k for k, v in old.items() if v is None]
        if missing:
            raise ValueError(f"pointclouds: fusion needs per-point {missing} (build the map with PointFusion)")
    ofeats = {k: _planes(pointclouds.feature_packed(k)) for k in pointclouds.feature_names}
    if pointclouds.has_points and set(ofeats) != set(lfeats):
        raise ValueError(f"frame.features: expected the map's channels {sorted(ofeats)}, got {sorted(lfeats)}")
    cloud_idx = pointclouds.packed_to_cloud_idx()
    P = old["points"].shape[1]
    merge = merge_radius(live, config)
    if P > 0:
        rows, m, w, is_new = _pairs(old, live, alpha, q, bq, cloud_idx, frame, T_world_cam, V, config, merge)
    else:
        rows, m, w, is_new = q[:0], q[:0], alpha[:0], torch.ones_like(q, dtype=torch.bool)
    # The new map is one gather per attribute from [old map | its U updated points | the appended points]:
    # ``src`` (P′,) says which column each new point comes from. Only the U touched points are recomputed, and
    # a gather saves just ``src`` for backward, so a frame costs O(U + Q) autograd memory plus one (P′,) index.
    # (Gathers run faster than index_copy's scatter on this CPU build.)
    upd, ufeats = {}, {}
    if P > 0:
        U, inv, hit, pos = _touched_rows(m, P)  # (U,), (M,) position of each pair's map row among the U
        c_U = old["confidence"].index_select(0, U)
        c_new_U = c_U.index_add(0, inv, w)  # c̄ + Σ w
        dim = lambda x: x.dim() - 1  # noqa: E731  the point axis of planes (C, P) and vectors (P,)

        def mean(x_old, x_live):
            num = c_U * _take(x_old, U)  # (C, U) or (U,)
            return num.index_add(dim(num), inv, w * _take(x_live, rows)) / c_new_U

        upd["points"] = mean(old["points"], live["points"])
        nrm = mean(old["normals"], live["normals"])  # (3, U); the norm as a sum over rows (linalg's is slow here)
        upd["normals"] = nrm / (nrm * nrm).sum(0, keepdim=True).sqrt().clamp_min(NORMAL_FLOOR)
        upd["colors"] = mean(old["colors"], live["colors"])
        upd["radius"] = mean(old["radius"], live["radius"])
        upd["confidence"] = c_new_U
        upd["first_seen"] = old["first_seen"].index_select(0, U)
        for k, x_old in ofeats.items():
            if rules.get(k, "mean") == "max":
                idx = inv[None].expand(x_old.shape[0], -1)
                ufeats[k] = x_old.index_select(1, U).scatter_reduce(1, idx, lfeats[k].index_select(1, rows), "amax",
                                                                    include_self=True)
            else:
                ufeats[k] = mean(x_old, lfeats[k])
        src = torch.where(hit, P + pos, torch.arange(P, device=q.device))  # (P,) old column or updated one
    else:
        U, src = q[:0], q[:0]
    # append the unmatched live pixels as new points
    add = is_new.nonzero()[:, 0]
    appended = {k: _take(live[k], add) for k in ("points", "normals", "colors", "radius")}
    appended["confidence"] = alpha.index_select(0, add)
    appended["first_seen"] = torch.full_like(appended["confidence"], float(t))
    added_feats = {k: _take(lfeats[k], add) for k in lfeats}
    added_cidx = bq.index_select(0, add)
    if config.new_point_voxel_m is not None:
        voxel = config.new_point_voxel_m
        if voxel == "merge":  # the frame's merge radius: one per camera, or per new point
            voxel = float(merge[0]) if merge.numel() == 1 else merge.index_select(0, add)
        appended, added_feats, added_cidx = group_by_voxel(appended, added_feats, added_cidx, voxel, rules,
                                                           NORMAL_FLOOR)
    A = added_cidx.shape[0]
    src = torch.cat([src, P + U.shape[0] + torch.arange(A, device=q.device)])  # (P + A,)

    def gather(x_old, x_upd, x_app):  # (C, ·) or (·,) parts; x_old and x_upd may be absent (an empty map)
        empty = x_app[..., :0]
        return torch.cat([empty if x_old is None else x_old, empty if x_upd is None else x_upd, x_app],
                         -1).index_select(-1, src)

    cidx = torch.cat([cloud_idx, added_cidx], 0)
    if config.unstable_after is not None or B > 1:
        order = torch.argsort(cidx, stable=True)
        if config.unstable_after is not None:
            conf, seen = (gather(old[k], upd.get(k), appended[k]).detach() for k in ("confidence", "first_seen"))
            keep = ~((conf < config.stable_confidence) & (t - seen >= config.unstable_after))
            order = order[keep[order]]
        src, cidx = src.index_select(0, order), cidx.index_select(0, order)
    attrs = {k: gather(old[k], upd.get(k), appended[k]) for k in appended}
    feats = {k: gather(ofeats.get(k), ufeats.get(k), added_feats[k]) for k in lfeats}
    lengths = torch.bincount(cidx, minlength=B)
    packed = lambda d: {k: v.T if v.dim() == 2 else v for k, v in d.items()}  # noqa: E731  (C, P) → (P, C) views
    return Pointclouds.from_packed(packed(attrs), packed(feats), lengths, timestep=t + 1)


VIEW_MARGIN = 0.25
"""Frame-to-model odometry aligns the live frame to the map points that its start pose (or the retry's) sees
within this fraction of the image's width and height beyond each border (and in front of the camera): ICP
pairs projectively, so the others cannot pair unless the frame moves by more than that (0.25 of a 70° image:
~17°) — and each of its iterations would project them all, a cost that grew with the map (the time per frame
of the long-sequence track's 120×160 loop grew with it before this cull)."""


def _near_view(target, T_world_cam: torch.Tensor, K: torch.Tensor, H: int, W: int):
    """The OdometryTarget's points (B, M) seen from any of the poses T_world_cam (S, B, 4, 4) or (B, 4, 4) with
    intrinsics K (B, 3, 3) within :data:`VIEW_MARGIN` of the image: a compacted target (B, M' ≤ M), padded."""
    from method.odometry.base import OdometryTarget

    T = T_world_cam.detach() if T_world_cam.dim() == 4 else T_world_cam.detach()[None]  # (S, B, 4, 4)
    T_cw = se3_inverse(T)
    p = target.points_world.detach()  # (B, M, 3)
    pc = p[None] @ T_cw[..., :3, :3].transpose(-1, -2) + T_cw[..., None, :3, 3]  # (S, B, M, 3) camera frames
    z = pc[..., 2]
    Kd = K.detach()[None, :, None]  # (1, B, 1, 3, 3)
    zs = z.clamp_min(1e-9)
    u = Kd[..., 0, 0] * pc[..., 0] / zs + Kd[..., 0, 2]
    v = Kd[..., 1, 1] * pc[..., 1] / zs + Kd[..., 1, 2]
    mu, mv = VIEW_MARGIN * W, VIEW_MARGIN * H
    seen = ((z > 0) & (u >= -mu) & (u <= W - 1 + mu) & (v >= -mv) & (v <= H - 1 + mv)).any(0) & target.valid
    counts = seen.sum(1)  # (B,)
    M = int(counts.max())
    if M == target.valid.shape[1]:
        return target
    order = torch.argsort((~seen).to(torch.int8), dim=1, stable=True)[:, :M]  # (B, M') the seen points first
    take = lambda x: x.gather(1, order[..., None].expand(-1, -1, x.shape[-1]) if x.dim() == 3 else order)  # noqa: E731
    valid = torch.arange(M, device=counts.device)[None] < counts[:, None]  # (B, M')
    return OdometryTarget(take(target.points_world), take(target.normals_world), valid,
                          None if target.intensity is None else take(target.intensity))


MOTION_MODELS = ("constant_velocity", "none")
"""Initial pose of frame i's odometry: the last motion repeated, or the previous pose."""


def predict_constant_velocity(T_world_cam_before: torch.Tensor, T_world_cam_last: torch.Tensor) -> torch.Tensor:
    """Constant-velocity prediction ``T_last · T_before⁻¹ · T_last`` (..., 4, 4): the last frame-to-frame
    motion ``T_before⁻¹ T_last`` (in the last camera's frame) applied once more. Differentiable."""
    check_shape(T_world_cam_before, "* 4 4", "T_world_cam_before")
    check_shape(T_world_cam_last, "* 4 4", "T_world_cam_last")
    T = T_world_cam_last @ se3_inverse(T_world_cam_before) @ T_world_cam_last
    # One Björck step R ← R (3I − RᵀR) / 2 takes ‖RᵀR − I‖ = ε to O(ε²): the product triples the inputs'
    # rounding, and a chain of retries (each frame predicted from the last two) grew it ×2.4 per frame
    # (3e-4 after 12 frames of a 24×32 sequence) without it; smooth, so gradients pass.
    R = T[..., :3, :3]
    eye = torch.eye(3, dtype=T.dtype, device=T.device)
    R = R @ (1.5 * eye - 0.5 * R.transpose(-1, -2) @ R)
    return torch.cat([torch.cat([R, T[..., :3, 3:]], -1), T[..., 3:, :]], -2)


class PointFusion(torch.nn.Module):
    """∇PointFusion SLAM: odometry + surfel fusion over RGB-D sequences.

    Args:
        odom: "gt" (use ``frames.poses``), "icp" or "gradicp" (``method.odometry.make_odometry``).
        feature_rules: {feature name: "mean" | "max"} for the channels of ``frames.features``.
        odom_target: "model" (align the live frame to the map) or "frame" (to the previous frame).
        odom_options: keyword arguments for ``make_odometry``.
        preset: the :data:`PRESETS` option set that ``options`` start from ("default" or "plain").
        motion_model: what :meth:`forward` does where the odometry of frame i ≥ 2 reports failure (every
            frame's odometry starts at the previous pose ``T_{i−1}``): "constant_velocity" (default) runs it
            once more from the prediction ``T_{i−1} · T_{i−2}⁻¹ · T_{i−1}`` (the last frame-to-frame motion
            repeated, :func:`predict_constant_velocity`) and keeps that outcome where it succeeds or where the
            first start found no overlap; "none" does not retry (gradslam's choice). A frame whose odometry
            found no overlap keeps its start pose; a "degenerate geometry" one keeps the solver's bounded
            estimate. The prediction is
            not the first start: on the analytic orbit (32 frames) ICP started at it converges in 2
            iterations to small biases that the next prediction extrapolates, and they grew frame by frame
            until tracking was lost; from the previous pose they do not accumulate. The geometry benchmark
            measures both models on the dataset's rooms (``ours_icp``, ``ours_icp_prev_pose``).
        **options: :class:`FusionConfig` fields (``dist_th``, ``angle_th_deg``, ``sigma`` …) over the preset.

    Example (a 20-pixel focal length: the merge radius is 0.82 footprints at 2 m, 8.2 cm, and new points are
    grouped per voxel of that edge):
        >>> K = torch.eye(4)[None, None].clone(); K[..., 0, 0] = K[..., 1, 1] = 20.0; K[..., :2, 2] = 7.5
        >>> frames = RGBDImages(torch.rand(1, 2, 16, 16, 3), torch.ones(1, 2, 16, 16, 1), K,
        ...                     torch.eye(4).expand(1, 2, 4, 4))
        >>> pcs, poses = PointFusion()(frames)
        >>> pcs.num_points_per_pointcloud().tolist()  # 16 × 16 pixels 5 cm apart: one point per 8.2 cm voxel
        [100]
        >>> PointFusion(preset="plain")(frames)[0].num_points_per_pointcloud().tolist()  # central normals: 14 × 14
        [196]
    """

    def __init__(self, odom: str = "gt", feature_rules: dict[str, str] | None = None, *, odom_target: str = "model",
                 odom_options: dict | None = None, motion_model: str = "constant_velocity", preset: str = "default",
                 **options):
        super().__init__()
        if odom not in ("gt", "icp", "gradicp"):
            raise ValueError(f"odom: expected 'gt', 'icp' or 'gradicp', got {odom!r}")
        if odom_target not in ("model", "frame"):
            raise ValueError(f"odom_target: expected 'model' or 'frame', got {odom_target!r}")
        if motion_model not in MOTION_MODELS:
            raise ValueError(f"motion_model: expected one of {MOTION_MODELS}, got {motion_model!r}")
        self.motion_model = motion_model
        fields = {f.name for f in dataclasses.fields(FusionConfig)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise ValueError(f"options: unknown {unknown}; expected some of {sorted(fields)}")
        self.config = FusionConfig.preset(preset, **options)
        self.feature_rules = dict(feature_rules or {})
        for k, r in self.feature_rules.items():
            if r not in FEATURE_RULES:
                raise ValueError(f"feature_rules[{k!r}]: expected one of {FEATURE_RULES}, got {r!r}")
        self.odom_name, self.odom_target = odom, odom_target
        self.odom_options = dict(odom_options or {})
        self._odom = None
        self.last_odometry = None
        """The OdometryResult of the last ``step`` (None for "gt" or the first frame)."""

    def forward(self, frames: RGBDImages) -> tuple[Pointclouds, torch.Tensor]:
        """Fuse a whole sequence.

        Args:
            frames: RGBDImages (B, L, H, W); ``poses`` required for odom="gt" (for icp/gradicp, frame 0's pose
                anchors the trajectory if given, else the identity).

        Returns:
            (map, poses (B, L, 4, 4) T_world_cam used for each frame).
        """
        B, L = frames.shape[:2]
        pcs = Pointclouds.empty(B, device=frames.device, dtype=frames.dtype,
                                features={k: v.shape[-1] for k, v in frames.features.items()})
        poses, prev = [], None
        for i in range(L):
            live = frames[:, i:i + 1]
            init = None
            if self.odom_name != "gt" and self.motion_model == "constant_velocity" and len(poses) >= 2:
                init = predict_constant_velocity(poses[-2], poses[-1])
            pcs, T = self.step(pcs, live, prev, T_world_cam_retry=init)
            poses.append(T)
            prev = live.with_poses(T[:, None])
        return pcs, torch.stack(poses, 1)

    def step(self, pointclouds: Pointclouds | None, live_frame: RGBDImages, prev_frame: RGBDImages | None = None,
             *, T_world_cam_init: torch.Tensor | None = None, T_world_cam_retry: torch.Tensor | None = None):
        """Localise one frame and fuse it.

        Args:
            pointclouds: the map so far (None: empty).
            live_frame: RGBDImages with L = 1.
            prev_frame: the previous frame with its (estimated) pose, L = 1; needed by icp/gradicp after
                the first frame (initial pose; the target for odom_target="frame").
            T_world_cam_init: (B, 4, 4) where the odometry starts (default: ``prev_frame``'s pose).
            T_world_cam_retry: (B, 4, 4) a second start where the odometry reports failure from the first
                (e.g. :func:`predict_constant_velocity`); ``last_odometry`` then holds the retry's outcome for
                the elements where it succeeded or the first start found no overlap. A frame whose kept run
                found no overlap keeps that run's start pose; a degenerate one keeps its bounded estimate.

        Returns:
            (new map, T_world_cam (B, 4, 4) of the live frame).
        """
        B = len(live_frame)
        if pointclouds is None:
            pointclouds = Pointclouds.empty(B, device=live_frame.device, dtype=live_frame.dtype,
                                            features={k: v.shape[-1] for k, v in live_frame.features.items()})
        if self.odom_name == "gt" or not pointclouds.has_points:
            if live_frame.poses is None:
                if self.odom_name == "gt":
                    raise ValueError("live_frame.poses: odom='gt' needs T_world_cam for every frame")
                T = torch.eye(4, device=live_frame.device, dtype=live_frame.dtype).expand(B, 4, 4)
            else:
                T = live_frame.poses[:, 0]
            self.last_odometry = None
        else:
            T = self._localise(pointclouds, live_frame, prev_frame, T_world_cam_init, T_world_cam_retry)
        return fuse_frame(pointclouds, live_frame, T, self.config, self.feature_rules), T

    def _localise(self, pointclouds, live_frame, prev_frame, T_init, T_retry):
        from method.odometry import make_odometry
        from method.odometry.base import LiveFrame, OdometryResult, OdometryTarget
        from method.odometry.color import luminance

        if prev_frame is None or prev_frame.poses is None:
            raise ValueError(f"prev_frame: odom={self.odom_name!r} needs the previous frame with its pose")
        if self._odom is None:
            self._odom = make_odometry(self.odom_name, **self.odom_options)
        cfg = self.config
        colored = float(self.odom_options.get("color_weight", 0.0)) > 0  # the colour term needs intensities
        V, N, ok = live_frame.vertex_normal_maps(max_depth_jump=cfg.max_depth_jump)  # no crease mask (FusionConfig)
        live = LiveFrame(V[:, 0], N[:, 0], ok[:, 0], live_frame.K, luminance(live_frame.rgb[:, 0]) if colored else None)
        T_prev = prev_frame.poses[:, -1]
        if T_init is None:
            T_init = T_prev
        else:
            check_shape(T_init, f"{len(live_frame)} 4 4", "T_world_cam_init")
        if T_retry is not None:
            check_shape(T_retry, f"{len(live_frame)} 4 4", "T_world_cam_retry")
        if self.odom_target == "model":
            colors = pointclouds.colors_padded
            if colored and colors is None:
                raise ValueError("pointclouds.colors_padded: the colour term (color_weight > 0) needs the map's "
                                 "colours")
            target = _near_view(OdometryTarget(pointclouds.points_padded, pointclouds.normals_padded,
                                               pointclouds.padded_mask, luminance(colors) if colored else None),
                                T_init if T_retry is None else torch.stack([T_init, T_retry]), live_frame.K,
                                *live_frame.shape[2:])
        else:
            Vp, Np, okp = (m[:, -1:] for m in prev_frame.vertex_normal_maps(max_depth_jump=cfg.max_depth_jump))
            target = OdometryTarget.from_frame(LiveFrame(Vp[:, 0], Np[:, 0], okp[:, 0], prev_frame.K,
                                                         luminance(prev_frame.rgb[:, -1]) if colored else None), T_prev)
        result = self._odom(live, target, T_init)
        start = T_init
        if T_retry is not None and bool(result.failed.any()):
            # start the failed batch elements once more at T_retry; keep the retry's outcome where it succeeded
            # or where the first start found no overlap at all (a degenerate first estimate is kept otherwise)
            idx = result.failed.nonzero()[:, 0]
            again = self._odom(live.select(idx), target.select(idx), T_retry[idx])
            use = ~again.failed | result.no_overlap[idx]
            idx, again_rows = idx[use], use.nonzero()[:, 0]
            reason = list(result.reason)
            for j, b in zip(again_rows.tolist(), idx.tolist()):
                reason[b] = again.reason[j]
            result = OdometryResult(
                T_world_cam=result.T_world_cam.index_put((idx,), again.T_world_cam[again_rows]),
                failed=result.failed.index_put((idx,), again.failed[again_rows]),
                reason=reason, iterations=result.iterations + again.iterations,
                residual=result.residual.index_put((idx,), again.residual[again_rows]))
            start = T_init.index_put((idx,), T_retry[idx])
        self.last_odometry = result
        # "no overlap" keeps the start; "degenerate geometry" keeps the solver's bounded estimate (its
        # constrained directions solved, the rest near the start: never worse than the start there).
        # ``last_odometry.failed`` / ``.reason`` say which frames were flagged.
        return torch.where(result.no_overlap[:, None, None], start, result.T_world_cam)
