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


def box_error(points):
    """Distance (N,) of points (N, 3) to the surface of ``S.box_interior()`` (exact: the nearest face)."""
    return S.surface_distance(S.box_interior(), points)


class TestAnalyticScenes:
    H, W = 30, 40

    @pytest.mark.parametrize("precision", [torch.float32, F64])
    def test_box_room_surface_exact(self, precision):
        # a camera inside a box room looks at a corner (three faces, three creases) from 6 poses
        K = intrinsics(self.H, self.W)
        poses = orbit_poses(6)
        frames = frames_of(render_box_interior(poses, K, self.H, self.W), poses, K, dtype=precision)
        pcs, est = PointFusion(preset="plain", max_bend_deg=1.0)(frames)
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
        pcs, _ = PointFusion(preset="plain")(frames)
        assert box_error(pcs.points_packed).max() > 1e-4


class TestConfidenceRadius:
    def test_single_frame_values(self):
        # fronto-parallel wall at z = 2 m, f = 40 px, 5 × 7 image: cx = 3, cy = 2
        H, W = 5, 7
        K = intrinsics(H, W)
        depth = torch.full((1, H, W, 1), 2.0, dtype=F64)
        pcs, _ = PointFusion(preset="plain")(frames_of(depth, torch.eye(4, dtype=F64)[None], K))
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
        slam = PointFusion(preset="plain")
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
        slam = PointFusion(preset="plain")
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
        kept, _ = PointFusion(preset="plain", unstable_after=3, stable_confidence=3.0)(frames)
        full, _ = PointFusion(preset="plain")(frames)
        assert full.num_points_per_pointcloud().tolist() == [4 * 8]
        assert (kept.points_packed[:, 0] > 0).all()  # only the right half (x > 0) survives
        # the right half's interior (columns 6..8 in frames 1.., column 5 is a border there) fused 5 times
        assert kept.num_points_per_pointcloud().tolist() == [4 * 3]


    @pytest.mark.parametrize("assoc", ["hard", "soft"])
    def test_merge_radius_along_the_surface(self, assoc):
        # a wall at z = 2 m, f = 40 px: pixels 5 cm apart on it; the second view is shifted 1 cm sideways, so
        # each live vertex lies exactly 1 cm (along the surface) from the nearest map point (the next one is
        # 4 cm away): a merge radius of 0.9 cm makes every interior pixel a new point, 1.1 cm fuses them all
        H, W = 6, 8
        K = intrinsics(H, W)
        T1 = torch.eye(4, dtype=F64)
        T1[0, 3] = 0.01
        frames = frames_of(torch.full((2, H, W, 1), 2.0, dtype=F64), torch.stack([torch.eye(4, dtype=F64), T1]), K)
        n = (H - 2) * (W - 2)
        sizes = {}
        for rho in (0.009, 0.011):
            pcs, _ = PointFusion(preset="plain", association=assoc, merge_radius_px=0.0, merge_radius_m=rho)(frames)
            sizes[rho] = pcs.num_points_per_pointcloud().item()
        assert sizes == {0.009: 2 * n, 0.011: n}, sizes
        # in pixel footprints: 1 cm = 0.2 px at 5 cm per pixel
        px = {r: PointFusion(preset="plain", association=assoc, merge_radius_px=r)(frames)[0]
              .num_points_per_pointcloud().item() for r in (0.18, 0.22)}
        assert px == {0.18: 2 * n, 0.22: n}, px
        # footprints at a reference depth instead of the pixel's (2 m here): 0.11 px is 0.55 cm at 2 m but
        # 1.1 cm at 4 m, so only the reference depth fuses them
        ref = {z: PointFusion(preset="plain", association=assoc, merge_radius_px=0.11,
                              merge_reference_depth_m=z)(frames)[0].num_points_per_pointcloud().item()
               for z in (None, 4.0)}
        assert ref == {None: 2 * n, 4.0: n}, ref
        with pytest.raises(ValueError, match="merge_reference_depth_m: expected None or > 0"):
            FusionConfig(merge_reference_depth_m=0.0)


