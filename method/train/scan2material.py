"""Training task of Scan2Material (thesis §5.3) on the dataset's room sequences, and its evaluation.

Each step (randomness from the step's generator, :mod:`method.train.loop`): one room sequence is drawn,
then a window of ``frames`` consecutive frames (the thesis's overfit experiment: 4); the model
(:class:`method.nets.scan2material.Scan2Material`) fuses it with ∇PointFusion and predicts per-point
diffuse, specular and roughness; the loss compares them with the ground-truth passes fused onto the same
points. Losses (``S2M_LOSSES``): "l1" (sum over the values of the mean absolute error over points),
"reflection" (§5.3), "disentangled" and "integrated" (its L_DR / L_IR variants), from
``method.material.losses``, with the fused normals.

Frames can be subsampled by ``stride`` (every stride-th pixel; K scaled accordingly: a new pixel j is the
old pixel stride·j, so fx, fy, cx, cy are divided by stride under the integer-pixel-centre convention).

Evaluation (:func:`evaluate_scan2material`): per-point predictions splatted into each camera of the window
(``method.geometry.zbuffer.splat_points``) and scored with SSIM (:func:`method.metrics.maps.map_ssim`) against
that frame's passes; pixels that received no point, or have no depth, are set to 0 in both images before SSIM, and the
coverage (fraction of depth pixels that got a point) is reported beside it.

Held-out evaluation with the fusion ablation (:func:`fuse_room`, :func:`score_room`; the ``scan2material`` benchmark
track): every frame of a room is fused once (ground-truth poses, the material passes mean-fused onto the points:
the per-point truth); each pixel of each frame is given the map point that the fusion's own association rule
(:func:`method.fusion.associate.associate`, hard winner, the same gates and neighbourhood) picks for it against the
final map — the point↔pixel index. A row's per-pixel prediction is then its per-point prediction written back
through that index (:func:`write_back`), or, for the per-frame network, its own per-pixel output; normals are the
fused ones for fused rows (rotated into each camera) and the frame's own vertex-map normals otherwise. Scored
pixels: those with a point and not an emitter (both counted); SSIM per map and frame (:func:`method.metrics.map_ssim`,
excluded pixels 0 in both images), averaged over the room's frames; per-point MAE against the fused truth, the
prediction at a point being the mean over its scored pixels (for a fused row exactly its own per-point value).

Model variants (:class:`Scan2MaterialVariant`, ``Scan2MaterialTaskConfig.fusion`` / ``.head``): the embedding fused
by "max" (thesis) or "mean", or "none" (each frame alone: U-Net → per-pixel decoder); the head a PVConv network or
a per-point MLP (:class:`method.nets.pvconv.PointMLP`) with at least as many parameters.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import torch

from dataformat import layout
from method.nets.scan2material import POINT_MAPS, Scan2Material, Scan2MaterialConfig, Scan2MaterialOutput

S2M_LOSSES = ("l1", "reflection", "disentangled", "integrated")
FUSIONS = ("max", "mean", "none")
"""How the per-pixel embeddings meet: fused by element-wise max (thesis) or confidence-weighted mean, or not at all."""
HEADS = ("pvconv", "mlp")
"""What turns (position, normal, embedding) into materials: PointVoxelNet, or a per-point MLP of the same capacity."""
LABEL_PASSES = ("normal", "emitter")
"""Passes a Sequence carries for scoring only."""
SCORED_MAPS = ("normal", "diffuse", "roughness", "specular")
"""The maps scored by SSIM (method.metrics.MAP_NAMES order); normals come from the geometry, not the network."""


@dataclasses.dataclass(frozen=True)
class Scan2MaterialTaskConfig:
    """What Scan2Material learns from."""

    loss: str = "reflection"
    """One of S2M_LOSSES."""
    frames: int = 4
    """Consecutive frames per training sample (thesis §5.5: 4)."""
    stride: int = 1
    """Pixel subsampling of the frames (1: full resolution)."""
    n_samples: int = 9
    """Light/view samples per point of the reflection losses."""
    net: Scan2MaterialConfig = Scan2MaterialConfig()
    fusion: str = "max"
    """One of FUSIONS ("none": the per-frame network, which needs head "mlp")."""
    head: str = "pvconv"
    """One of HEADS."""

    def __post_init__(self):
        if self.loss not in S2M_LOSSES:
            raise ValueError(f"loss: expected one of {S2M_LOSSES}, got {self.loss!r}")
        if self.fusion not in FUSIONS or self.head not in HEADS:
            raise ValueError(f"fusion, head: expected one of {FUSIONS} and {HEADS}, got {self.fusion!r}, {self.head!r}")
        if self.fusion == "none" and self.head != "mlp":
            raise ValueError("fusion 'none' (each frame alone) decodes per pixel: expected head 'mlp', got "
                             f"{self.head!r}")
        if self.frames < 1 or self.stride < 1:
            raise ValueError(f"frames, stride: expected ≥ 1, got {self.frames}, {self.stride}")


@dataclasses.dataclass(frozen=True)
class Sequence:
    """One room sequence in memory, batch of 1, channels last."""

    scene_id: str
    rgb: torch.Tensor
    """(1, L, H, W, 3) linear colour."""
    depth: torch.Tensor
    """(1, L, H, W, 1) z-depth along the optical axis (m), 0 = no hit."""
    K: torch.Tensor
    """(3, 3) intrinsics of the (subsampled) frames."""
    T_world_cam: torch.Tensor
    """(L, 4, 4) camera-to-world poses."""
    material: dict[str, torch.Tensor]
    """Ground-truth passes among diffuse/specular/roughness present in the data, (1, L, H, W, C)."""
    labels: dict[str, torch.Tensor] = dataclasses.field(default_factory=dict)
    """Passes used only for scoring, where present: "normal" (1, L, H, W, 3) unit shading normals in the OpenCV
    camera frame, "emitter" (1, L, H, W, 1) 1 where the first hit emits light."""

    @property
    def num_frames(self) -> int:
        return self.rgb.shape[1]

    def frames(self, start: int, count: int, device: torch.device | str = "cpu"):
        """``(RGBDImages (1, count, H, W) with poses, material {k: (1, count, H, W, C)})`` on ``device``."""
        from method.structures.rgbdimages import RGBDImages

        sl = slice(start, start + count)
        intr = torch.eye(4, dtype=self.K.dtype)
        intr[:3, :3] = self.K
        frames = RGBDImages(self.rgb[:, sl].to(device), self.depth[:, sl].to(device), intr[None, None].to(device),
                            self.T_world_cam[None, sl].to(device))
        return frames, {k: v[:, sl].to(device) for k, v in self.material.items()}

    def label_frames(self, start: int, count: int, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        """``labels`` of frames start … start + count − 1, {k: (1, count, H, W, C)} on ``device``."""
        return {k: v[:, start:start + count].to(device) for k, v in self.labels.items()}


def subsample(seq: Sequence, stride: int) -> Sequence:
    """Every ``stride``-th pixel of every frame, with K scaled (module docstring)."""
    if stride == 1:
        return seq
    K = seq.K.clone()
    K[:2] /= stride  # fx, fy, cx, cy (K[0,1] skew too)
    sub = lambda x: x[:, :, ::stride, ::stride].contiguous()  # noqa: E731
    return dataclasses.replace(seq, rgb=sub(seq.rgb), depth=sub(seq.depth), K=K,
                               material={k: sub(v) for k, v in seq.material.items()},
                               labels={k: sub(v) for k, v in seq.labels.items()})


def load_sequences(root: str | Path, scene_ids: list[str], stride: int = 1) -> list[Sequence]:
    """Room sequences from the dataset (``method.io.dataset.load_scene``), subsampled by ``stride``."""
    from method.io.dataset import load_scene

    out = []
    for sid in scene_ids:
        s = load_scene(root, sid)
        material = {k: s.passes[k] for k in POINT_MAPS if k in s.passes}
        if not material:
            raise ValueError(f"{root}/{layout.scene_dir(sid)}: no material pass among {list(POINT_MAPS)}")
        labels = {k: s.passes[k] for k in LABEL_PASSES if k in s.passes}
        out.append(subsample(Sequence(sid, s.rgbd.rgb, s.rgbd.depth, s.K, s.T_world_cam, material, labels), stride))
    return out


def synthetic_room_sequence(H: int = 48, W: int = 64, L: int = 4, *, index: int = 0) -> Sequence:
    """The analytic box room of ``method.io.synthetic.room_frames`` with a procedural material, for runs
    without a dataset: per world point p (m), v = ½ + ½ sin(a p_x + 2 p_y + 4 p_z) with a = 3 + index; diffuse
    mixes (0.8, 0.3, 0.2) and (0.2, 0.5, 0.8) by v; specular (grey) 0.02 + 0.3 v; roughness 0.15 + 0.7 (1 − v).
    ``index`` also turns the orbit's start by 40° · index, so different indices are different "rooms" (the
    tests' train / val / test splits). rgb is the room's own procedural colour (not a render of this
    material); labels: the exact normals of the ray caster (camera frame) and no emitter."""
    from method.geometry.projection import unproject_depth
    from method.io.synthetic import look_at, orbit_room, render, scene_frames

    poses = []
    for i in range(L):
        a = math.radians(40.0 * index + 10.0 * i)
        poses.append(look_at((1.2 * math.cos(a), 1.2 * math.sin(a), 1.2), (0.0, 0.0, 0.5)))
    f = scene_frames(orbit_room(), torch.stack(poses), H, W)
    K = f.K[0]
    T = f.poses[0]  # (L, 4, 4)
    _, normals_cam, _ = render(orbit_room(), T.double(), K.double(), H, W)  # (L, H, W, 3)
    pts_cam = unproject_depth(f.depth[0], K.expand(L, 3, 3))  # (L, H, W, 3)
    p = torch.einsum("lij,lhwj->lhwi", T[:, :3, :3], pts_cam) + T[:, None, None, :3, 3]  # (L, H, W, 3) world
    v = (0.5 + 0.5 * torch.sin((3 + index) * p[..., 0] + 2 * p[..., 1] + 4 * p[..., 2]))[None, ..., None]
    a, b = torch.tensor([0.8, 0.3, 0.2]), torch.tensor([0.2, 0.5, 0.8])
    material = {"diffuse": a * v + b * (1 - v), "specular": (0.02 + 0.3 * v).expand(1, L, H, W, 3).contiguous(),
                "roughness": 0.15 + 0.7 * (1 - v)}
    labels = {"normal": normals_cam[None].float(), "emitter": torch.zeros(1, L, H, W, 1)}
    return Sequence(f"synthetic_room_{index}", f.rgb, f.depth, K, T, material, labels)


def point_l1(pred: dict[str, torch.Tensor], target: dict[str, torch.Tensor], mask: torch.Tensor) -> torch.Tensor:
    """Sum over the values in ``target`` of the mean |pred − target| over valid points and channels."""
    w = mask[..., None].to(next(iter(target.values())).dtype)  # (B, N, 1)
    return sum(((pred[k] - target[k].detach()).abs() * w).sum() / (w.sum() * target[k].shape[-1]).clamp_min(1)
               for k in target)


def point_loss(name: str, out, *, n_samples: int, generator: torch.Generator | None) -> torch.Tensor:
    """The loss ``name`` (S2M_LOSSES) of a :class:`Scan2MaterialOutput`."""
    from method.material import losses

    pred, target, mask = out.pred, out.target, out.valid
    if name == "l1":
        return point_l1(pred, target, mask)
    if name == "reflection":
        return losses.reflection_loss(pred, target, out.normals, n_samples, generator, mask=mask)
    if name == "disentangled":
        return losses.disentangled_reflection_loss(pred, target, out.normals, n_samples, generator, mask=mask)
    if name == "integrated":
        return losses.integrated_reflection_loss(pred, target, out.normals, mask=mask)
    raise ValueError(f"loss: expected one of {S2M_LOSSES}, got {name!r}")


class Scan2MaterialTask:
    """:class:`method.train.loop.Task` for :class:`Scan2Material` on in-memory sequences."""

    def __init__(self, config: Scan2MaterialTaskConfig, sequences: list[Sequence], source: Any = None):
        if not sequences:
            raise ValueError("sequences: expected at least one room sequence")
        short = [s.scene_id for s in sequences if s.num_frames < config.frames]
        if short:
            raise ValueError(f"sequences {short}: fewer than frames={config.frames} frames")
        self.config, self.sequences, self.source = config, sequences, source

    def config_dict(self) -> dict[str, Any]:
        return {"kind": "scan2material", **dataclasses.asdict(self.config), "source": self.source,
                "scenes": [s.scene_id for s in self.sequences]}

    def build_model(self) -> Scan2Material:
        c = self.config
        if c.fusion == "max" and c.head == "pvconv":
            return Scan2Material(c.net)
        return Scan2MaterialVariant(c.net, fusion=c.fusion, head=c.head)

    def loss(self, model: Scan2Material, generator: torch.Generator, device: torch.device) -> torch.Tensor:
        c = self.config
        seq = self.sequences[int(torch.randint(0, len(self.sequences), (1,), generator=generator))]
        start = int(torch.randint(0, seq.num_frames - c.frames + 1, (1,), generator=generator))
        frames, material = seq.frames(start, c.frames, device)
        out = model(frames, material)
        return point_loss(c.loss, out, n_samples=c.n_samples, generator=generator)


def train_mean_values(sequences: list[Sequence]) -> dict[str, torch.Tensor]:
    """The trivial predictor ``train_mean`` of Scan2Material: per value the mean over every depth pixel of every
    frame of ``sequences`` (C,) (float64)."""
    sums: dict[str, torch.Tensor] = {}
    count = 0
    for seq in sequences:
        has_depth = seq.depth[..., 0] > 0  # (1, L, H, W)
        count += int(has_depth.sum())
        for k, v in seq.material.items():
            sums[k] = sums.get(k, 0) + v[has_depth].double().sum(0)  # (C,)
    return {k: v / max(count, 1) for k, v in sums.items()}


def evaluate_scan2material_sequences(model: Scan2Material, sequences: list[Sequence], *, frames: int = 4,
                                     constant: dict[str, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """Per sequence (n,): SSIM per value (diffuse, specular, roughness present in the data), "mean" over them, and
    "coverage", over the first ``frames`` frames (module docstring).

    ``constant`` {value: (C,)} replaces the model's per-point predictions by those constants (the trivial
    predictors); the fused points, and so the splatted pixels, are the model's (they do not depend on its
    weights: fusion uses the depth and the poses).
    """
    from method.geometry.zbuffer import splat_points
    from method.metrics.maps import map_ssim

    device = next(model.parameters()).device
    scores: dict[str, list[float]] = {}
    was_training = model.training
    model.eval()
    for seq in sequences:
        count = min(frames, seq.num_frames)
        rgbd, material = seq.frames(0, count, device)
        with torch.no_grad():
            out = model(rgbd, material)
        pts = out.points[0][out.valid[0]]  # (N, 3)
        H, W = rgbd.shape[2:]
        per: dict[str, list[float]] = {}
        cov = []
        for t in range(count):
            T = rgbd.poses[0, t]
            has_depth = rgbd.depth[0, t, ..., 0] > 0  # (H, W)
            for k, target in material.items():
                values = out.pred[k][0][out.valid[0]]  # (N, C)
                if constant is not None:
                    values = constant[k].to(values).expand_as(values)
                img, hit = splat_points(pts, values, seq.K.to(device), T, H, W)
                m = (hit & has_depth).to(img.dtype)  # (H, W)
                gt = target[0, t].permute(2, 0, 1)  # (C, H, W)
                s = map_ssim({k: (img * m)[None]}, {k: (gt * m)[None]})[k]  # the one SSIM rule (method.metrics)
                per.setdefault(k, []).append(float(s))
            cov.append(float((hit & has_depth).sum() / has_depth.sum().clamp_min(1)))
        for k, v in per.items():
            scores.setdefault(k, []).append(sum(v) / len(v))
        scores.setdefault("mean", []).append(sum(sum(v) / len(v) for v in per.values()) / len(per))
        scores.setdefault("coverage", []).append(sum(cov) / len(cov))
    model.train(was_training)
    return {k: torch.tensor(v, dtype=torch.float64) for k, v in scores.items()}


def evaluate_scan2material(model: Scan2Material, sequences: list[Sequence], *, frames: int = 4) -> dict[str, float]:
    """Means over the sequences of :func:`evaluate_scan2material_sequences` (for SSIM-vs-time curves)."""
    return {k: float(v.mean()) for k, v in evaluate_scan2material_sequences(model, sequences, frames=frames).items()}


# ---------------------------------------------------------------------------------------------- model variants
def _n_params(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


class Scan2MaterialVariant(Scan2Material):
    """Scan2Material with the ablation's options (module docstring); ``fusion="max", head="pvconv"`` computes what
    :class:`Scan2Material` computes.

    Args:
        config: widths and fusion options, as Scan2Material's.
        fusion: one of FUSIONS. "none": every frame alone — the U-Net's embeddings of a frame's pixels, with their
            world-frame vertices and normals (the frame's own vertex/normal maps, with FusionConfig()'s normal
            options, so its pixels are the ones fusion takes in), go through the per-pixel decoder as one cloud
            per frame; nothing crosses frames.
        head: one of HEADS; "mlp" is :meth:`PointMLP.matching` the PointVoxelNet's parameter count (4 hidden
            layers), so the rows compare at equal capacity.

    Shapes: as :class:`Scan2Material`. With fusion "none" the output's "points" are the pixels, frame after frame:
    ``points (B, L·H·W, 3)``, ``valid (B, L·H·W)`` (pixels with a valid normal), ``target`` the per-pixel passes,
    ``pointclouds`` None.
    """

    def __init__(self, config: Scan2MaterialConfig | None = None, *, fusion: str = "max",
                 head: str = "pvconv"):
        config = Scan2MaterialConfig() if config is None else config
        super().__init__(config)
        if fusion not in FUSIONS or head not in HEADS:
            raise ValueError(f"fusion, head: expected one of {FUSIONS} and {HEADS}, got {fusion!r}, {head!r}")
        if fusion == "none" and head != "mlp":
            raise ValueError(f"fusion 'none' decodes per pixel: expected head 'mlp', got {head!r}")
        self.fusion, self.head = fusion, head
        if head == "mlp":
            from method.nets.pvconv import PointMLP

            self.pvcnn = PointMLP.matching(_n_params(self.pvcnn), 3 + config.embedding, POINT_MAPS)

    def forward(self, frames, material: dict[str, torch.Tensor] | None = None) -> Scan2MaterialOutput:
        if self.fusion == "none":
            return self._per_frame(frames, material)
        from method.fusion.pointfusion import PointFusion
        from method.structures.rgbdimages import RGBDImages

        material = {k: v for k, v in (material or {}).items() if k in POINT_MAPS}
        features = {"embedding": self.embed(frames), **material}
        fused_in = RGBDImages(frames.rgb, frames.depth, frames.intrinsics, frames.poses, features)
        rules = {"embedding": self.fusion, **{k: "mean" for k in material}}
        pcl, _ = PointFusion(odom=self.config.odom, feature_rules=rules)(fused_in)
        points, normals, valid = pcl.points_padded, pcl.normals_padded, pcl.padded_mask  # (B, N, 3), (B, N)
        pred = self.pvcnn(points, torch.cat([normals, pcl.feature("embedding")], dim=-1), valid)
        return Scan2MaterialOutput(points=points, normals=normals, valid=valid, pred=pred,
                                   target={k: pcl.feature(k) for k in material}, pointclouds=pcl)

    def _per_frame(self, frames, material) -> Scan2MaterialOutput:
        from method.fusion.pointfusion import FusionConfig

        B, L, H, W = frames.shape
        emb = self.embed(frames)  # (B, L, H, W, m)
        cfg = FusionConfig()  # the normals (and so the pixels) the fused rows' fusion takes in
        V, N, ok = frames.vertex_normal_maps(max_depth_jump=cfg.max_depth_jump, max_bend_deg=cfg.max_bend_deg,
                                             one_sided=cfg.one_sided_normals)  # (B, L, H, W, 3) camera, (B, L, H, W)
        R, t = frames.poses[..., :3, :3], frames.poses[..., :3, 3]  # (B, L, 3, 3), (B, L, 3)
        p_world = torch.einsum("blij,blhwj->blhwi", R, V) + t[:, :, None, None]  # (B, L, H, W, 3)
        n_world = torch.einsum("blij,blhwj->blhwi", R, N)
        flat = lambda x: x.reshape(B * L, H * W, x.shape[-1])  # noqa: E731  one cloud per frame
        pred = self.pvcnn(flat(p_world), torch.cat([flat(n_world), flat(emb)], -1), ok.reshape(B * L, H * W))
        per_b = lambda x: x.reshape(B, L * H * W, x.shape[-1])  # noqa: E731  (B, L·H·W, C)
        material = {k: v for k, v in (material or {}).items() if k in POINT_MAPS}
        return Scan2MaterialOutput(points=per_b(p_world), normals=per_b(n_world), valid=ok.reshape(B, L * H * W),
                                   pred={k: per_b(v) for k, v in pred.items()},
                                   target={k: per_b(v) for k, v in material.items()}, pointclouds=None)


# ---------------------------------------------------------------------------------------------- held-out scoring
@dataclasses.dataclass(frozen=True)
class RoomFusion:
    """One room's frames fused once, with each pixel's map point (what every row is scored through). B = 1."""

    scene_id: str
    frames: object
    """RGBDImages (1, L, H, W) with poses (the fused frames)."""
    points: torch.Tensor
    """(P, 3) fused points, world frame (m)."""
    normals: torch.Tensor
    """(P, 3) fused unit normals, world frame."""
    truth: dict[str, torch.Tensor]
    """Per-point truth {value: (P, C)}: the material passes mean-fused onto the points."""
    index: torch.Tensor
    """(L, H, W) long: the point of each pixel (−1: no point covers it)."""
    pixels: dict[str, torch.Tensor]
    """Per-pixel truth {map: (L, H, W, C)} of the maps in SCORED_MAPS present (normal in the camera frame)."""
    emitter: torch.Tensor
    """(L, H, W) bool: pixels whose first hit emits (excluded from every score)."""
    frame_normals: torch.Tensor
    """(L, H, W, 3) each frame's own vertex-map normals (camera frame, 0 where invalid): the unfused rows' normals."""

    @property
    def scored(self) -> torch.Tensor:
        """(L, H, W) bool: pixels with a point that are not emitters."""
        return (self.index >= 0) & ~self.emitter


def pixel_point_index(pointclouds, frames, config=None) -> torch.Tensor:
    """The map point each pixel of each frame associates with (the fusion's own rule, module docstring).

    Args:
        pointclouds: ``method.Pointclouds`` (B clouds) with points and normals, world frame.
        frames: RGBDImages (B, L, H, W) with poses T_world_cam.
        config: the ``method.fusion.pointfusion.FusionConfig`` whose gates, neighbourhood, merge radius and normal
            options to use (default: FusionConfig()); the association is always the hard winner.

    Returns:
        (B, L, H, W) long packed point indices, −1 where no point passes the gates or the pixel has no valid
        normal (no depth, border, depth jump).
    """
    from method.fusion.associate import associate, transform_planes
    from method.fusion.pointfusion import FusionConfig, merge_radius
    from method.geometry.se3 import se3_inverse

    cfg = FusionConfig() if config is None else config
    B, L, H, W = frames.shape
    out = torch.full((B, L, H * W), -1, dtype=torch.long, device=frames.device)
    if not pointclouds.has_points:
        return out.reshape(B, L, H, W)
    with torch.no_grad():
        pts = pointclouds.attribute_packed("points").T.contiguous()  # (3, P)
        nrm = pointclouds.attribute_packed("normals").T.contiguous()
        cloud_idx = pointclouds.packed_to_cloud_idx()
        V, N, ok = frames.vertex_normal_planes(max_depth_jump=cfg.max_depth_jump, max_bend_deg=cfg.max_bend_deg,
                                               one_sided=cfg.one_sided_normals)  # (B, L, 3, H, W), (B, L, H, W)
        K = frames.K
        f = 0.5 * (K[:, 0, 0] + K[:, 1, 1])  # (B,) px
        for t in range(L):
            T = frames.poses[:, t]  # (B, 4, 4)
            q = ok[:, t].reshape(-1).nonzero()[:, 0]  # (Q,) flat b·HW + row·W + col
            bq = q // (H * W)
            Vq = V[:, t].transpose(0, 1).reshape(3, B * H * W).index_select(1, q)  # (3, Q) camera frame
            Nq = N[:, t].transpose(0, 1).reshape(3, B * H * W).index_select(1, q)
            merge = merge_radius({"focal": f.index_select(0, bq), "depth": Vq[2]}, cfg)  # (Q,) m or None
            match = associate(pts, nrm, cloud_idx, se3_inverse(T), K, V[:, t], transform_planes(T, Vq, bq),
                              transform_planes(T, Nq, bq, rotate_only=True), q, dist_th=cfg.dist_th,
                              angle_th_deg=cfg.angle_th_deg, search_px=cfg.search_px, merge_radius=merge)
            out[bq, t, q % (H * W)] = match
    return out.reshape(B, L, H, W)


def write_back(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Per-point values written into the pixels that hold each point.

    Args:
        values: (P, C) per-point values.
        index: (..., H, W) long point of each pixel, −1 for none.

    Returns:
        (..., H, W, C): ``values[index]``, 0 where index is −1.

    Example:
        >>> write_back(torch.tensor([[1.0], [2.0]]), torch.tensor([[1, -1], [0, 0]]))[..., 0]
        tensor([[2., 0.],
                [1., 1.]])
    """
    got = values.index_select(0, index.clamp_min(0).reshape(-1)).reshape(*index.shape, values.shape[-1])
    return got * (index >= 0)[..., None].to(values.dtype)


def fuse_room(seq: Sequence, count: int | None = None, device: torch.device | str = "cpu",
              fusion_options: dict | None = None) -> RoomFusion:
    """Fuse the first ``count`` frames of ``seq`` (None: all) with ground-truth poses and index its pixels.

    ``fusion_options``: :class:`method.fusion.pointfusion.FusionConfig` fields (default: its defaults, what the
    models' own fusion uses). An absent "emitter" label means no emitter.
    """
    from method.fusion.pointfusion import PointFusion
    from method.structures.rgbdimages import RGBDImages

    count = seq.num_frames if count is None else min(count, seq.num_frames)
    rgbd, material = seq.frames(0, count, device)
    labels = seq.label_frames(0, count, device)
    slam = PointFusion(odom="gt", feature_rules={k: "mean" for k in material}, **(fusion_options or {}))
    with torch.no_grad():
        pcl, _ = slam(RGBDImages(rgbd.rgb, rgbd.depth, rgbd.intrinsics, rgbd.poses, material))
        index = pixel_point_index(pcl, rgbd, slam.config)[0]  # (L, H, W)
        _, N, ok = rgbd.vertex_normal_maps(max_depth_jump=slam.config.max_depth_jump,
                                           max_bend_deg=slam.config.max_bend_deg,
                                           one_sided=slam.config.one_sided_normals)
    pixels = {k: v[0] for k, v in {**material, **labels}.items() if k in SCORED_MAPS}
    emitter = labels["emitter"][0, ..., 0] > 0.5 if "emitter" in labels else torch.zeros_like(index, dtype=torch.bool)
    return RoomFusion(seq.scene_id, rgbd, pcl.points_packed, pcl.normals_packed,
                      {k: pcl.feature_packed(k) for k in material}, index, pixels, emitter,
                      (N * ok[..., None])[0])


def baseline_pixels(room: RoomFusion, values: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A trivial row's per-pixel prediction: the constant ``values`` {value: (C,)} at every pixel, and the frame's
    own vertex-map normals."""
    L, H, W = room.index.shape
    out = {k: v.to(room.frame_normals).expand(L, H, W, v.shape[-1]) for k, v in values.items()}
    return {**out, "normal": room.frame_normals}


def network_pixels(model: torch.nn.Module, room: RoomFusion) -> dict[str, torch.Tensor]:
    """A network's per-pixel prediction on a room {map: (L, H, W, C)} (under no_grad, eval mode; module docstring).

    A fused model's own fusion gives the room's points (fusion is geometry-only: the same depth, poses and options
    give the same map, bit for bit on CPU). Where it does not (float summation order on a GPU can flip a
    borderline association), the model's own map is indexed instead, with a warning; pixels its map does not
    cover then hold 0 (still scored, on the room's pixels).
    """
    was = model.training
    model.eval()
    dev = next(model.parameters()).device
    with torch.no_grad():
        out = model(room.frames.to(device=dev), None)
    model.train(was)
    here = room.index.device  # the result lives with the room
    L, H, W = room.index.shape
    if out.pointclouds is None:  # per-frame network: its pixels are the frames' pixels, in order
        pix = {k: v[0].reshape(L, H, W, -1).to(here) for k, v in out.pred.items()}
        return {**pix, "normal": room.frame_normals}
    pts = out.points[0][out.valid[0]].to(here)  # (P, 3)
    pred = {k: v[0][out.valid[0]].to(here) for k, v in out.pred.items()}  # {k: (P, C)}
    index, normals = room.index, room.normals
    if pts.shape != room.points.shape or not torch.allclose(pts, room.points, atol=1e-5):
        import warnings

        from method.fusion.pointfusion import FusionConfig

        warnings.warn(f"{room.scene_id}: the model's fusion gave {pts.shape[0]} points, the room's "
                      f"{room.points.shape[0]} (or different ones); writing back through the model's own map",
                      stacklevel=2)
        index = pixel_point_index(out.pointclouds.to(device=here), room.frames, FusionConfig())[0]
        normals = out.normals[0][out.valid[0]].to(here)
    pix = {k: write_back(v, index) for k, v in pred.items()}
    R_cam_world = room.frames.poses[0, :, :3, :3].transpose(-1, -2)  # (L, 3, 3)
    n_cam = torch.einsum("lij,lhwj->lhwi", R_cam_world, write_back(normals, index))  # (L, H, W, 3)
    return {**pix, "normal": n_cam}


def score_room(room: RoomFusion, pixels: dict[str, torch.Tensor]) -> dict[str, float]:
    """Scores of one row's per-pixel prediction on one room (module docstring).

    Args:
        room: from :func:`fuse_room`.
        pixels: {map: (L, H, W, C)} for every map of ``room.pixels``.

    Returns:
        {"ssim_<map>": mean over frames, "ssim_mean": mean over the maps, "mae_<value>": per-point MAE of the values
        in ``room.truth`` (mean over points with a scored pixel and channels), "mae_mean"}.
    """
    from method.metrics.maps import map_ssim

    m = room.scored  # (L, H, W)
    w = m[..., None].to(room.frame_normals.dtype)
    per_frame = map_ssim({k: (pixels[k] * w).permute(0, 3, 1, 2) for k in room.pixels},
                         {k: (room.pixels[k] * w).permute(0, 3, 1, 2) for k in room.pixels})  # {k: (L,)}
    out = {f"ssim_{k}": float(v.mean()) for k, v in per_frame.items() if k != "mean"}
    out["ssim_mean"] = float(per_frame["mean"].mean())
    idx = room.index[m]  # (S,) point of each scored pixel
    P = room.points.shape[0]
    counts = torch.zeros(P, dtype=w.dtype, device=w.device).index_add_(0, idx, torch.ones_like(idx, dtype=w.dtype))
    seen = counts > 0
    maes = []
    for k, truth in room.truth.items():
        sums = torch.zeros(P, truth.shape[-1], dtype=w.dtype, device=w.device).index_add_(0, idx, pixels[k][m])
        at_point = sums / counts.clamp_min(1)[:, None]  # (P, C) the row's mean prediction at each point
        out[f"mae_{k}"] = float((at_point[seen] - truth[seen]).abs().mean())
        maes.append(out[f"mae_{k}"])
    if maes:
        out["mae_mean"] = sum(maes) / len(maes)
    return out


def coverage_counts(room: RoomFusion) -> list[dict[str, int]]:
    """Per frame: pixels, no_depth, emitter (excluded), uncovered (no point, not an emitter), scored."""
    rows = []
    has_depth = room.frames.depth[0, ..., 0] > 0  # (L, H, W)
    for t in range(room.index.shape[0]):
        e, c = room.emitter[t], room.index[t] >= 0
        rows.append({"frame": t, "pixels": int(c.numel()), "no_depth": int((~has_depth[t]).sum()),
                     "emitter": int(e.sum()), "uncovered": int((~c & ~e).sum()), "scored": int((c & ~e).sum())})
    return rows
