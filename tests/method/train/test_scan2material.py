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


# ------------------------------------------------------------------------------------------ held-out scoring
def _plane_sequence(L: int = 1, hole=(2, 3), emitter=(3, 5), H: int = 6, W: int = 8) -> Sequence:
    """A fronto-parallel wall at 2 m seen L times from the identity pose, random material, one depth hole and one
    emitter pixel."""
    g = torch.Generator().manual_seed(4)
    Kp = torch.tensor([[10.0, 0, (W - 1) / 2], [0, 10.0, (H - 1) / 2], [0, 0, 1]], dtype=torch.float64)
    depth = torch.full((1, L, H, W, 1), 2.0, dtype=torch.float64)
    depth[0, :, hole[0], hole[1]] = 0
    mat = {"diffuse": torch.rand(1, L, H, W, 3, generator=g, dtype=torch.float64),
           "specular": torch.rand(1, L, H, W, 3, generator=g, dtype=torch.float64),
           "roughness": torch.rand(1, L, H, W, 1, generator=g, dtype=torch.float64)}
    em = torch.zeros(1, L, H, W, 1, dtype=torch.float64)
    em[0, :, emitter[0], emitter[1]] = 1
    normal = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(1, L, H, W, 3).contiguous()
    return Sequence("plane", torch.rand(1, L, H, W, 3, generator=g, dtype=torch.float64), depth, Kp,
                    torch.eye(4, dtype=torch.float64).repeat(L, 1, 1), mat, {"normal": normal, "emitter": em})


PLAIN = {"search_px": 1, "max_bend_deg": None, "one_sided_normals": False, "merge_radius_px": None,
         "merge_radius_m": 0.0, "merge_reference_depth_m": None, "new_point_voxel_m": None}
"""Keller's fusion (central-difference normals, one point per unmatched pixel, 3×3 search): the hand counts
below assume it, whatever the defaults."""


class TestHeldOutScoring:
    def test_uncovered_and_emitter_pixels_counted_on_a_hand_made_case(self):
        # 6×8 image: central-difference normals need both 4-neighbours, so the border ring (6·8 − 4·6 = 24 pixels)
        # has none; the hole at (2, 3) removes itself and its 4 neighbours (all interior): 24 − 5 = 19 pixels get a
        # point. The emitter at (3, 5) has a point but is excluded: 18 scored, 48 − 19 = 29 uncovered, 1 no depth.
        from method.train.scan2material import coverage_counts, fuse_room

        room = fuse_room(_plane_sequence(), fusion_options=PLAIN)
        assert coverage_counts(room) == [{"frame": 0, "pixels": 48, "no_depth": 1, "emitter": 1, "uncovered": 29,
                                          "scored": 18}]
        assert room.points.shape == (19, 3)

    def test_index_points_at_the_pixel_s_own_vertex(self):
        from method.train.scan2material import fuse_room

        seq = _plane_sequence()
        room = fuse_room(seq, fusion_options=PLAIN)
        rows, cols = (room.index[0] >= 0).nonzero().unbind(-1)
        p = room.points[room.index[0, rows, cols]]  # (S, 3)
        want = torch.stack([(cols - seq.K[0, 2]) / 10.0 * 2.0, (rows - seq.K[1, 2]) / 10.0 * 2.0,
                            torch.full_like(rows, 2, dtype=torch.float64)], -1)  # z K⁻¹ [u, v, 1]
        torch.testing.assert_close(p, want, rtol=0, atol=1e-12)

    @pytest.mark.parametrize("options", [PLAIN, None], ids=["plain", "defaults"])
    def test_write_back_of_true_values_reproduces_the_pixels_exactly(self, options):
        # one frame, pixels 0.2 m apart (no merging, no voxel grouping): every point is one pixel, so its fused
        # truth is that pixel's value and writing it back through the index must give the per-pixel truth bit for
        # bit (a wrong or shifted index would not)
        from method.train.scan2material import fuse_room, score_room, write_back

        room = fuse_room(_plane_sequence(H=16, W=20), fusion_options=options)  # SSIM needs ≥ 11 px
        assert room.scored.sum() >= 14 * 18 - 5 - 1  # at least the interior pixels with central normals
        m = room.scored
        for k, v in room.truth.items():
            got = write_back(v, room.index)
            # bit for bit with Keller's rules; the defaults' voxel grouping divides a one-pixel group's sum by its
            # weight (1 ulp)
            torch.testing.assert_close(got[m], room.pixels[k][m], rtol=0, atol=0 if options is PLAIN else 1e-15)
            assert (got[room.index < 0] == 0).all()
        pixels = {k: write_back(v, room.index) for k, v in room.truth.items()}
        pixels["normal"] = room.pixels["normal"]
        s = score_room(room, pixels)
        assert s["mae_diffuse"] == 0 and s["mae_roughness"] == 0 and s["ssim_mean"] == pytest.approx(1.0)

    def test_two_views_of_one_pose_share_their_points(self):
        from method.train.scan2material import fuse_room

        room = fuse_room(_plane_sequence(L=2), fusion_options=PLAIN)
        assert room.points.shape == (19, 3) and torch.equal(room.index[0], room.index[1])
        for k, v in room.truth.items():  # equal confidences: the plain mean of the two frames
            got = v[room.index[0][room.index[0] >= 0]]
            want = room.pixels[k][:, room.index[0] >= 0].mean(0)
            torch.testing.assert_close(got, want)

    def test_every_row_scores_the_same_pixels(self):
        from method.train.scan2material import (
            Scan2MaterialVariant,
            baseline_pixels,
            fuse_room,
            network_pixels,
            score_room,
            synthetic_room_sequence,
        )

        room = fuse_room(synthetic_room_sequence(24, 32, 2, index=1))
        rows = {"constant": baseline_pixels(room, {k: torch.full((v.shape[-1],), 0.5) for k, v in room.truth.items()})}
        for fusion, head in (("max", "pvconv"), ("mean", "pvconv"), ("max", "mlp"), ("none", "mlp")):
            torch.manual_seed(0)
            rows[fusion + head] = network_pixels(Scan2MaterialVariant(SMALL, fusion=fusion, head=head), room)
        for name, pix in rows.items():
            assert set(pix) == {"normal", "diffuse", "specular", "roughness"}, name
            assert (pix["roughness"][room.scored] > 0).all(), name  # a prediction at every scored pixel (sigmoid > 0)
            s = score_room(room, pix)
            assert all(math.isfinite(v) for v in s.values()), name
        # the per-point MLP has at least PVConv's parameters (the narrowest such width)
        pv = Scan2MaterialVariant(SMALL, fusion="max", head="pvconv")
        mlp = Scan2MaterialVariant(SMALL, fusion="max", head="mlp")
        assert sum(p.numel() for p in mlp.pvcnn.parameters()) >= sum(p.numel() for p in pv.pvcnn.parameters())