class TestFeatureRules:
    def test_max_and_mean_against_naive_loop(self):
        depth, poses, K = _jittered_plane_frames(3, H=8, W=10)
        g = torch.Generator().manual_seed(5)
        emb = torch.rand(3, 8, 10, 4, generator=g, dtype=F64)
        mat = torch.rand(3, 8, 10, 1, generator=g, dtype=F64)
        rgb = torch.rand(3, 8, 10, 3, generator=g, dtype=F64)
        frames = frames_of(depth, poses, K, rgb=rgb, features={"emb": emb, "roughness": mat})
        cfg = FusionConfig.preset("plain")
        pcs = Pointclouds.empty(1, dtype=F64, features={"emb": 4, "roughness": 1})
        for i in range(3):
            live = frames[:, i:i + 1]
            V, N, ok = live.vertex_normal_planes()
            q = ok.reshape(-1).nonzero()[:, 0]
            if pcs.has_points:
                Tcw = torch.linalg.inv(poses[i])[None]
                R, t = poses[i][:3, :3], poses[i][:3, 3:]
                v, n = (x[0, 0].reshape(3, -1)[:, q] for x in (V, N))  # (3, Q) camera frame
                match = associate(pcs.points_packed.T, pcs.normals_packed.T, pcs.packed_to_cloud_idx(), Tcw, live.K,
                                  V[:, 0], R @ v + t, R @ n, q, dist_th=cfg.dist_th, angle_th_deg=cfg.angle_th_deg)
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
            pcs, _ = PointFusion(preset="plain", feature_rules={"emb": "max"})(frames)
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
    def test_degenerate_odometry_keeps_the_bounded_estimate(self, odom):
        # A single plane leaves 3 of 6 directions unconstrained: the solver reports failure; the SLAM loop keeps
        # its bounded estimate, whose constrained directions (height, tilt) are solved and the others stay near
        # the previous pose
        K = intrinsics(24, 32)  # (4, 4)
        T0 = S.look_at((0.0, 0.0, 2.0), (0.0, 0.01, 0.0))[None]
        T1 = se3_exp(torch.tensor([[0.05, 0.03, 0.02, 0.0, 0.0, 0.05]], dtype=F64)) @ T0
        depth = torch.cat([S.render(S.single_plane(), T, K[:3, :3], 24, 32)[0] for T in (T0, T1)])  # (L=2, H, W, 1)
        frames = frames_of(depth, torch.cat([T0, T1]), K)
        slam = PointFusion(odom=odom, odom_target="frame")
        pcs, _ = slam.step(None, frames[:, :1])
        _, T = slam.step(pcs, frames[:, 1:].with_poses(None), prev_frame=frames[:, :1])
        assert slam.last_odometry.failed.all() and "degenerate" in slam.last_odometry.reason[0]
        assert torch.equal(T, slam.last_odometry.T_world_cam)
        assert abs(float(T[0, 2, 3] - T1[0, 2, 3])) < 1e-4  # the height is constrained by the plane
        assert float((T[0, :3, 3] - T0[0, :3, 3]).norm()) < 0.1  # the rest stays bounded near the start

    def test_failed_odometry_keeps_the_given_initial_pose(self):
        K = intrinsics(24, 32)
        T0 = S.look_at((0.0, 0.0, 2.0), (0.0, 0.01, 0.0))[None]
        T1 = se3_exp(torch.tensor([[0.05, 0.03, 0.02, 0.0, 0.0, 0.05]], dtype=F64)) @ T0
        depth = torch.cat([S.render(S.single_plane(), T, K[:3, :3], 24, 32)[0] for T in (T0, T1)])
        frames = frames_of(depth, torch.cat([T0, T1]), K)
        slam = PointFusion(odom="icp", odom_target="frame")
        pcs, _ = slam.step(None, frames[:, :1])
        init = se3_exp(torch.tensor([[0.01, 0.0, 50.0, 0.0, 0.02, 0.0]], dtype=F64)) @ T0  # 50 m off: no overlap
        _, T = slam.step(pcs, frames[:, 1:].with_poses(None), prev_frame=frames[:, :1], T_world_cam_init=init)
        assert slam.last_odometry.no_overlap.all() and torch.equal(T, init)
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
        # 6° (12 cm) per frame: from the previous pose, single-level frame-to-frame ICP without the wide-gate retry
        # does not converge to the truth (the coarse-to-fine default does); started at the true pose it stays
        # there, while the target is still placed at frame 0's pose
        frames = S.room_frames(60, 80, 2, step_deg=6.0, dtype=F64)
        errs = {}
        for name, init, levels in (("previous", None, 1), ("truth", frames.poses[:, 1], 1), ("pyramid", None, 3)):
            slam = PointFusion(odom="icp", odom_target="frame", odom_options={"levels": levels,
                                                                              "wide_gate_scale": None})
            pcs, _ = slam.step(None, frames[:, :1])
            _, T = slam.step(pcs, frames[:, 1:].with_poses(None), prev_frame=frames[:, :1], T_world_cam_init=init)
            errs[name] = (T[0, :3, 3] - frames.poses[0, 1, :3, 3]).norm().item()
        assert max(errs["truth"], errs["pyramid"]) < 1e-3 < 0.02 < errs["previous"], errs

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
        # inputs off orthonormal by ε = 1e-4 (float32 rounding after many frames): the prediction is off by O(ε²),
        # not the ~3ε of the bare product, so a chain of predictions does not grow it
        bend = torch.eye(4, dtype=F64)
        bend[0, 1] = 1e-4
        P = predict_constant_velocity(T0 @ bend, T1 @ bend)
        R = P[0, :3, :3]
        assert (R.T @ R - torch.eye(3, dtype=F64)).abs().max() < 1e-7
        torch.testing.assert_close(P, T2, rtol=0, atol=1e-3)  # still the repeated motion

    def test_constant_velocity_tracks_a_fast_orbit_the_previous_pose_loses(self):
        # single-level ICP without the wide-gate retry (odom_options levels=1, wide_gate_scale=None), whose basin
        # the 3° (6 cm) steps leave; the coarse-to-fine default tracks this orbit from the previous pose as well
        # (test_odometry_icp.py)
        frames = S.room_frames(60, 80, 6, step_deg=3.0, dtype=F64)
        anchored = frames.with_poses(frames.poses[:, :1].expand_as(frames.poses).contiguous())
        err = {}
        for model in ("constant_velocity", "none"):
            _, poses = PointFusion(odom="icp", motion_model=model, preset="plain",
                                   odom_options={"levels": 1, "wide_gate_scale": None})(anchored)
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


