"""Scan2Material: viewing cosine, max-fused embeddings and mean-fused targets, gradients end to end, training."""

from __future__ import annotations

import math

import pytest
import torch

from method.geometry.projection import unproject_depth
from method.nets.scan2material import Scan2Material, Scan2MaterialConfig, viewing_cosine
from method.structures.rgbdimages import RGBDImages
from method.train.loop import LoopConfig, step_generator, train
from method.train.scan2material import (
    S2M_LOSSES,
    Scan2MaterialTask,
    Scan2MaterialTaskConfig,
    Sequence,
    evaluate_scan2material,
    subsample,
)

SMALL = Scan2MaterialConfig(unet_widths=(8, 16), embedding=8, pv_widths=(16, 16), pv_resolutions=(8, 4), head_width=16)
H, W, L = 24, 32, 4
K = torch.tensor([[30.0, 0, (W - 1) / 2], [0, 30.0, (H - 1) / 2], [0, 0, 1]])


def synthetic_sequence(L: int = L) -> Sequence:
    """A wall 2 m in front of a camera sliding sideways; material stripes fixed in the world (x)."""
    poses = torch.eye(4).repeat(L, 1, 1)
    poses[:, 0, 3] = torch.linspace(0, 0.2, L)
    xx = torch.arange(W).float()[None, None].expand(L, H, W)
    x_world = (xx - K[0, 2]) / K[0, 0] * 2.0 + poses[:, 0, 3][:, None, None]
    v = (0.5 + 0.5 * torch.sin(6 * x_world))[None, ..., None]  # (1, L, H, W, 1)
    mat = {"diffuse": v * torch.tensor([0.8, 0.3, 0.2]), "specular": (0.04 + 0.2 * v).expand(1, L, H, W, 3),
           "roughness": 0.2 + 0.6 * v}
    return Sequence("synthetic", mat["diffuse"] * 0.8, torch.full((1, L, H, W, 1), 2.0), K, poses, mat)


class TestViewingCosine:
    def test_fronto_parallel_plane(self):
        # normal (0, 0, −1) facing the camera: cos θ = (0,0,−1)·(−r/|r|) = 1/|r| = 1/√(1 + x² + y²), r = (x, y, 1)
        normals = torch.tensor([0.0, 0.0, -1.0]).expand(1, H, W, 3)
        cos = viewing_cosine(normals, K[None], torch.ones(1, H, W, dtype=torch.bool))
        rows, cols = torch.meshgrid(torch.arange(H).float(), torch.arange(W).float(), indexing="ij")
        x, y = (cols - K[0, 2]) / K[0, 0], (rows - K[1, 2]) / K[1, 1]
        torch.testing.assert_close(cos[0, ..., 0], 1 / torch.sqrt(1 + x**2 + y**2))

    def test_tilted_plane_against_angle_to_camera(self):
        # independent reference: the angle between the normal and the vector from the 3-D point to the camera
        n = torch.tensor([0.3, -0.2, -0.9])
        n = n / n.norm()
        depth = torch.rand(1, H, W, 1, generator=torch.Generator().manual_seed(0)) + 1
        points = unproject_depth(depth, K[None])  # (1, H, W, 3)
        want = (n * (-points / points.norm(dim=-1, keepdim=True))).sum(-1)
        valid = torch.ones(1, H, W, dtype=torch.bool)
        valid[0, :3] = False
        got = viewing_cosine(n.expand(1, H, W, 3), K[None], valid)[..., 0]
        torch.testing.assert_close(got[0, 3:], want[0, 3:])
        assert (got[0, :3] == 0).all()


