"""∇PointFusion: analytic scenes, confidence/radius, feature rules vs a naive loop, bounded map, gradients."""

import math

import pytest
import torch

from method import Pointclouds, PointFusion, RGBDImages
from method.fusion.associate import associate
from method.fusion.pointfusion import FusionConfig, fuse_frame
from method.fusion.surfel import surfel_radius
from method.geometry.projection import pixel_rays
from method.geometry.se3 import se3_exp
from method.io import synthetic as S

F64 = torch.float64


def intrinsics(H, W, f=40.0, dtype=F64):
    K = torch.eye(4, dtype=dtype)
    K[0, 0] = K[1, 1] = f
    K[0, 2], K[1, 2] = (W - 1) / 2, (H - 1) / 2
    return K


def render_box_interior(poses, K, H, W, lo=(-1.0, -1.0, 0.0), hi=(1.0, 1.0, 2.0)):
    """Exact z-depth (L, H, W, 1) of the inside of an axis-aligned box seen from T_world_cam poses (L, 4, 4)."""
    return S.render(S.box_interior(lo, hi), poses, K[:3, :3], H, W)[0]


def frames_of(depth, poses, K, rgb=None, features=None, dtype=F64):
    L, H, W, _ = depth.shape
    rgb = torch.full((L, H, W, 3), 0.5, dtype=F64) if rgb is None else rgb
    feats = {k: v[None].to(dtype) for k, v in (features or {}).items()}
    return RGBDImages(rgb[None].to(dtype), depth[None].to(dtype), K[None, None].to(dtype), poses[None].to(dtype), feats)


def orbit_poses(n, radius=0.3, centre=(0.0, 0.0, 1.0), target=(0.9, 0.6, 0.4)):
    out = []
    for i in range(n):
        a = 2 * math.pi * i / n
        eye = (centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), centre[2] + 0.1 * math.sin(2 * a))
        out.append(S.look_at(eye, target))
    return torch.stack(out)


def box_error(points, lo=(-1.0, -1.0, 0.0), hi=(1.0, 1.0, 2.0)):
    """Distance of points inside the box to its surface = min over the six face planes."""
    lo, hi = torch.tensor(lo, dtype=points.dtype), torch.tensor(hi, dtype=points.dtype)
    return torch.cat([points - lo, hi - points], -1).abs().amin(-1)


class TestAnalyticScenes:
    H, W = 30, 40

    @pytest.mark.parametrize("precision", [torch.float32, F64])
    def test_box_room_surface_exact(self, precision):
        # a camera inside a box room looks at a corner (three faces, three creases) from 6 poses
        K = intrinsics(self.H, self.W)
        poses = orbit_poses(6)
        frames = frames_of(render_box_interior(poses, K, self.H, self.W), poses, K, dtype=precision)
        pcs, est = PointFusion(max_bend_deg=1.0)(frames)
        P = pcs.points_packed.double()
        assert pcs.num_points_per_pointcloud()[0] > 0.5 * self.H * self.W
        assert box_error(P).max() < 1e-5  # point-to-plane error of the nearest face
        assert torch.equal(est, frames.poses)
        # fused normals are unit and equal the inward face normal of their face
        n = pcs.normals_packed.double()
        assert (n.norm(dim=-1) - 1).abs().max() < 1e-6
        lo, hi = torch.tensor([-1.0, -1.0, 0.0], dtype=F64), torch.tensor([1.0, 1.0, 2.0], dtype=F64)
        face = torch.cat([P - lo, hi - P], -1).abs().argmin(-1)  # 0..2: +axis inward, 3..5: −axis inward
        inward = torch.eye(3, dtype=F64)[face % 3] * torch.where(face < 3, 1.0, -1.0)[:, None]
        assert (n - inward).norm(dim=-1).max() < math.radians(1.0)  # a crease bending < 1° can leak < ~1°
        assert pcs.confidence_packed.max() > 2.0  # surfels were seen and fused several times

    def test_without_crease_mask_corners_are_averaged(self):
        # documents why max_bend_deg exists: central differences at creases mix faces
        K = intrinsics(self.H, self.W)
        poses = orbit_poses(6)
        frames = frames_of(render_box_interior(poses, K, self.H, self.W), poses, K)
        pcs, _ = PointFusion()(frames)
        assert box_error(pcs.points_packed).max() > 1e-4