class TestSoftAssociation:
    """association="soft" (thesis §3.3.2–3.3.3): ray-distance weights, logistic gates, fused with those weights."""

    @staticmethod
    def _two_walls(offset, H=5, W=6, f=8.0):
        """A wall at 2 m seen twice; the second view's depth is ``offset`` farther (the distance to the first)."""
        K = intrinsics(H, W, f=f)
        g = torch.Generator().manual_seed(11)
        depth = torch.stack([torch.full((H, W, 1), 2.0, dtype=F64), torch.full((H, W, 1), 2.0 + offset, dtype=F64)])
        depth = depth + 1e-3 * torch.rand(depth.shape, generator=g, dtype=F64)  # a slightly bumpy wall
        rgb = torch.rand(2, H, W, 3, generator=g, dtype=F64)
        return K, depth, rgb

    def test_against_naive_loop(self):
        # second view 1 cm farther and shifted by a fraction of a pixel: every pixel has several candidates
        K, depth, rgb = self._two_walls(0.01, H=6, W=8)
        T1 = se3_exp(torch.tensor([[0.004, -0.003, 0.0, 0.0, 0.0, 0.001]], dtype=F64))
        poses = torch.cat([torch.eye(4, dtype=F64)[None], T1])
        frames = frames_of(depth, poses, K, rgb=rgb)
        cfg = FusionConfig.preset("plain", association="soft")
        pcs0 = fuse_frame(Pointclouds.empty(1, dtype=F64), frames[:, :1], poses[:1], cfg)
        pcs1 = fuse_frame(pcs0, frames[:, 1:], poses[1:], cfg)
        from method.fusion.associate import candidates

        live = frames[:, 1:]
        V, N, ok = live.vertex_normal_maps()
        q = ok.reshape(-1).nonzero()[:, 0]
        cand = candidates(pcs0.points_packed.T, pcs0.packed_to_cloud_idx(), torch.linalg.inv(T1), live.K,
                          live.vertex_normal_planes()[0][:, 0], q)
        # naive reference: loops over live pixels and candidates with the formulas of method.fusion.soft
        P0, N0, C0, c0 = (x.tolist() for x in (pcs0.points_packed, pcs0.normals_packed, pcs0.colors_packed,
                                                pcs0.confidence_packed))
        num = [[c * x for x in p] for c, p in zip(c0, P0)]
        num_c = [[c * x for x in p] for c, p in zip(c0, C0)]
        den = list(c0)
        R, centre = T1[0, :3, :3], T1[0, :3, 3]
        Hh, Ww = 6, 8
        r_max = 0.5 * math.hypot(Ww - 1, Hh - 1)
        new = 0
        cos_th = math.cos(math.radians(cfg.angle_th_deg))
        for qi, cands in zip(q.tolist(), cand.tolist()):
            row, col = divmod(qi, Ww)
            x = R @ V[0, 0, row, col] + centre
            n = R @ N[0, 0, row, col]
            u = (x - centre) / (x - centre).norm()
            alpha = math.exp(-((col - 3.5) ** 2 + (row - 2.5) ** 2) / r_max**2 / (2 * 0.36))
            sigma = 0.5 * float(V[0, 0, row, col, 2]) / 8.0
            ws = []
            for j in cands:
                if j < 0:
                    continue
                p, nj = torch.tensor(P0[j], dtype=F64), torch.tensor(N0[j], dtype=F64)
                d2, cs = float(((p - x) ** 2).sum()), float(nj @ n)
                r2 = float((torch.linalg.cross(p - centre, u) ** 2).sum())
                gd = 1 / (1 + math.exp(-(cfg.dist_th**2 - d2) / (0.1 * cfg.dist_th**2)))
                gn = 1 / (1 + math.exp(-(cs - cos_th) / (0.1 * (1 - cos_th))))
                ws.append((j, alpha * math.exp(-r2 / (2 * sigma**2)) * gd * gn, d2 < cfg.dist_th**2 and cs > cos_th))
            if not any(passed for *_, passed in ws):
                new += 1
                continue
            for j, w, _ in ws:
                num[j] = [a + w * b for a, b in zip(num[j], x.tolist())]
                num_c[j] = [a + w * b for a, b in zip(num_c[j], rgb[1, row, col].tolist())]
                den[j] += w
        P0n = len(P0)
        assert pcs1.num_points_per_pointcloud().item() == P0n + new and new < 0.2 * len(q)
        expect = torch.tensor([[a / d for a in n] for n, d in zip(num, den)], dtype=F64)
        assert (pcs1.points_packed[:P0n] - expect).abs().max() < 1e-12
        expect_c = torch.tensor([[a / d for a in n] for n, d in zip(num_c, den)], dtype=F64)
        assert (pcs1.colors_packed[:P0n] - expect_c).abs().max() < 1e-12
        assert torch.allclose(pcs1.confidence_packed[:P0n], torch.tensor(den, dtype=F64), rtol=0, atol=1e-12)

    def test_gradcheck_near_the_distance_gate(self):
        # the second view lies 4.7 cm behind the first: d ≈ 0.047 m, just inside dist_th = 0.05 m, where the
        # logistic gate sigmoid((τ² − d²)/(0.1 τ²)) ≈ 0.76 has its steep flank; finite differences (gradcheck)
        # against autograd for depth, colour and the pose of the second view, through every weight a_ij
        H, W = 5, 6
        K, depth, rgb = self._two_walls(0.047, H, W)
        xi = torch.tensor([0.003, -0.002, 0.0, 0.001, 0.002, -0.001], dtype=F64)

        def run(depth, rgb, xi):
            poses = torch.stack([torch.eye(4, dtype=F64), se3_exp(xi)])
            frames = RGBDImages(rgb[None], depth[None], K[None, None], poses[None])
            pcs, _ = PointFusion(preset="plain", association="soft")(frames)
            return pcs.points_packed, pcs.colors_packed, pcs.confidence_packed, pcs.normals_packed

        inputs = tuple(x.clone().requires_grad_() for x in (depth, rgb, xi))
        out = run(*inputs)
        assert out[0].shape[0] == (H - 2) * (W - 2)  # every pixel of the second view fused (none beyond the gate)
        c = out[2].detach()
        assert ((c > 0.3 * c.max()) & (c < 0.95 * (c.max()))).any()  # confidences show weights well below 1
        assert torch.autograd.gradcheck(run, inputs, atol=1e-6)

    def test_colour_reaches_depth_only_through_the_weights(self):
        # fused colour = Σ w col / Σ w: with hard association the weights α do not depend on depth, so
        # ∂colour/∂depth = 0; with soft association the weights a_ij do, and the gradient is non-zero
        K, depth, rgb = self._two_walls(0.03, H=6, W=8)
        grads = {}
        for assoc in ("hard", "soft"):
            d, c = depth.clone().requires_grad_(), rgb.clone().requires_grad_()
            frames = RGBDImages(c[None], d[None], K[None, None], torch.eye(4, dtype=F64).expand(1, 2, 4, 4))
            pcs, _ = PointFusion(association=assoc)(frames)
            g, _ = torch.autograd.grad(pcs.colors_packed.sum(), (d, c), allow_unused=True)
            grads[assoc] = torch.zeros_like(depth) if g is None else g
        assert torch.equal(grads["hard"], torch.zeros_like(grads["hard"]))
        assert torch.isfinite(grads["soft"]).all() and grads["soft"].abs().sum() > 0

    def test_same_new_points_as_hard_and_bad_options(self):
        depth, poses, K = _jittered_plane_frames(2)
        frames = frames_of(depth, poses, K)
        sizes = {a: PointFusion(association=a)(frames)[0].num_points_per_pointcloud().item() for a in ("hard", "soft")}
        assert sizes["hard"] == sizes["soft"], sizes  # both gates are ½ at the hard thresholds
        with pytest.raises(ValueError, match="association: expected one of"):
            PointFusion(association="fuzzy")
        with pytest.raises(ValueError, match="soft_sigma_px: expected > 0"):
            PointFusion(association="soft", soft_sigma_px=0.0)


