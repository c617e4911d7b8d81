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
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from method.nets.scan2material import POINT_MAPS, Scan2Material, Scan2MaterialConfig

S2M_LOSSES = ("l1", "reflection", "disentangled", "integrated")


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

    def __post_init__(self):
        if self.loss not in S2M_LOSSES:
            raise ValueError(f"loss: expected one of {S2M_LOSSES}, got {self.loss!r}")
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


def subsample(seq: Sequence, stride: int) -> Sequence:
    """Every ``stride``-th pixel of every frame, with K scaled (module docstring)."""
    if stride == 1:
        return seq
    K = seq.K.clone()
    K[:2] /= stride  # fx, fy, cx, cy (K[0,1] skew too)
    sub = lambda x: x[:, :, ::stride, ::stride].contiguous()  # noqa: E731
    return dataclasses.replace(seq, rgb=sub(seq.rgb), depth=sub(seq.depth), K=K,
                               material={k: sub(v) for k, v in seq.material.items()})


def load_sequences(root: str | Path, scene_ids: list[str], stride: int = 1) -> list[Sequence]:
    """Room sequences from the dataset (``method.io.dataset.load_scene``), subsampled by ``stride``."""
    from method.io.dataset import load_scene

    out = []
    for sid in scene_ids:
        s = load_scene(root, sid)
        material = {k: s.passes[k] for k in POINT_MAPS if k in s.passes}
        if not material:
            raise ValueError(f"{root}/scenes/{sid}: no material pass among {list(POINT_MAPS)}")
        out.append(subsample(Sequence(sid, s.rgbd.rgb, s.rgbd.depth, s.K, s.T_world_cam, material), stride))
    return out


def synthetic_room_sequence(H: int = 48, W: int = 64, L: int = 4) -> Sequence:
    """The analytic box room of ``method.io.synthetic.room_frames`` with a procedural material, for runs
    without a dataset: per world point p (m), v = ½ + ½ sin(3 p_x + 2 p_y + 4 p_z); diffuse mixes
    (0.8, 0.3, 0.2) and (0.2, 0.5, 0.8) by v; specular (grey) 0.02 + 0.3 v; roughness 0.15 + 0.7 (1 − v).
    rgb is the room's own procedural colour (not a render of this material)."""
    from method.geometry.projection import unproject_depth
    from method.io.synthetic import room_frames

    f = room_frames(H, W, L, step_deg=10.0)
    K = f.K[0]
    pts_cam = unproject_depth(f.depth[0], K.expand(L, 3, 3))  # (L, H, W, 3)
    T = f.poses[0]  # (L, 4, 4)
    p = torch.einsum("lij,lhwj->lhwi", T[:, :3, :3], pts_cam) + T[:, None, None, :3, 3]  # (L, H, W, 3) world
    v = (0.5 + 0.5 * torch.sin(3 * p[..., 0] + 2 * p[..., 1] + 4 * p[..., 2]))[None, ..., None]  # (1, L, H, W, 1)
    a, b = torch.tensor([0.8, 0.3, 0.2]), torch.tensor([0.2, 0.5, 0.8])
    material = {"diffuse": a * v + b * (1 - v), "specular": (0.02 + 0.3 * v).expand(1, L, H, W, 3),
                "roughness": 0.15 + 0.7 * (1 - v)}
    return Sequence("synthetic_room", f.rgb, f.depth, K, T, material)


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
        return Scan2Material(self.config.net)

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
