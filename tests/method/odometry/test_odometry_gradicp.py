"""∇LM (soft damping gates, thesis eq. 1): known motions, hard-LM limit, gate numerics, gradcheck, implicit
gradients."""

from __future__ import annotations

import math

import pytest
import torch

from method.geometry.projection import unproject_depth
from method.geometry.se3 import se3_exp, se3_inverse, se3_log
from method.io import synthetic as S
from method.odometry import GradICPOptions, LiveFrame, OdometryTarget, make_odometry, soft_lm_update
from method.odometry.gradicp import ERROR_EPS, _gated
from method.odometry.lm import PlaneSystem

H, W = 60, 80


def frame(T: torch.Tensor, noise: float = 0.0, gen: torch.Generator | None = None) -> LiveFrame:
    K = S.intrinsics(H, W, dtype=T.dtype)[None].expand(T.shape[0], 3, 3).contiguous()
    depth, normals, valid = S.render(S.box_room(), T, K, H, W)
    if noise:
        depth = depth + noise * torch.randn(depth.shape, generator=gen, dtype=depth.dtype) * valid[..., None]
    return LiveFrame(unproject_depth(depth, K), normals, valid, K)


def pose_error(T_est, T_true):
    d = se3_inverse(T_true) @ T_est
    return float(d[:, :3, 3].norm(dim=-1).max()), float(se3_log(d)[:, 3:].norm(dim=-1).max())


TWISTS = {
    "translation": [0.03, -0.02, 0.01, 0.0, 0.0, 0.0],
    "rotation": [0.0, 0.0, 0.0, math.radians(1.0), math.radians(-1.5), math.radians(2.0)],
    "screw": [0.015, 0.01, -0.01, math.radians(1), math.radians(1), -math.radians(2)],
}


@pytest.mark.parametrize("motion", sorted(TWISTS))
def test_recovers_known_motion(motion):
    T_ref = S.orbit_trajectory(1, dtype=torch.float64)
    T_live = se3_exp(torch.tensor([TWISTS[motion]], dtype=torch.float64)) @ T_ref
    ref, live = frame(T_ref), frame(T_live)
    res = make_odometry("gradicp", downsample=1, iterations=30)(live, OdometryTarget.from_frame(ref, T_ref), T_ref)
    assert not res.failed.any(), res.reason
    dt, dr = pose_error(res.T_world_cam, T_live)
    assert dt < 2e-4 and dr < 2e-4, (motion, dt, dr)


def test_hard_limit_equals_lm():
    # σ → ∞ with margin 0: Q_x ∈ {0, 1} and Q_λ ∈ {1/f, f}, i.e. LM's accept/reject (same λ schedule).
    gen = torch.Generator().manual_seed(0)
    T_ref = S.orbit_trajectory(1, dtype=torch.float64)
    T_live = se3_exp(torch.tensor([TWISTS["screw"]], dtype=torch.float64)) @ T_ref
    ref, live = frame(T_ref, 0.002, gen), frame(T_live, 0.002, gen)
    target = OdometryTarget.from_frame(ref, T_ref)
    kw = dict(downsample=1, iterations=12, tolerance=0.0)
    hard = make_odometry("icp", **kw)(live, target, T_ref)
    soft = make_odometry("gradicp", gate_sharpness=1e9, gate_margin=0.0, **kw)(live, target, T_ref)
    diff = (hard.T_world_cam - soft.T_world_cam).abs().max()
    assert diff < 1e-10, diff


def _system(error: float) -> PlaneSystem:
    e = torch.tensor([error], dtype=torch.float64)
    return PlaneSystem(torch.eye(6, dtype=torch.float64)[None], torch.zeros(1, 6, dtype=torch.float64), e,
                       torch.zeros(1, 3, dtype=torch.float64), torch.ones(1, dtype=torch.float64),
                       torch.ones(1, dtype=torch.float64))