def test_one_sided_normals_bring_the_border_into_the_map():
    # a fronto-parallel plane: central differences leave the 1-pixel border out of the map, one-sided
    # differences keep every pixel, with the same exact normal
    H, W = 12, 16
    K = intrinsics(H, W)
    depth = torch.full((1, H, W, 1), 1.5, dtype=F64)
    frames = frames_of(depth, torch.eye(4, dtype=F64)[None], K)
    plain = PointFusion(preset="plain")(frames)[0]
    full = PointFusion(preset="plain", one_sided_normals=True)(frames)[0]
    assert plain.num_points_per_pointcloud().item() == (H - 2) * (W - 2)
    assert full.num_points_per_pointcloud().item() == H * W
    torch.testing.assert_close(full.normals_packed, torch.tensor([0.0, 0.0, -1.0], dtype=F64).expand(H * W, 3))


def test_touched_rows_equal_torch_unique():
    from method.fusion.pointfusion import _touched_rows

    g = torch.Generator().manual_seed(5)
    for P, M in ((1, 1), (7, 30), (1000, 300)):
        m = torch.randint(0, P, (M,), generator=g)
        U, inv, hit, pos = _touched_rows(m, P)
        U_ref, inv_ref = torch.unique(m, sorted=True, return_inverse=True)
        assert torch.equal(U, U_ref) and torch.equal(inv, inv_ref)
        assert torch.equal(hit.nonzero()[:, 0], U_ref) and torch.equal(pos[U], torch.arange(len(U_ref)))