class TestConfidenceRadius:
    def test_single_frame_values(self):
        # fronto-parallel wall at z = 2 m, f = 40 px, 5 × 7 image: cx = 3, cy = 2
        H, W = 5, 7
        K = intrinsics(H, W)
        depth = torch.full((1, H, W, 1), 2.0, dtype=F64)
        pcs, _ = PointFusion()(frames_of(depth, torch.eye(4, dtype=F64)[None], K))
        # interior pixels (1..3) × (1..5), packed row-major;
        # pixel (row 1, col 1): γ² = (2² + 1²) / (½·‖(6, 4)‖)² = 5/13
        assert pcs.num_points_per_pointcloud().tolist() == [15]
        assert math.isclose(pcs.confidence_packed[0].item(), math.exp(-(5 / 13) / (2 * 0.36)), rel_tol=1e-12)
        assert math.isclose(pcs.confidence_packed[7].item(), 1.0)  # principal point (row 2, col 3)
        # radius d / (√2 f) for a fronto-parallel surface
        assert torch.allclose(pcs.radius_packed, torch.full((15,), 2.0 / (math.sqrt(2) * 40.0), dtype=F64))

    def test_radius_slant_and_cap(self):
        K = intrinsics(3, 3)[None, :3, :3]
        d = torch.full((1, 1, 3), 2.0, dtype=F64)
        a60, a80 = math.radians(60), math.radians(80)
        n = torch.tensor([[[[0.0, 0.0, -1.0], [math.sin(a60), 0, -math.cos(a60)], [math.sin(a80), 0, -math.cos(a80)]]]],
                         dtype=F64)
        r0 = 2.0 / (math.sqrt(2) * 40.0)
        # 60°: 1/|n_z| = 2 exactly; 80°: 5.8, capped at ×2
        assert torch.allclose(surfel_radius(d, n, K)[0, 0], torch.tensor([r0, 2 * r0, 2 * r0], dtype=F64))

    def test_refusing_weights_colours_and_depth(self):
        # the same view twice: every point fuses with itself; colours and depths average with equal weights α
        H, W = 6, 8
        K = intrinsics(H, W)
        depth = torch.stack([torch.full((H, W, 1), 2.0), torch.full((H, W, 1), 2.02)]).double()
        rgb = torch.stack([torch.full((H, W, 3), 0.2), torch.full((H, W, 3), 0.6)]).double()
        poses = torch.eye(4, dtype=F64).expand(2, 4, 4)
        slam = PointFusion()
        pcs1, _ = slam.step(None, frames_of(depth, poses, K, rgb)[:, :1])
        pcs2, _ = slam.step(pcs1, frames_of(depth, poses, K, rgb)[:, 1:])
        assert pcs2.num_points_per_pointcloud().tolist() == pcs1.num_points_per_pointcloud().tolist() == [24]
        assert torch.allclose(pcs2.confidence_packed, 2 * pcs1.confidence_packed)
        assert torch.allclose(pcs2.colors_packed, torch.full((24, 3), 0.4, dtype=F64))
        assert torch.allclose(pcs2.points_packed[:, 2], torch.full((24,), 2.01, dtype=F64))
        assert torch.allclose(pcs2.radius_packed, torch.full((24,), 2.01 / (math.sqrt(2) * 40), dtype=F64))


def _jittered_plane_frames(n, H=24, W=32, rng=None):
    """A wall z = 3 (world) much larger than the view, seen from poses jittered by ~1 pixel."""
    g = rng or torch.Generator().manual_seed(3)
    K = intrinsics(H, W)
    poses, depths = [], []
    for i in range(n):
        xi = torch.cat([0.01 * torch.randn(3, generator=g, dtype=F64), 0.004 * torch.randn(3, generator=g, dtype=F64)])
        T = se3_exp(xi) if i else torch.eye(4, dtype=F64)
        rays = pixel_rays(K[None, :3, :3], H, W)[0] @ T[:3, :3].T
        depths.append(((3.0 - T[2, 3]) / rays[..., 2])[..., None])
        poses.append(T)
    return torch.stack(depths), torch.stack(poses), K