def test_unet_first_layer_gradient_through_fusion_matches_finite_differences():
    # float64 end to end: U-Net → ∇PointFusion (max) → PVConv → L1 on the fused points. The association is
    # geometry-only (it does not move with the U-Net's weights), so the loss is smooth in them away from the
    # kinks of max/LeakyReLU/|·|; central differences with h = 1e-6 then agree to ~1e-6 relative.
    from method.train.scan2material import point_l1

    torch.manual_seed(0)
    net = Scan2Material(SMALL).double()
    seq = synthetic_sequence(2)
    frames, mat = seq.frames(0, 2)
    frames = frames.to(dtype=torch.float64)
    mat = {k: v.double() for k, v in mat.items()}
    weight = net.unet.down[0][0].weight  # the U-Net's first convolution

    def loss():
        out = net(frames, mat)
        return point_l1(out.pred, out.target, out.valid)

    loss().backward()
    grad = weight.grad.clone()
    assert torch.isfinite(grad).all() and grad.abs().sum() > 0
    g = torch.Generator().manual_seed(5)
    picks = torch.randint(0, weight.numel(), (4,), generator=g).tolist()
    picks.append(int(grad.abs().argmax()))
    h = 1e-6
    with torch.no_grad():
        for i in picks:
            w = weight.view(-1)
            w[i] += h
            up = float(loss())
            w[i] -= 2 * h
            down = float(loss())
            w[i] += h
            fd = (up - down) / (2 * h)
            assert fd == pytest.approx(float(grad.view(-1)[i]), rel=1e-4, abs=1e-9), (i, fd, float(grad.view(-1)[i]))


def test_a_model_map_that_differs_from_the_room_s_is_indexed_itself():
    import dataclasses

    from method.train.scan2material import fuse_room, network_pixels, synthetic_room_sequence

    room = fuse_room(synthetic_room_sequence(24, 32, 2, index=1))
    torch.manual_seed(0)
    net = Scan2Material(SMALL)
    same = network_pixels(net, room)
    moved = dataclasses.replace(room, points=room.points + 0.01)  # as if the room had fused differently
    with pytest.warns(UserWarning, match="writing back through the model's own map"):
        again = network_pixels(net, moved)
    for k in same:  # the model's own map is the room's real one: the same prediction
        torch.testing.assert_close(again[k], same[k])


@pytest.mark.parametrize("fusion, head", [("mean", "pvconv"), ("max", "mlp"), ("none", "mlp")])
def test_every_variant_trains_with_every_loss(fusion, head):
    from method.train.scan2material import synthetic_room_sequence

    seq = synthetic_room_sequence(24, 32, 2, index=0)  # border pixels and depth edges: normals masked somewhere
    for name in S2M_LOSSES:
        task = Scan2MaterialTask(Scan2MaterialTaskConfig(loss=name, frames=2, net=SMALL, fusion=fusion, head=head),
                                 [seq])
        torch.manual_seed(0)
        model = task.build_model()
        loss = task.loss(model, step_generator(0, 0), torch.device("cpu"))
        loss.backward()
        assert torch.isfinite(loss) and loss > 0, name
        assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None), name
        assert model.unet.down[0][0].weight.grad.abs().sum() > 0, name


def test_no_fusion_needs_the_per_pixel_decoder():
    with pytest.raises(ValueError, match="expected head 'mlp'"):
        Scan2MaterialTaskConfig(fusion="none", head="pvconv")