@pytest.mark.parametrize("config", [FusionConfig(), FusionConfig(unstable_after=1, search_px=2),
                                    FusionConfig(association="soft"),
                                    FusionConfig(merge_radius_px=0.0, merge_radius_m=0.05, merge_radius_max_px=None,
                                                 new_point_voxel_m=0.05)])
def test_fusion_reads_any_layout_of_the_map(config):
    """A map's packed tensors are (C, P) planes seen as (P, C) after fusion; a map given as ordinary contiguous
    (P, C) rows (the constructor's) fuses to the same values, and the output's views read like rows."""
    K = intrinsics(12, 16)
    poses = orbit_poses(3)
    depth = render_box_interior(poses, K, 12, 16)
    g = torch.Generator().manual_seed(3)
    frames = frames_of(depth, poses, K, rgb=torch.rand(3, 12, 16, 3, generator=g, dtype=F64),
                       features={"emb": torch.rand(3, 12, 16, 2, generator=g, dtype=F64)})
    rules = {"emb": "max"}
    pcs = Pointclouds.empty(1, dtype=F64, features={"emb": 2})
    for i in range(2):
        pcs = fuse_frame(pcs, frames[:, i:i + 1], poses[i][None], config, rules)
    assert pcs.points_packed.T.is_contiguous() and pcs.feature_packed("emb").T.is_contiguous()
    rows = Pointclouds([pcs.points_packed.contiguous()], [pcs.normals_packed.contiguous()],
                       [pcs.colors_packed.contiguous()], [pcs.confidence_packed], [pcs.radius_packed],
                       [pcs.first_seen_packed], features={"emb": [pcs.feature_packed("emb").contiguous()]})
    rows.timestep = pcs.timestep
    assert rows.points_packed.is_contiguous() and not rows.points_packed.T.is_contiguous()
    a = fuse_frame(pcs, frames[:, 2:], poses[2][None], config, rules)
    b = fuse_frame(rows, frames[:, 2:], poses[2][None], config, rules)
    for name in ("points", "normals", "colors", "confidence", "radius", "first_seen"):
        assert torch.equal(a.attribute_packed(name), b.attribute_packed(name)), name
    assert torch.equal(a.feature_packed("emb"), b.feature_packed("emb"))
    assert torch.equal(a.points_padded[0], a.points_packed.contiguous())  # the views read as rows