class TestMapSize:
    def test_reobserving_keeps_map_bounded(self):
        depth, poses, K = _jittered_plane_frames(16)
        frames = frames_of(depth, poses, K)
        slam = PointFusion()
        pcs, sizes = None, []
        for i in range(16):
            pcs, _ = slam.step(pcs, frames[:, i:i + 1])
            sizes.append(int(pcs.num_points_per_pointcloud()[0]))
        # 22 × 30 interior pixels; the jitter reveals at most ~1 pixel of new wall around the border each time
        assert sizes[0] == 22 * 30 and sizes[-1] < 1.25 * sizes[0], sizes
        assert (pcs.points_packed[:, 2] - 3.0).abs().max() < 1e-12

    def test_unstable_points_removed(self):
        # frame 0 sees the whole wall, frames 1.. only its right half: the left half stays at confidence < 3
        H, W = 6, 10
        K = intrinsics(H, W)
        depth = torch.full((5, H, W, 1), 2.0, dtype=F64)
        depth[1:, :, :5] = 0.0
        frames = frames_of(depth, torch.eye(4, dtype=F64).expand(5, 4, 4), K)
        kept, _ = PointFusion(unstable_after=3, stable_confidence=3.0)(frames)
        full, _ = PointFusion()(frames)
        assert full.num_points_per_pointcloud().tolist() == [4 * 8]
        assert (kept.points_packed[:, 0] > 0).all()  # only the right half (x > 0) survives
        # the right half's interior (columns 6..8 in frames 1.., column 5 is a border there) fused 5 times
        assert kept.num_points_per_pointcloud().tolist() == [4 * 3]


class TestFeatureRules:
    def test_max_and_mean_against_naive_loop(self):
        depth, poses, K = _jittered_plane_frames(3, H=8, W=10)
        g = torch.Generator().manual_seed(5)
        emb = torch.rand(3, 8, 10, 4, generator=g, dtype=F64)
        mat = torch.rand(3, 8, 10, 1, generator=g, dtype=F64)
        rgb = torch.rand(3, 8, 10, 3, generator=g, dtype=F64)
        frames = frames_of(depth, poses, K, rgb=rgb, features={"emb": emb, "roughness": mat})
        cfg = FusionConfig()
        pcs = Pointclouds.empty(1, dtype=F64, features={"emb": 4, "roughness": 1})
        for i in range(3):
            live = frames[:, i:i + 1]
            V, N, ok = live.vertex_normal_maps()
            q = ok.reshape(-1).nonzero()[:, 0]
            if pcs.has_points:
                Tcw = torch.linalg.inv(poses[i])[None]
                match = associate(pcs.points_packed, pcs.normals_packed, pcs.packed_to_cloud_idx(), Tcw, live.K,
                                  V[:, 0], N[:, 0], q, dist_th=cfg.dist_th, angle_th_deg=cfg.angle_th_deg)
            else:
                match = torch.full_like(q, -1)
            # naive reference: a Python loop over pixels
            ref_emb = pcs.feature_packed("emb").clone().tolist()
            conf, rough = pcs.confidence_packed.tolist(), pcs.feature_packed("roughness").tolist()
            num = [[c * x for x in row] for c, row in zip(conf, rough)]
            num_rgb = [[c * x for x in row] for c, row in zip(conf, pcs.colors_packed.tolist())] if i else []
            den = pcs.confidence_packed.tolist()
            rows, cols = torch.meshgrid(torch.arange(8.0, dtype=F64), torch.arange(10.0, dtype=F64), indexing="ij")
            gamma_sq = ((rows - 3.5) ** 2 + (cols - 4.5) ** 2) / (0.5 * math.hypot(9, 7)) ** 2  # cy = 3.5, cx = 4.5
            alpha = torch.exp(-gamma_sq / (2 * 0.6**2)).reshape(-1)
            new_emb, new_mat = [], []
            for qi, mi in zip(q.tolist(), match.tolist()):
                e, r = emb[i].reshape(-1, 4)[qi].tolist(), mat[i].reshape(-1)[qi].item()
                if mi < 0:
                    new_emb.append(e)
                    new_mat.append(r)
                else:
                    ref_emb[mi] = [max(a, b) for a, b in zip(ref_emb[mi], e)]
                    num[mi][0] += alpha[qi].item() * r
                    num_rgb[mi] = [a + alpha[qi].item() * b for a, b in zip(num_rgb[mi], rgb[i].reshape(-1, 3)[qi])]
                    den[mi] += alpha[qi].item()
            pcs = fuse_frame(pcs, live, poses[i][None], cfg, {"emb": "max"})
            expect_emb = torch.tensor(ref_emb + new_emb, dtype=F64).reshape(-1, 4)
            expect_mat = torch.tensor([n[0] / d for n, d in zip(num, den)] + new_mat, dtype=F64)
            assert torch.equal(pcs.feature_packed("emb"), expect_emb)
            diff = (pcs.feature_packed("roughness")[:, 0] - expect_mat).abs()
            assert diff.max() < 1e-12, (i, diff.max(), diff.argmax(), len(diff))
            # colours: the same confidence-weighted mean, unequal weights α (pixels off the principal point)
            new_rgb = rgb[i].reshape(-1, 3)[q[match < 0]].tolist()
            expect_rgb = torch.tensor([[x / d for x in n] for n, d in zip(num_rgb, den)] + new_rgb, dtype=F64)
            assert (pcs.colors_packed - expect_rgb).abs().max() < 1e-12
            if i:
                assert (match >= 0).sum() > 0.8 * len(q)  # the jitter keeps most pixels associated

    def test_bad_rules_and_options(self):
        with pytest.raises(ValueError, match=r"feature_rules\['emb'\]"):
            PointFusion(feature_rules={"emb": "median"})
        with pytest.raises(ValueError, match=r"options: unknown \['dist'\]"):
            PointFusion(dist=0.1)
        with pytest.raises(ValueError, match="odom"):
            PointFusion(odom="orb")
        with pytest.raises(ValueError, match="dist_th: expected > 0"):
            PointFusion(dist_th=0.0)
        f = frames_of(torch.ones(1, 4, 4, 1, dtype=F64), torch.eye(4, dtype=F64)[None], intrinsics(4, 4))
        with pytest.raises(ValueError, match="live_frame.poses"):
            PointFusion().step(None, f.with_poses(None))