@pytest.mark.parametrize("r0, r1", [(1e-4, 0.5e-4), (1e-4, 1e-4), (1e-4, 1.05e-4), (1e-4, 1.2e-4), (2e-6, 1e-6)])
def test_gates_match_eq1(r0, r1):
    # Eq. 1 written out with math.exp: λ₁/λ₀ = λmin + (λmax − λmin)/(1 + D e^{−σΔ}), Q_x = 1/(1 + e^{σ(Δ − m)}).
    o = GradICPOptions(lambda_factor=4.0, gate_sharpness=50.0, gate_margin=0.06)
    delta = (r1 - r0) / (r0 + ERROR_EPS)
    D = math.exp(o.gate_sharpness * o.gate_margin)
    q_lam = 0.25 + (4.0 - 0.25) / (1 + D * math.exp(-o.gate_sharpness * delta))
    q_x = 1.0 / (1.0 + math.exp(o.gate_sharpness * (delta - o.gate_margin)))
    twist = torch.tensor([[0.01, 0.0, 0.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    T1, lam1, step = _gated(torch.eye(4, dtype=torch.float64)[None], twist, _system(r0),
                            torch.tensor([r1], dtype=torch.float64), torch.tensor([1e-2], dtype=torch.float64), o)
    assert math.isclose(float(lam1), 1e-2 * q_lam, rel_tol=1e-12)
    assert math.isclose(float(T1[0, 0, 3]), 0.01 * q_x, rel_tol=1e-12)
    assert math.isclose(float(step), 0.01 * q_x, rel_tol=1e-12)


@pytest.mark.parametrize("r0, r1", [(0.0, 1e30), (0.0, 0.0), (1e30, 0.0), (1e-30, 1e30), (1e30, 1e-30)])
def test_gates_never_overflow(r0, r1):
    # exp(σΔ) would overflow for Δ ~ 1e42; the sigmoid form saturates and the gradient stays finite.
    o = GradICPOptions()
    r1t = torch.tensor([r1], dtype=torch.float64, requires_grad=True)
    twist = torch.tensor([[0.01, 0.0, 0.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    lam = torch.tensor([1e-2], dtype=torch.float64)
    T1, lam1, _ = _gated(torch.eye(4, dtype=torch.float64)[None], twist, _system(r0), r1t, lam, o)
    (T1.sum() + lam1.sum()).backward()
    T1, lam1 = T1.detach(), lam1.detach()
    assert torch.isfinite(T1).all() and torch.isfinite(lam1).all() and torch.isfinite(r1t.grad).all()
    assert o.lambda_bounds[0] <= float(lam1) <= o.lambda_bounds[1]
    if r1 > r0 * 10:
        assert float(T1[0, 0, 3]) < 1e-12 and math.isclose(float(lam1), 4e-2)  # worse: no step, λ up
    elif r1 < r0:
        assert math.isclose(float(T1[0, 0, 3]), 0.01) and math.isclose(float(lam1), 2.5e-3)


def _small_problem(gen):
    """Pairs on three orthogonal planes (8 each), with noise: a well-posed point-to-plane problem."""
    pts, nrm = [], []
    for axis in range(3):
        p = torch.rand(8, 3, generator=gen, dtype=torch.float64) * 0.8 + 0.1
        p[:, axis] = 0.0
        n = torch.zeros(8, 3, dtype=torch.float64)
        n[:, axis] = 1.0
        pts.append(p)
        nrm.append(n)
    q = torch.cat(pts)[None]
    n = torch.cat(nrm)[None]
    T_true = se3_exp(torch.tensor([[0.2, -0.1, 1.5, 0.1, 0.2, -0.1]], dtype=torch.float64))
    # live points: the target moved into the camera frame by T_true⁻¹, with a small offset along the normal
    p_cam = (q - T_true[:, None, :3, 3]) @ T_true[0, :3, :3] + 1e-3 * torch.randn(q.shape, generator=gen,
                                                                                dtype=torch.float64)
    T0 = se3_exp(torch.tensor([[0.01, -0.005, 0.008, 0.01, -0.01, 0.005]], dtype=torch.float64)) @ T_true
    return T0, p_cam, q, n, torch.ones(1, 24, dtype=torch.float64)


def test_gradcheck_soft_lm_update():
    gen = torch.Generator().manual_seed(3)
    T0, p_cam, q, n, w = _small_problem(gen)
    o = GradICPOptions()
    lam = torch.tensor([1e-3], dtype=torch.float64)

    def f(T0, p_cam, q, n, w, lam):
        T1, lam1, _ = soft_lm_update(T0, p_cam, q, n, w, lam, o)
        return T1, lam1

    inputs = tuple(x.clone().requires_grad_(True) for x in (T0, p_cam, q, n, w, lam))
    # fast_mode: random directional derivatives (all six inputs at once; the full Jacobian costs ~30 s on 2 cores).
    assert torch.autograd.gradcheck(f, inputs, eps=1e-6, atol=1e-5, rtol=1e-4, fast_mode=True)


def test_gradcheck_at_converged_pose():
    # At the optimum the step and Δ are ~0: the gate sits on its steepest point; gradients must still be exact.
    gen = torch.Generator().manual_seed(4)
    T0, p_cam, q, n, w = _small_problem(gen)
    o = GradICPOptions()
    lam = torch.tensor([1e-3], dtype=torch.float64)
    T = T0
    for _ in range(8):
        T, lam, _ = soft_lm_update(T, p_cam, q, n, w, lam, o)
    inputs = (T.detach().requires_grad_(True), p_cam.clone().requires_grad_(True))
    assert torch.autograd.gradcheck(lambda T, p: soft_lm_update(T, p, q, n, w, lam, o)[0], inputs,
                                    eps=1e-6, atol=1e-5, rtol=1e-4)


@pytest.mark.slow
def test_implicit_gradient_of_tracking():
    # Shifting the whole target by s shifts the converged pose by s: d t_est / d s = I (and gradients are finite).
    T_ref = S.orbit_trajectory(1, dtype=torch.float64)
    T_live = se3_exp(torch.tensor([TWISTS["screw"]], dtype=torch.float64)) @ T_ref
    ref, live = frame(T_ref), frame(T_live)
    target = OdometryTarget.from_frame(ref, T_ref)
    odom = make_odometry("gradicp", downsample=2, iterations=25, tolerance=0.0)

    def t_est(s):
        shifted = OdometryTarget(target.points_world + s, target.normals_world, target.valid)
        return odom(live, shifted, T_ref).T_world_cam[0, :3, 3]

    J = torch.autograd.functional.jacobian(t_est, torch.zeros(3, dtype=torch.float64))
    assert torch.isfinite(J).all()
    assert torch.allclose(J, torch.eye(3, dtype=torch.float64), atol=1e-3), J


def test_gradient_reaches_live_vertices_and_normals():
    T_ref = S.orbit_trajectory(1, dtype=torch.float64)
    T_live = se3_exp(torch.tensor([TWISTS["translation"]], dtype=torch.float64)) @ T_ref
    ref, live = frame(T_ref), frame(T_live)
    v = live.vertex_map_cam.clone().requires_grad_(True)
    nm = ref.normal_map_cam.clone().requires_grad_(True)
    target = OdometryTarget.from_frame(LiveFrame(ref.vertex_map_cam, nm, ref.valid, ref.K), T_ref)
    res = make_odometry("gradicp")(LiveFrame(v, live.normal_map_cam, live.valid, live.K), target, T_ref)
    res.T_world_cam[0, :3, 3].sum().backward()
    assert torch.isfinite(v.grad).all() and v.grad.abs().sum() > 0
    assert torch.isfinite(nm.grad).all() and nm.grad.abs().sum() > 0


def test_pyramid_gradients_match_finite_differences():
    # ∇LM through all three pyramid levels (every iteration run: tolerance 0, so the iteration count cannot
    # change between the perturbed runs) on a 10° / 20 cm jerky step. Parameters: a shift s (3,) of the whole
    # target and a scale a of the live vertex map (points ×(1 + a)); output: the estimated pose's translation and
    # rotation entries. Central differences with h = 1e-6 stay inside one pairing (piecewise constant), so they
    # must match the autograd Jacobian to their own truncation/rounding error (~1e-6 relative here).
    import numpy as np

    P = S.jerky_trajectory(2, 10.0, 0.2, np.random.default_rng(0), dtype=torch.float64)
    ref, live = frame(P[:1]), frame(P[1:])
    target = OdometryTarget.from_frame(ref, P[:1])
    odom = make_odometry("gradicp", tolerance=0.0, iterations=8, coarse_iterations=6)
    assert len(odom.options.pyramid(H, W)) == 2  # 60×80: strides 4 and 2 (stride 8 leaves 80 < 256 pixels)

    def f(params):
        s, a = params[:3], params[3]
        tgt = OdometryTarget(target.points_world + s, target.normals_world, target.valid)
        lv = LiveFrame(live.vertex_map_cam * (1 + a), live.normal_map_cam, live.valid, live.K)
        T = odom(lv, tgt, P[:1]).T_world_cam[0]
        return torch.cat([T[:3, 3], T[:3, :3].reshape(-1)])

    x0 = torch.zeros(4, dtype=torch.float64)
    with torch.no_grad():
        assert pose_error(odom(live, target, P[:1]).T_world_cam, P[1:])[0] < 1e-3  # converged on this step
    J = torch.autograd.functional.jacobian(f, x0)  # (12, 4)
    h = 1e-6
    with torch.no_grad():
        J_fd = torch.stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in torch.eye(4, dtype=torch.float64)], 1)
    assert torch.isfinite(J).all()
    assert torch.allclose(J, J_fd, atol=1e-5, rtol=1e-4), (J - J_fd).abs().max()
    # shifting the target shifts the converged translation one to one (dt/ds ≈ I)
    assert torch.allclose(J[:3, :3], torch.eye(3, dtype=torch.float64), atol=5e-3), J[:3, :3]