def test_vertex_normal_planes_against_the_renderer():
    # independent references: vertices from K by hand, normals from the ray caster, exact wherever a pixel and
    # its 4-neighbours lie on one face (elsewhere a difference may straddle a crease: the crease mask catches
    # the central ones, a one-sided one at the border it cannot); the channel-last maps are the same values
    H, W = 10, 14
    K = intrinsics(H, W)
    poses = orbit_poses(2)
    depth, normals, hit = S.render(S.box_interior(), poses, K[:3, :3], H, W)
    frames = frames_of(depth, poses, K)
    rows, cols = torch.meshgrid(torch.arange(H, dtype=F64), torch.arange(W, dtype=F64), indexing="ij")
    z = depth[..., 0]
    xyz = torch.stack([(cols - K[0, 2]) / K[0, 0] * z, (rows - K[1, 2]) / K[1, 1] * z, z], 1)  # (L, 3, H, W)
    n_ref = normals.permute(0, 3, 1, 2)  # (L, 3, H, W)
    pad = torch.nn.functional.pad(n_ref, (1, 1, 1, 1), mode="replicate")  # a missing neighbour changes nothing
    one_face = torch.ones(2, H, W, dtype=torch.bool)
    for dv, du in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        one_face &= (pad[:, :, 1 + dv:1 + dv + H, 1 + du:1 + du + W] - n_ref).abs().amax(1) < 1e-9
    for one_sided in (False, True):
        Vp, Np, ok = frames.vertex_normal_planes(one_sided=one_sided, max_bend_deg=1.0)
        assert Vp.shape == (1, 2, 3, H, W) and (ok[0] & one_face).sum() > 0.5 * H * W
        torch.testing.assert_close(Vp[0], xyz, rtol=0, atol=1e-12)
        assert (Np[0] - n_ref).abs().amax(1)[ok[0] & one_face].max() < 1e-9
        assert (Np[0].abs().sum(1)[~ok[0]] == 0).all()
        V, N, ok_maps = frames.vertex_normal_maps(one_sided=one_sided, max_bend_deg=1.0)
        assert torch.equal(ok_maps, ok) and torch.equal(V, Vp.permute(0, 1, 3, 4, 2))
        assert torch.equal(N, Np.permute(0, 1, 3, 4, 2))