class TestGradients:
    def test_gradcheck_depth_pose_intrinsics_features(self):
        # two frames of a slightly bumpy wall, 5 × 6 pixels; the second pose is exp(ξ)·T₀
        H, W = 5, 6
        g = torch.Generator().manual_seed(7)
        K0 = intrinsics(H, W, f=8.0)
        depth = 2.0 + 0.01 * torch.rand(2, H, W, 1, generator=g, dtype=F64)
        emb = torch.rand(2, H, W, 2, generator=g, dtype=F64)
        rgb = torch.rand(2, H, W, 3, generator=g, dtype=F64)
        xi = torch.tensor([0.01, -0.02, 0.0, 0.003, 0.002, -0.001], dtype=F64)
        fxy = torch.tensor([8.0, 8.0, K0[0, 2].item(), K0[1, 2].item()], dtype=F64)  # fx, fy, cx, cy

        def run(depth, rgb, emb, xi, fxy):
            K = K0.clone()
            K[0, 0], K[1, 1], K[0, 2], K[1, 2] = fxy[0], fxy[1], fxy[2], fxy[3]
            poses = torch.stack([torch.eye(4, dtype=F64), se3_exp(xi)])
            frames = RGBDImages(rgb[None], depth[None], K[None, None].expand(1, 1, 4, 4), poses[None],
                                {"emb": emb[None], "mat": emb[None, ..., :1]})
            pcs, _ = PointFusion(feature_rules={"emb": "max"})(frames)
            return (pcs.points_packed, pcs.normals_packed, pcs.colors_packed, pcs.confidence_packed,
                    pcs.radius_packed, pcs.feature_packed("emb"), pcs.feature_packed("mat"))

        inputs = tuple(x.clone().requires_grad_() for x in (depth, rgb, emb, xi, fxy))
        out = run(*inputs)
        assert out[0].shape[0] < 2 * (H - 2) * (W - 2)  # some pixels really fused
        # every Jacobian entry for the geometric inputs; a random projection for all inputs together
        geo = lambda d, x, f: run(d, rgb, emb, x, f)  # noqa: E731
        assert torch.autograd.gradcheck(geo, (inputs[0], inputs[3], inputs[4]), atol=1e-6)
        assert torch.autograd.gradcheck(run, inputs, atol=1e-6, fast_mode=True)
        # the principal point reaches the map through the vertex map and the confidence α
        (out[0].sum() + out[3].sum()).backward(retain_graph=True)
        assert (inputs[4].grad[2:] != 0).all()
        for x in inputs:
            x.grad = None
        # the max rule passes gradients to the winning frame's embedding only
        out[5].sum().backward()
        g = inputs[2].grad.reshape(2, -1, 2)
        assert ((g == 0) | (g == 1)).all() and (g == 1).any(1).all()


