"""Point-to-plane ICP (hard LM): known motions on analytic scenes, Open3D agreement, degenerate cases, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from method.geometry.projection import unproject_depth
from method.geometry.se3 import se3_exp, se3_inverse, se3_log
from method.io import synthetic as S
from method.odometry import LiveFrame, OdometryTarget, make_odometry

H, W = 60, 80  # small: the scene is exact, resolution only sets the number of points


class Scene:
    """Data factories shared with test_odometry_gradicp.py (rebuilt there: test files do not import each other)."""

    @staticmethod
    def pose(i: int = 0, dtype=torch.float64) -> torch.Tensor:
        return S.orbit_trajectory(i + 1, dtype=dtype)[i:i + 1]  # (1, 4, 4)

    @staticmethod
    def frame(T: torch.Tensor, scene=None, noise: float = 0.0, gen: torch.Generator | None = None,
              h: int = H, w: int = W) -> LiveFrame:
        K = S.intrinsics(h, w, dtype=T.dtype)[None].expand(T.shape[0], 3, 3)
        depth, normals, valid = S.render(scene or S.box_room(), T, K, h, w)
        if noise:
            depth = depth + noise * torch.randn(depth.shape, generator=gen, dtype=depth.dtype) * valid[..., None]
        return LiveFrame(unproject_depth(depth, K), normals, valid, K.contiguous())


def pose_error(T_est: torch.Tensor, T_true: torch.Tensor) -> tuple[float, float]:
    """(translation error m, rotation error rad), max over the batch."""
    d = se3_inverse(T_true) @ T_est
    xi = se3_log(d)
    return float(d[:, :3, 3].norm(dim=-1).max()), float(xi[:, 3:].norm(dim=-1).max())


# Motions of the live camera relative to the reference (world-frame twist [v, ω]).
MOTIONS = {
    "translate_x_3cm": [0.03, 0.0, 0.0, 0.0, 0.0, 0.0],
    "translate_xyz_4cm": [0.02, -0.02, 0.028, 0.0, 0.0, 0.0],
    "rotate_z_3deg": [0.0, 0.0, 0.0, 0.0, 0.0, math.radians(3)],
    "rotate_xy_2deg": [0.0, 0.0, 0.0, math.radians(1.5), -math.radians(1.3), 0.0],
    "screw": [0.015, 0.01, -0.01, math.radians(1), math.radians(1), -math.radians(2)],
}


@pytest.mark.parametrize("motion", sorted(MOTIONS))
@pytest.mark.parametrize("association", ["projective", "nn"])
def test_recovers_known_motion_frame_to_frame(motion, association):
    T_ref = Scene.pose(0)
    T_live = se3_exp(torch.tensor([MOTIONS[motion]], dtype=torch.float64)) @ T_ref
    ref, live = Scene.frame(T_ref), Scene.frame(T_live)
    target = OdometryTarget.from_frame(ref, T_ref)
    odom = make_odometry("icp", association=association, downsample=1, iterations=30)
    res = odom(live, target, T_ref)
    assert not res.failed.any(), res.reason
    dt, dr = pose_error(res.T_world_cam, T_live)
    # Exact depth: only the pairing (one target point per pixel ray / per 2 cm voxel) limits accuracy.
    tol_t, tol_r = (2e-4, 2e-4) if association == "projective" else (2e-3, 2e-3)
    assert dt < tol_t and dr < tol_r, f"{motion}: |Δt| = {dt:.2e} m, |Δθ| = {dr:.2e} rad"


def test_float32_matches_float64():
    T_ref = Scene.pose(0)
    T_live = se3_exp(torch.tensor([MOTIONS["screw"]], dtype=torch.float64)) @ T_ref
    out = {}
    for dtype in (torch.float32, torch.float64):
        ref, live = Scene.frame(T_ref.to(dtype)), Scene.frame(T_live.to(dtype))
        res = make_odometry("icp", downsample=1)(live, OdometryTarget.from_frame(ref, T_ref.to(dtype)), T_ref.to(dtype))
        out[dtype] = res.T_world_cam.double()
    dt, dr = pose_error(out[torch.float32], out[torch.float64])
    assert dt < 1e-4 and dr < 1e-4, (dt, dr)


def test_frame_to_model_with_noise():
    # Target: three noisy frames fused naively (concatenated) at their true poses; live: a fourth, noisy.
    gen = torch.Generator().manual_seed(0)
    poses = S.orbit_trajectory(12, dtype=torch.float64, step_deg=3.0)
    frames = [Scene.frame(poses[i:i + 1], noise=0.002, gen=gen) for i in (0, 4, 8)]
    parts = [OdometryTarget.from_frame(f, poses[i:i + 1]) for f, i in zip(frames, (0, 4, 8))]
    target = OdometryTarget(torch.cat([p.points_world for p in parts], 1),
                            torch.cat([p.normals_world for p in parts], 1), torch.cat([p.valid for p in parts], 1))
    T_live = poses[6:7]
    live = Scene.frame(T_live, noise=0.002, gen=gen)
    T_init = se3_exp(torch.tensor([[0.02, 0.01, -0.015, 0.01, -0.01, 0.02]], dtype=torch.float64)) @ T_live
    res = make_odometry("icp", downsample=1)(live, target, T_init)
    assert not res.failed.any(), res.reason
    dt, dr = pose_error(res.T_world_cam, T_live)
    # 2 mm depth noise over ~4800 pairs: the estimate is good to ~1 mm / 0.05°.
    assert dt < 1.5e-3 and dr < 1e-3, (dt, dr)
    assert 0.001 < float(res.residual) < 0.004  # RMS point-to-plane ≈ noise of the two sides combined


def test_batch_equals_single():
    T_ref = torch.cat([Scene.pose(0), Scene.pose(5)])
    T_live = se3_exp(torch.tensor([MOTIONS["screw"], MOTIONS["translate_xyz_4cm"]], dtype=torch.float64)) @ T_ref
    ref, live = Scene.frame(T_ref), Scene.frame(T_live)
    odom = make_odometry("icp", downsample=2)
    batched = odom(live, OdometryTarget.from_frame(ref, T_ref), T_ref)
    for b in range(2):
        sl = slice(b, b + 1)
        single = odom(LiveFrame(live.vertex_map_cam[sl], live.normal_map_cam[sl], live.valid[sl], live.K[sl]),
                      OdometryTarget.from_frame(LiveFrame(ref.vertex_map_cam[sl], ref.normal_map_cam[sl],
                                                          ref.valid[sl], ref.K[sl]), T_ref[sl]), T_ref[sl])
        assert torch.allclose(single.T_world_cam, batched.T_world_cam[sl], atol=1e-9)


def test_agrees_with_open3d_point_to_plane():
    o3d = pytest.importorskip("open3d")
    gen = torch.Generator().manual_seed(1)
    T_ref = Scene.pose(0)
    T_live = se3_exp(torch.tensor([MOTIONS["screw"]], dtype=torch.float64)) @ T_ref
    ref = Scene.frame(T_ref, noise=0.003, gen=gen, h=120, w=160)
    live = Scene.frame(T_live, noise=0.003, gen=gen, h=120, w=160)
    target = OdometryTarget.from_frame(ref, T_ref)
    res = make_odometry("icp", downsample=1, iterations=30, max_distance=0.05)(live, target, T_ref)

    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(live.vertex_map_cam[live.valid].numpy()))
    tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target.points_world[target.valid].numpy()))
    tgt.normals = o3d.utility.Vector3dVector(target.normals_world[target.valid].numpy())
    reg = o3d.pipelines.registration.registration_icp(
        src, tgt, 0.05, T_ref[0].numpy(), o3d.pipelines.registration.TransformationEstimationPointToPlane(),
        o3d.pipelines.registration.ICPConvergenceCriteria(relative_fitness=1e-9, relative_rmse=1e-9, max_iteration=60))
    T_o3d = torch.from_numpy(np.array(reg.transformation))[None]
    # Both see the same noisy points; they pair differently (pixel ray vs nearest point), so they agree
    # to a small fraction of the 3 mm noise (measured 6.6e-5 m, 4.9e-5 rad): stated tolerance 0.3 mm, 3e-4 rad.
    dt, dr = pose_error(res.T_world_cam, T_o3d)
    print(f"ours vs Open3D: {dt:.2e} m, {dr:.2e} rad; vs truth: {pose_error(res.T_world_cam, T_live)}, "
          f"Open3D vs truth: {pose_error(T_o3d, T_live)}")
    assert dt < 3e-4 and dr < 3e-4, f"ours vs Open3D: {dt:.2e} m, {dr:.2e} rad"
    for T in (res.T_world_cam, T_o3d):
        et, er = pose_error(T, T_live)
        assert et < 2e-3 and er < 2e-3, (et, er)


# --- degenerate geometry: reported, never NaN -------------------------------------------------------------

def _looking_down(height: float = 1.0) -> torch.Tensor:
    T = torch.eye(4, dtype=torch.float64)
    T[:3, :3] = torch.tensor([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=torch.float64)  # z forward = world −z
    T[2, 3] = height
    return T[None]


@pytest.mark.parametrize("name", ["icp", "gradicp"])
def test_single_plane_is_reported_degenerate(name):
    T_ref = _looking_down()
    T_live = se3_exp(torch.tensor([[0.05, 0.03, 0.02, 0.0, 0.0, 0.05]], dtype=torch.float64)) @ T_ref
    ref, live = Scene.frame(T_ref, S.single_plane()), Scene.frame(T_live, S.single_plane())
    res = make_odometry(name, downsample=1)(live, OdometryTarget.from_frame(ref, T_ref), T_ref)
    assert torch.isfinite(res.T_world_cam).all() and torch.isfinite(res.residual).all()
    assert res.failed.all() and "degenerate geometry: 3 of 6" in res.reason[0], res.reason
    # The constrained directions (height, tilt) are still recovered; the rest stays bounded (no drift).
    assert abs(float(res.T_world_cam[0, 2, 3] - T_live[0, 2, 3])) < 1e-4
    assert float((res.T_world_cam[0, :3, 3] - T_ref[0, :3, 3]).norm()) < 0.1


def test_sphere_from_its_centre_leaves_rotation_free():
    # Every normal passes through the centre: rotations about it do not change any residual.
    scene = [S.Primitive("sphere", (0.0, 0.0, 0.0, 2.0))]
    T_ref = torch.eye(4, dtype=torch.float64)[None]
    T_live = se3_exp(torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.05, 0.0]], dtype=torch.float64))
    ref, live = Scene.frame(T_ref, scene), Scene.frame(T_live, scene)
    res = make_odometry("icp", downsample=1)(live, OdometryTarget.from_frame(ref, T_ref), T_ref)
    assert torch.isfinite(res.T_world_cam).all()
    assert res.failed.all() and "degenerate geometry: 3 of 6" in res.reason[0], res.reason


@pytest.mark.parametrize("name", ["icp", "gradicp"])
@pytest.mark.parametrize("case", ["far_away", "turned_around", "empty_target", "empty_live"])
def test_no_overlap_is_reported(name, case):
    T_ref = Scene.pose(0)
    ref, live = Scene.frame(T_ref), Scene.frame(T_ref)
    target = OdometryTarget.from_frame(ref, T_ref)
    T_init = T_ref
    if case == "far_away":
        T_init = se3_exp(torch.tensor([[50.0, 0, 0, 0, 0, 0]], dtype=torch.float64)) @ T_ref
    elif case == "turned_around":  # the live camera looks away from everything the target holds
        T_init = T_ref @ se3_exp(torch.tensor([[0, 0, 0, 0, math.pi, 0]], dtype=torch.float64))
    elif case == "empty_target":
        target = OdometryTarget(target.points_world, target.normals_world, torch.zeros_like(target.valid))
    else:
        live = LiveFrame(live.vertex_map_cam, live.normal_map_cam, torch.zeros_like(live.valid), live.K)
    res = make_odometry(name)(live, target, T_init)
    assert res.failed.all() and res.reason[0].startswith("no overlap"), res.reason
    assert torch.equal(res.T_world_cam, T_init)
    assert torch.isfinite(res.residual).all()


def test_failure_is_per_batch_element():
    # Element 0 tracks a known motion; element 1 starts 50 m away: only element 1 fails, element 0 is unaffected.
    T_ref = torch.cat([Scene.pose(0), Scene.pose(0)])
    T_live = se3_exp(torch.tensor([MOTIONS["screw"]] * 2, dtype=torch.float64)) @ T_ref
    T_init = T_ref.clone()
    T_init[1, 0, 3] += 50.0
    res = make_odometry("icp", downsample=1)(Scene.frame(T_live), OdometryTarget.from_frame(Scene.frame(T_ref), T_ref),
                                             T_init)
    assert res.failed.tolist() == [False, True] and res.reason[0] == "" and res.reason[1].startswith("no overlap")
    dt, dr = pose_error(res.T_world_cam[:1], T_live[:1])
    assert dt < 2e-4 and dr < 2e-4
    assert torch.equal(res.T_world_cam[1], T_init[1])


def test_nan_points_are_ignored():
    T_ref = Scene.pose(0)
    T_live = se3_exp(torch.tensor([MOTIONS["screw"]], dtype=torch.float64)) @ T_ref
    ref, live = Scene.frame(T_ref), Scene.frame(T_live)
    v = live.vertex_map_cam.clone()
    v[0, 10:20, 10:20] = float("nan")
    live = LiveFrame(v, live.normal_map_cam, live.valid, live.K)
    res = make_odometry("icp", downsample=1)(live, OdometryTarget.from_frame(ref, T_ref), T_ref)
    dt, dr = pose_error(res.T_world_cam, T_live)
    assert not res.failed.any() and dt < 2e-4 and dr < 2e-4


def test_bad_input_names_the_argument():
    T = Scene.pose(0)
    f = Scene.frame(T)
    with pytest.raises(ValueError, match="normal_map_cam: expected shape"):
        LiveFrame(f.vertex_map_cam, f.normal_map_cam[:, :-1], f.valid, f.K)
    with pytest.raises(ValueError, match="valid: expected dtype torch.bool"):
        LiveFrame(f.vertex_map_cam, f.normal_map_cam, f.valid.float(), f.K)
    with pytest.raises(ValueError, match="K: expected dtype"):
        LiveFrame(f.vertex_map_cam, f.normal_map_cam, f.valid, f.K.float())
    with pytest.raises(ValueError, match="T_world_cam_init: expected shape"):
        make_odometry("icp")(f, OdometryTarget.from_frame(f, T), T[0])
    with pytest.raises(ValueError, match="odometry name"):
        make_odometry("gt")
    with pytest.raises(ValueError, match="association"):
        make_odometry("icp", association="octree")
    with pytest.raises(TypeError):
        make_odometry("icp", iterationz=3)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["icp", "gradicp"])
def test_rendered_tiny_dataset(request, name):
    """ICP on the generator's rendered room: recover frame 1 from frame 0's pose, frame-to-frame.

    Skipped only while the dataset loader (method.io.dataset) is not there yet.
    """
    from method.geometry.vertex_normal import normal_map

    dataset = pytest.importorskip("method.io.dataset", reason="method.io.dataset (SLAM helper) not available yet")
    list_scenes, load_scene = dataset.list_scenes, dataset.load_scene
    tiny_dataset = request.getfixturevalue("tiny_dataset")

    scene_id = list_scenes(tiny_dataset, family="room")[0]
    sf = load_scene(tiny_dataset, scene_id, frames=[0, 1], dtype=torch.float64)
    depth = sf.rgbd.depth[0]  # (L, H, W, 1)
    K = sf.K.to(torch.float64)[None].expand(depth.shape[0], 3, 3).contiguous()
    verts = unproject_depth(depth, K)
    normals, valid = normal_map(verts, depth[..., 0] > 0)
    frames = [LiveFrame(verts[i:i + 1], normals[i:i + 1], valid[i:i + 1], K[i:i + 1]) for i in range(2)]
    T0, T1 = sf.T_world_cam[0:1].double(), sf.T_world_cam[1:2].double()
    res = make_odometry(name, downsample=1)(frames[1], OdometryTarget.from_frame(frames[0], T0), T0)
    dt, dr = pose_error(res.T_world_cam, T1)
    dt0, dr0 = pose_error(T0, T1)
    print(f"{scene_id} {name}: error {dt:.2e} m {dr:.2e} rad (motion {dt0:.2e} m {dr0:.2e} rad)")
    assert not res.failed.any(), res.reason
    # Rendered depth is exact up to float32 storage; the known motion is recovered to 2 mm / 0.1°.
    assert dt < 2e-3 and dr < 2e-3, f"error {dt:.2e} m {dr:.2e} rad (motion {dt0:.2e} m {dr0:.2e} rad)"


@pytest.mark.slow
def test_rendered_pairs_are_recovered_or_reported(request):
    """Every consecutive pair of every tiny room: either the known motion is recovered (5 mm, 0.3°) or the
    result says failed — never a silently wrong pose (room_0001's 6°-per-frame pairs at 48×64 are weakly
    constrained and were mis-registered by 0.2–0.4 m before the conditioning check caught them)."""
    from method.geometry.vertex_normal import normal_map

    dataset = pytest.importorskip("method.io.dataset", reason="method.io.dataset (SLAM helper) not available yet")
    root = request.getfixturevalue("tiny_dataset")
    checked = 0
    for scene_id in dataset.list_scenes(root, family="room"):
        sf = dataset.load_scene(root, scene_id, dtype=torch.float64)
        depth = sf.rgbd.depth[0]
        L = depth.shape[0]
        K = sf.K.to(torch.float64)[None].expand(L, 3, 3).contiguous()
        verts = unproject_depth(depth, K)
        normals, valid = normal_map(verts, depth[..., 0] > 0)
        P = sf.T_world_cam.double()
        for i in range(1, L):
            f = [LiveFrame(verts[j:j + 1], normals[j:j + 1], valid[j:j + 1], K[j:j + 1]) for j in (i - 1, i)]
            res = make_odometry("icp", downsample=1)(f[1], OdometryTarget.from_frame(f[0], P[i - 1:i]), P[i - 1:i])
            dt, dr = pose_error(res.T_world_cam, P[i:i + 1])
            assert bool(res.failed[0]) or (dt < 5e-3 and dr < 5e-3), (scene_id, i, dt, dr, res.reason)
            checked += 1
    assert checked > 0


# --- coarse to fine ---------------------------------------------------------------------------------------

def test_pyramid_levels_and_gates():
    o = make_odometry("icp").options  # defaults: 3 levels, finest stride 2, gates ×2 per coarser level
    lv = o.pyramid(240, 320)
    assert [s for s, *_ in lv] == [8, 4, 2] and [it for _, it, *_ in lv] == [10, 10, 20]
    assert [d for _, _, d, _, _ in lv] == pytest.approx([0.4, 0.2, 0.1])
    # angle gates 30° · 2^l, capped at 75°: 120° → 75°, 60°, 30°
    assert [c for *_, c, _ in lv] == pytest.approx([math.cos(math.radians(a)) for a in (75, 60, 30)])
    # 48×64: stride 4 leaves 12×16 = 192 < 256 pixels, stride 8 6×8: only the finest level runs
    assert [s for s, *_ in o.pyramid(48, 64)] == [2]
    assert [s for s, *_ in make_odometry("icp", levels=1).options.pyramid(480, 640)] == [2]
    with pytest.raises(ValueError, match="levels >= 1"):
        make_odometry("icp", levels=0)


@pytest.mark.parametrize("association, step_deg, step_m", [("projective", 10.0, 0.2), ("nn", 6.0, 0.12)])
def test_pyramid_recovers_large_jerky_motion(association, step_deg, step_m):
    # 10° and 20 cm between frames in a random direction (method.io.synthetic.jerky_trajectory): the single-level
    # ICP (without the wide-gate retry) leaves its basin on pair 0→1 (measured error 0.23 m, reported failed);
    # coarse to fine recovers every pair to well under a millimetre (measured ≤ 0.3 mm projective). The voxel-grid
    # NN association searches only the 27 voxels around a point (cell 2 cm · 2^l), so its basin is smaller: 6°/12 cm.
    P = S.jerky_trajectory(4, step_deg, step_m, np.random.default_rng(0), dtype=torch.float64)
    for i in (1, 2, 3):
        ref, live = Scene.frame(P[i - 1:i]), Scene.frame(P[i:i + 1])
        target = OdometryTarget.from_frame(ref, P[i - 1:i])
        res = make_odometry("icp", association=association)(live, target, P[i - 1:i])
        dt, dr = pose_error(res.T_world_cam, P[i:i + 1])
        assert not res.failed.any() and dt < 1e-3 and dr < 1e-3, (i, dt, dr, res.reason)
        if i == 1 and association == "projective":
            single = make_odometry("icp", levels=1, wide_gate_scale=None)(live, target, P[i - 1:i])
            assert pose_error(single.T_world_cam, P[i:i + 1])[0] > 0.05


def test_orthonormalised_removes_drift_only():
    from method.odometry.icp import orthonormalised

    T = se3_exp(torch.tensor([[0.3, -0.1, 0.2, 0.5, -0.4, 0.9]], dtype=torch.float64))
    assert torch.allclose(orthonormalised(T), T, atol=1e-14)
    bent = T.clone()
    bent[0, :3, :3] *= 1 + 1e-4  # the drift of many float32 compositions, exaggerated
    bent[0, 0, 1] += 1e-4
    R = orthonormalised(bent)[0, :3, :3]
    assert torch.allclose(R.T @ R, torch.eye(3, dtype=torch.float64), atol=1e-14) and torch.det(R) > 0
    assert (R - T[0, :3, :3]).abs().max() < 3e-4 and torch.equal(orthonormalised(bent)[0, :, 3], T[0, :, 3])


def test_gather_pairs_matches_per_element_lookup():
    # B = 2 targets of M = 5 points; index −1 → index 0 flagged False; gradients reach the gathered rows
    from method.odometry.association import gather_pairs

    g = torch.Generator().manual_seed(0)
    pts = torch.randn(2, 5, 3, generator=g, dtype=torch.float64, requires_grad=True)
    nrm = torch.randn(2, 5, 3, generator=g, dtype=torch.float64)
    idx = torch.tensor([[4, -1, 0, 4], [1, 3, -1, 2]])
    q, n, has = gather_pairs(pts, nrm, idx)
    for b in range(2):
        for i, j in enumerate(idx[b].tolist()):
            assert bool(has[b, i]) == (j >= 0)
            assert torch.equal(q[b, i], pts[b, max(j, 0)]) and torch.equal(n[b, i], nrm[b, max(j, 0)])
    q.sum().backward()
    assert pts.grad.sum(-1).tolist() == [[6.0, 0, 0, 0, 6.0], [3.0, 3.0, 3.0, 3.0, 0]]  # −1 pairs still reach row 0


@pytest.mark.parametrize("name", ["icp", "gradicp"])
def test_wide_gate_retry_leaves_a_wrong_basin(name):
    # frame 5 of the geometry track's jerky 10° / 20 cm path (seed 0), tracked against the map of frames 0–4
    # from the previous pose: the usual gates end 0.4 m off along a corner, with a normal matrix of ratio 8e-4
    # there (0.03 at the true pose); the retry with doubled distance gates (ICPOptions.wide_gate_scale) finds
    # the pose, and is kept because it is better conditioned
    from method.fusion.pointfusion import PointFusion

    P = S.jerky_trajectory(16, 10.0, 0.2, np.random.default_rng([0, 1000, 2000]), dtype=torch.float64)
    frames = S.scene_frames(S.box_room(), P[:6], 120, 160)
    # the map this case was found on: the defaults with new points per 1 cm voxel (they now group per merge radius,
    # 14.4 mm here, a map on which the usual gates happen to find the pose)
    pcs, _ = PointFusion(odom="gt", new_point_voxel_m=0.01)(frames[:, :5])
    V, N, ok = frames[:, 5:6].vertex_normal_maps()
    live = LiveFrame(V[:, 0], N[:, 0], ok[:, 0], frames.K)
    target = OdometryTarget(pcs.points_padded, pcs.normals_padded, pcs.padded_mask)
    start = frames.poses[:, 4]
    once = make_odometry(name, downsample=2, wide_gate_scale=None)(live, target, start)
    assert pose_error(once.T_world_cam.double(), P[5:6])[0] > 0.1 and once.failed.all(), once.reason
    res = make_odometry(name, downsample=2)(live, target, start)
    dt, dr = pose_error(res.T_world_cam.double(), P[5:6])
    assert dt < 1e-3 and dr < 1e-3 and not res.failed.any(), (dt, dr, res.reason)
    assert res.iterations > once.iterations  # the retry's iterations are counted
    # in a batch only the poorly conditioned element is tracked again: each element equals its own run
    two = lambda x: torch.cat([x, x])  # noqa: E731
    live2 = LiveFrame(two(live.vertex_map_cam), two(live.normal_map_cam), two(live.valid), two(live.K))
    target2 = OdometryTarget(two(target.points_world), two(target.normals_world), two(target.valid))
    good = P[5:6].to(start.dtype)
    both = make_odometry(name, downsample=2)(live2, target2, torch.cat([start, good]))
    alone = make_odometry(name, downsample=2)(live, target, good)
    torch.testing.assert_close(both.T_world_cam, torch.cat([res.T_world_cam, alone.T_world_cam]))
    assert both.failed.tolist() == [False, bool(alone.failed)] and both.reason == res.reason + alone.reason
    with pytest.raises(ValueError, match="wide_gate_scale: expected None or > 1"):
        make_odometry(name, wide_gate_scale=1.0)