@pytest.mark.parametrize("batch_max", [0, 1 << 30])  # the cell loop and the batched ring
@pytest.mark.parametrize("S_px,P,RHO", [(1, 150, 0.1), (2, 150, 0.1), (2, 40, 0.15)])
# P map points over the 12×16 pixels, merge radius RHO (m): 1.1 and 1.7 pixel footprints (ring 1, rings 1 and 2)
def test_merge_rule_ring_by_ring_against_naive_loop(S_px, P, RHO, batch_max, monkeypatch):
    # rule 3' of method.fusion.associate: own cell, then ring 1, then ring 2, each only for pixels no inner ring
    # matched; within a ring the candidate nearest along the surface (ties: the earlier cell, row by row)
    import sys

    from method.fusion.associate import candidates

    monkeypatch.setattr(sys.modules["method.fusion.associate"], "RING_BATCH_MAX", batch_max)
    g = torch.Generator().manual_seed(3)
    H, W = 12, 16
    K = S.intrinsics(H, W, dtype=F64)  # a pixel footprint is 8.8 cm at z = 1 m
    z = 1.0 + 0.05 * torch.rand(H, W, generator=g, dtype=F64)
    V = pixel_rays(K[None], H, W)[0] * z[..., None]  # (H, W, 3) camera frame = world (identity pose)
    pts = torch.cat([V.reshape(-1, 3)[torch.randperm(H * W, generator=g)[:P]]
                     + 0.004 * torch.randn(P, 3, generator=g, dtype=F64)])  # (P, 3) near the live surface
    nrm = torch.tensor([0.0, 0.0, -1.0], dtype=F64) + 0.3 * torch.randn(P, 3, generator=g, dtype=F64)
    nrm = nrm / nrm.norm(dim=-1, keepdim=True)
    q = torch.arange(H * W)
    v = V.reshape(-1, 3).T.contiguous()  # (3, Q)
    n = torch.tensor([0.0, 0.0, -1.0], dtype=F64)[:, None].expand(3, H * W).contiguous()
    T = torch.eye(4, dtype=F64)[None]
    rho = torch.full((H * W,), RHO, dtype=F64)
    cidx = torch.zeros(P, dtype=torch.long)
    Vimg = V.permute(2, 0, 1)[None].contiguous()  # (1, 3, H, W)
    got = associate(pts.T.contiguous(), nrm.T.contiguous(), cidx, T, K[None], Vimg, v, n, q, dist_th=0.05,
                    angle_th_deg=30.0, search_px=S_px, merge_radius=rho)
    cand = candidates(pts.T.contiguous(), cidx, T, K[None], Vimg, q, search_px=S_px)  # (Q, C): own, row by row
    offs = [(0, 0)] + [(dv, du) for dv in range(-S_px, S_px + 1) for du in range(-S_px, S_px + 1) if dv or du]
    cos_th = math.cos(math.radians(30.0))
    for i in range(H * W):
        want = -1
        for k in range(S_px + 1):
            best = (float("inf"), -1)
            for c, (dv, du) in enumerate(offs):
                m = int(cand[i, c])
                if max(abs(dv), abs(du)) != k or m < 0:
                    continue
                e = pts[m] - v[:, i]
                dn = float(e @ n[:, i])
                t_sq = float(e @ e) - dn * dn
                if dn * dn < 0.05**2 and float(nrm[m] @ n[:, i]) > cos_th and t_sq <= RHO**2 and t_sq < best[0]:
                    best = (t_sq, m)
            if best[1] >= 0:
                want = best[1]
                break
        assert int(got[i]) == want, (i, int(got[i]), want)
    assert (got >= 0).sum() > (0.3 if P > 100 else 0.1) * H * W and (got < 0).any()  # both outcomes occur
    assert (got[got >= 0] != cand[got >= 0, 0]).sum() > 10  # and winners outside the own cell