class TestOdometry:
    """PointFusion with method.odometry (frame-to-model and frame-to-frame) on the analytic room."""

    @pytest.mark.parametrize("odom, target", [("icp", "model"), ("icp", "frame"), ("gradicp", "model")])
    def test_tracks_known_motion(self, odom, target):
        frames = S.room_frames(60, 80, 3, step_deg=1.0, dtype=F64)  # orbit 1° (2 cm) per frame
        slam = PointFusion(odom=odom, odom_target=target)
        pcs, poses = slam(frames)
        err = (poses[0, :, :3, 3] - frames.poses[0, :, :3, 3]).norm(dim=-1)
        assert err[0] == 0 and err.max() < 5e-3, err  # frame 0 anchors the trajectory at its given pose
        assert (poses[0, :, :3, :3] - frames.poses[0, :, :3, :3]).abs().max() < 5e-3
        assert not slam.last_odometry.failed.any()

    def test_gradicp_pose_depends_on_depth(self):
        frames = S.room_frames(60, 80, 2, step_deg=1.0, dtype=F64)
        depth = frames.depth.clone().requires_grad_()
        frames = RGBDImages(frames.rgb, depth, frames.intrinsics, frames.poses)
        _, poses = PointFusion(odom="gradicp")(frames)
        poses[0, 1, :3, 3].sum().backward()
        assert depth.grad[0, 1].abs().sum() > 0 and torch.isfinite(depth.grad).all()

    @pytest.mark.parametrize("odom", ["icp", "gradicp"])
    def test_failed_odometry_keeps_the_initial_pose(self, odom):
        # A single plane leaves 3 of 6 directions unconstrained: the solver reports failure, and the SLAM loop
        # must keep the previous pose instead of the solver's untrusted estimate.
        K = intrinsics(24, 32)  # (4, 4)
        T0 = S.look_at((0.0, 0.0, 2.0), (0.0, 0.01, 0.0))[None]
        T1 = se3_exp(torch.tensor([[0.05, 0.03, 0.02, 0.0, 0.0, 0.05]], dtype=F64)) @ T0
        depth = torch.cat([S.render(S.single_plane(), T, K[:3, :3], 24, 32)[0] for T in (T0, T1)])  # (L=2, H, W, 1)
        frames = frames_of(depth, torch.cat([T0, T1]), K)
        slam = PointFusion(odom=odom, odom_target="frame")
        pcs, _ = slam.step(None, frames[:, :1])
        _, T = slam.step(pcs, frames[:, 1:].with_poses(None), prev_frame=frames[:, :1])
        assert slam.last_odometry.failed.all(), slam.last_odometry.reason
        assert torch.equal(T, T0)

    def test_failed_odometry_keeps_the_given_initial_pose(self):
        K = intrinsics(24, 32)
        T0 = S.look_at((0.0, 0.0, 2.0), (0.0, 0.01, 0.0))[None]
        T1 = se3_exp(torch.tensor([[0.05, 0.03, 0.02, 0.0, 0.0, 0.05]], dtype=F64)) @ T0
        depth = torch.cat([S.render(S.single_plane(), T, K[:3, :3], 24, 32)[0] for T in (T0, T1)])
        frames = frames_of(depth, torch.cat([T0, T1]), K)
        slam = PointFusion(odom="icp", odom_target="frame")
        pcs, _ = slam.step(None, frames[:, :1])
        init = se3_exp(torch.tensor([[0.01, 0.0, 0.0, 0.0, 0.02, 0.0]], dtype=F64)) @ T0
        _, T = slam.step(pcs, frames[:, 1:].with_poses(None), prev_frame=frames[:, :1], T_world_cam_init=init)
        assert slam.last_odometry.failed.all() and torch.equal(T, init)
        with pytest.raises(ValueError, match="T_world_cam_init"):
            slam.step(pcs, frames[:, 1:], prev_frame=frames[:, :1], T_world_cam_init=init[0])

    def test_retry_start_is_used_only_where_the_first_start_fails(self):
        frames = S.room_frames(48, 64, 2, step_deg=1.0, dtype=F64)
        truth = frames.poses[:, 1]
        far = truth.clone()
        far[:, :3, 3] += torch.tensor([0.0, 0.0, 50.0], dtype=F64)  # 50 m off: no overlap from there
        slam = PointFusion(odom="icp", odom_target="frame")
        pcs, _ = slam.step(None, frames[:, :1])
        live, prev = frames[:, 1:].with_poses(None), frames[:, :1]
        _, T = slam.step(pcs, live, prev, T_world_cam_init=far, T_world_cam_retry=truth)
        assert not slam.last_odometry.failed.any() and (T[0, :3, 3] - truth[0, :3, 3]).norm() < 1e-3
        # both fail: keep the retry start
        _, T = slam.step(pcs, live, prev, T_world_cam_init=far, T_world_cam_retry=far)
        assert slam.last_odometry.failed.all() and "no overlap" in slam.last_odometry.reason[0]
        assert torch.equal(T, far)
        _, T = slam.step(pcs, live, prev, T_world_cam_retry=far)  # the first start (previous pose) works: no retry
        assert not slam.last_odometry.failed.any() and (T[0, :3, 3] - truth[0, :3, 3]).norm() < 1e-3

    def test_step_starts_at_the_given_pose_and_keeps_the_previous_frame_as_target(self):
        # 6° (12 cm) per frame: from the previous pose, frame-to-frame ICP does not converge to the truth;
        # started at the true pose it stays there, while the target is still placed at frame 0's pose
        frames = S.room_frames(60, 80, 2, step_deg=6.0, dtype=F64)
        errs = {}
        for name, init in (("previous", None), ("truth", frames.poses[:, 1])):
            slam = PointFusion(odom="icp", odom_target="frame")
            pcs, _ = slam.step(None, frames[:, :1])
            _, T = slam.step(pcs, frames[:, 1:].with_poses(None), prev_frame=frames[:, :1], T_world_cam_init=init)
            errs[name] = (T[0, :3, 3] - frames.poses[0, 1, :3, 3]).norm().item()
        assert errs["truth"] < 1e-3 < 0.02 < errs["previous"], errs

    def test_constant_velocity_prediction_is_the_last_motion_repeated(self):
        from method.fusion.pointfusion import predict_constant_velocity

        T0 = se3_exp(torch.tensor([[0.3, -0.2, 1.0, 0.1, 0.4, -0.3]], dtype=F64))
        delta = se3_exp(torch.tensor([[0.05, 0.01, -0.02, 0.03, -0.01, 0.02]], dtype=F64))  # in the camera frame
        T1, T2 = T0 @ delta, T0 @ delta @ delta
        torch.testing.assert_close(predict_constant_velocity(T0, T1), T2, rtol=0, atol=1e-12)
        torch.testing.assert_close(predict_constant_velocity(T1, T1), T1, rtol=0, atol=1e-12)  # at rest
        eye = torch.eye(4, dtype=F64)[None]
        assert torch.equal(predict_constant_velocity(eye, eye), eye)
        xi = torch.tensor([[0.3, -0.2, 1.0, 0.1, 0.4, -0.3], [0.35, -0.1, 0.9, 0.12, 0.41, -0.28]],
                          dtype=F64, requires_grad=True)
        assert torch.autograd.gradcheck(lambda x: predict_constant_velocity(se3_exp(x[:1]), se3_exp(x[1:])), (xi,))
        zero = torch.zeros(2, 6, dtype=F64, requires_grad=True)  # gradcheck at the identity
        assert torch.autograd.gradcheck(lambda x: predict_constant_velocity(se3_exp(x[:1]), se3_exp(x[1:])), (zero,))

    def test_constant_velocity_tracks_a_fast_orbit_the_previous_pose_loses(self):
        frames = S.room_frames(60, 80, 6, step_deg=3.0, dtype=F64)  # 3° (6 cm) per frame
        anchored = frames.with_poses(frames.poses[:, :1].expand_as(frames.poses).contiguous())
        err = {}
        for model in ("constant_velocity", "none"):
            _, poses = PointFusion(odom="icp", motion_model=model)(anchored)
            err[model] = (poses[0, :, :3, 3] - frames.poses[0, :, :3, 3]).norm(dim=-1).max().item()
        assert err["constant_velocity"] < 5e-3, err
        assert err["none"] > 10 * err["constant_velocity"], err  # the sequence needs the motion model
        with pytest.raises(ValueError, match="motion_model"):
            PointFusion(odom="icp", motion_model="linear")

    def test_gradicp_through_the_prediction(self):
        from method.fusion.pointfusion import predict_constant_velocity
        frames = S.room_frames(48, 64, 3, step_deg=1.0, dtype=F64)
        slam = PointFusion(odom="gradicp")
        pcs, _ = slam.step(None, frames[:, :1])
        pcs, _ = slam.step(pcs, frames[:, 1:2].with_poses(None),
                           prev_frame=frames[:, :1].with_poses(frames.poses[:, :1]))
        xi = torch.zeros(1, 6, dtype=F64, requires_grad=True)  # moves frame 1's pose, which only the prediction uses
        T1 = se3_exp(xi) @ frames.poses[:, 1]
        far = frames.poses[:, 2].clone()
        far[:, :3, 3] += 50.0  # no overlap from there: only the retry from the prediction can track frame 2
        _, T2 = slam.step(pcs, frames[:, 2:3].with_poses(None), prev_frame=frames[:, 1:2].with_poses(T1[:, None]),
                          T_world_cam_init=far, T_world_cam_retry=predict_constant_velocity(frames.poses[:, 0], T1))
        assert not slam.last_odometry.failed.any()
        assert (T2[0, :3, 3] - frames.poses[0, 2, :3, 3]).norm() < 5e-3
        (grad,) = torch.autograd.grad(T2[0, :3, 3].sum(), xi)
        assert torch.isfinite(grad).all() and grad.abs().sum() > 0  # ∇LM is differentiable in its start

    def test_needs_previous_frame(self):
        frames = S.room_frames(12, 16, 2, dtype=F64)
        slam = PointFusion(odom="icp")
        pcs, _ = slam.step(None, frames[:, :1])
        with pytest.raises(ValueError, match="prev_frame"):
            slam.step(pcs, frames[:, 1:])