class TestFusion:
    @staticmethod
    def _two_views():
        """Two frames from the same pose with the same depth but different colour and material."""
        g = torch.Generator().manual_seed(1)
        Kh = torch.eye(4)
        Kh[:3, :3] = K
        rgb = torch.rand(1, 2, H, W, 3, generator=g)
        mat = {"diffuse": torch.rand(1, 2, H, W, 3, generator=g), "roughness": torch.rand(1, 2, H, W, 1, generator=g)}
        frames = RGBDImages(rgb, torch.full((1, 2, H, W, 1), 2.0), Kh[None, None], torch.eye(4).expand(1, 2, 4, 4))
        return frames, mat

    def test_embedding_is_max_and_material_is_mean(self):
        torch.manual_seed(0)
        net = Scan2Material(SMALL)
        frames, mat = self._two_views()
        with torch.no_grad():
            out = net(frames, mat)
            emb = net.embed(frames)  # (1, 2, H, W, m)
        pts = out.points[0][out.valid[0]]  # (N, 3), camera = world frame
        uv = pts[:, :2] / pts[:, 2:] * K.diagonal()[:2] + K[:2, 2]
        col, row = uv[:, 0].round().long(), uv[:, 1].round().long()
        assert len(pts) > 100 and torch.allclose(uv, torch.stack([col, row], 1).float(), atol=1e-3)
        want_emb = emb[0, :, row, col].amax(dim=0)  # (N, m): element-wise max over the two frames
        torch.testing.assert_close(out.pointclouds.feature("embedding")[0][out.valid[0]], want_emb)
        for k in mat:  # same pose, same pixel ⇒ equal confidences ⇒ the plain mean
            torch.testing.assert_close(out.target[k][0][out.valid[0]], mat[k][0, :, row, col].mean(0))

    def test_permuted_frames_give_the_same_points_and_prediction(self):
        # thesis §5.3: the max makes the fused embedding order-invariant. Two frames of the same pose: swapping
        # them fuses the same pixels into the same points, so embedding (max), target (mean) and prediction agree.
        torch.manual_seed(0)
        net = Scan2Material(SMALL)
        frames, mat = self._two_views()
        swapped = RGBDImages(frames.rgb[:, [1, 0]], frames.depth[:, [1, 0]], frames.intrinsics, frames.poses)
        with torch.no_grad():
            a = net(frames, mat)
            b = net(swapped, {k: v[:, [1, 0]] for k, v in mat.items()})
        assert torch.equal(a.valid, b.valid) and a.valid.sum() > 100
        torch.testing.assert_close(b.points, a.points)
        torch.testing.assert_close(b.pointclouds.feature("embedding"), a.pointclouds.feature("embedding"), rtol=0,
                                   atol=0)
        assert not torch.equal(net.embed(frames)[:, 0], net.embed(frames)[:, 1])  # the two views do differ
        for k in a.pred:
            torch.testing.assert_close(b.pred[k], a.pred[k])
        for k in a.target:
            torch.testing.assert_close(b.target[k], a.target[k])

    def test_gradient_reaches_the_unet(self):
        torch.manual_seed(0)
        net = Scan2Material(SMALL)
        frames, mat = self._two_views()
        out = net(frames, mat)
        sum(((out.pred[k] - out.target[k]).abs() * out.valid[..., None]).mean() for k in out.target).backward()
        for name, p in net.named_parameters():
            assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert net.unet.out.weight.grad.abs().sum() > 0 and net.pvcnn.head[-1].weight.grad.abs().sum() > 0

    def test_any_number_of_frames(self):
        torch.manual_seed(0)
        net = Scan2Material(SMALL)
        seq = synthetic_sequence(3)
        for count in (1, 3):
            frames, mat = seq.frames(0, count)
            out = net(frames, mat)
            assert out.pred["diffuse"].shape == (1, out.valid.shape[1], 3)
            assert set(out.target) == {"diffuse", "specular", "roughness"}


def test_subsample_scales_intrinsics():
    # the new pixel j is the old pixel 2j: both unproject to the same 3-D point
    seq = synthetic_sequence(1)
    seq.depth[0, 0, ..., 0] = torch.rand(H, W, generator=torch.Generator().manual_seed(2)) + 1
    sub = subsample(seq, 2)
    old = unproject_depth(seq.depth[:, 0], seq.K[None])[0, ::2, ::2]
    new = unproject_depth(sub.depth[:, 0], sub.K[None])[0]
    torch.testing.assert_close(new, old)


def test_every_loss_has_finite_gradients():
    for name in S2M_LOSSES:
        task = Scan2MaterialTask(Scan2MaterialTaskConfig(loss=name, frames=2, net=SMALL), [synthetic_sequence(2)])
        torch.manual_seed(0)
        model = task.build_model()
        loss = task.loss(model, step_generator(0, 0), torch.device("cpu"))
        loss.backward()
        assert torch.isfinite(loss) and loss > 0, name
        assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None), name


@pytest.mark.slow
def test_short_training_reduces_loss_and_scores(tmp_path):
    # 25 Adam steps (lr 3e-3) of L1 on one synthetic sequence of 4 frames: the mean loss of the last 5 steps
    # falls below 70 % of the first 5 (measured: 0.85 -> 0.37 over 30 steps).
    seq = synthetic_sequence()
    task = Scan2MaterialTask(Scan2MaterialTaskConfig(loss="l1", net=SMALL), [seq])
    res = train(task, LoopConfig(steps=25, lr=3e-3, device="cpu", checkpoint_every=0), tmp_path)
    loss = res.losses["loss"]
    assert loss.tail(5).mean() < 0.7 * loss.head(5).mean()
    scores = evaluate_scan2material(res.model, [seq])
    assert set(scores) == {"diffuse", "specular", "roughness", "mean", "coverage"}
    assert 0.5 < scores["coverage"] <= 1 and all(math.isfinite(v) for v in scores.values())