def test_near_view_keeps_the_points_the_start_pose_sees():
    # camera at the origin looking along +z (identity pose), 10 × 10 image, f = 10, principal point (4.5, 4.5): a
    # point projects inside the image widened by VIEW_MARGIN = 0.25 · 10 = 2.5 px per side iff |x/z| ≤ 0.7
    from method.fusion.pointfusion import VIEW_MARGIN, _near_view
    from method.odometry.base import OdometryTarget

    assert VIEW_MARGIN == 0.25
    K = torch.tensor([[[10.0, 0, 4.5], [0, 10.0, 4.5], [0, 0, 1]]], dtype=F64).expand(2, 3, 3)
    pts = torch.tensor([[[0.0, 0, 1], [0.69, 0, 1], [0.71, 0, 1], [0, 0, -1], [0.1, 0.1, 2]]], dtype=F64)
    pts = pts.expand(2, 5, 3).clone()
    pts[1, 4] = torch.tensor([5.0, 0, 1], dtype=F64)  # the second cloud's last point out of view
    valid = torch.tensor([[True] * 5, [True, True, True, True, True]])
    tgt = OdometryTarget(pts, torch.zeros_like(pts), valid, pts[..., 0].clone())
    T = torch.eye(4, dtype=F64).expand(2, 4, 4)
    out = _near_view(tgt, T, K, 10, 10)
    assert out.points_world.shape == (2, 3, 3)
    assert out.valid.tolist() == [[True, True, True], [True, True, False]]
    torch.testing.assert_close(out.points_world[0], pts[0, [0, 1, 4]])
    torch.testing.assert_close(out.points_world[1, :2], pts[1, :2])
    torch.testing.assert_close(out.intensity[0], pts[0, [0, 1, 4], 0])
    # a second start pose 1 m to the right sees the point at x = 0.71 as well (x/z from there: −0.29)
    T2 = torch.eye(4, dtype=F64).repeat(2, 1, 1)
    T2[:, 0, 3] = 1.0
    both = _near_view(tgt, torch.stack([T, T2]), K, 10, 10)
    assert both.valid.sum(1).tolist() == [4, 3]