def test_batch_equals_separate_runs():
    # two different sequences fused as a batch of B = 2 give exactly the clouds of two B = 1 runs
    K = intrinsics(20, 24)
    pa, pb = orbit_poses(3), orbit_poses(3, radius=0.2, target=(-0.8, 0.7, 1.5))
    fa = frames_of(render_box_interior(pa, K, 20, 24), pa, K, features={"emb": torch.rand(3, 20, 24, 2, dtype=F64)})
    fb = frames_of(render_box_interior(pb, K, 20, 24), pb, K, features={"emb": torch.rand(3, 20, 24, 2, dtype=F64)})
    both = RGBDImages(torch.cat([fa.rgb, fb.rgb]), torch.cat([fa.depth, fb.depth]),
                      torch.cat([fa.intrinsics, fb.intrinsics]), torch.cat([fa.poses, fb.poses]),
                      {"emb": torch.cat([fa.features["emb"], fb.features["emb"]])})
    slam = PointFusion(feature_rules={"emb": "max"}, unstable_after=2, stable_confidence=1.5)
    pc2, _ = slam(both)
    for b, single in enumerate([fa, fb]):
        pc1, _ = slam(single)
        assert pc2.num_points_per_pointcloud()[b] == pc1.num_points_per_pointcloud()[0]
        mine = pc2.packed_to_cloud_idx() == b
        for name in ("points", "normals", "colors", "confidence", "radius", "first_seen"):
            assert torch.equal(pc2.attribute_packed(name)[mine], pc1.attribute_packed(name)), name
        assert torch.equal(pc2.feature_packed("emb")[mine], pc1.feature_packed("emb"))
        assert torch.equal(pc2.points_list[b], pc1.points_packed)
