"""The colour term of ICP (method.odometry.color): analytic tangent gradients, the system's gradient against
autograd, a textured plane that geometry alone cannot register, ∇LM gradcheck, PointFusion wiring, bad input."""

from __future__ import annotations

import math

import pytest
import torch

from method.geometry.projection import unproject_depth
from method.geometry.se3 import se3_exp, se3_inverse
from method.io import synthetic as S
from method.odometry import LiveFrame, OdometryTarget, make_odometry
from method.odometry.association import ProjectiveAssociation
from method.odometry.color import LUMA, ColorPairs, huber_weighted, luminance, relative_intensity, tangent_gradients
from method.odometry.gradicp import GradICPOptions, soft_lm_update
from method.odometry.lm import mean_square_residual, point_to_plane_system, pose_update

H, W = 48, 64


def _looking_down(height: float = 1.0) -> torch.Tensor:
    T = torch.eye(4, dtype=torch.float64)
    T[:3, :3] = torch.tensor([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=torch.float64)  # z forward = world −z
    T[2, 3] = height
    return T[None]


def _texture(p: torch.Tensor) -> torch.Tensor:
    """Intensity (...,) of world points (..., 3) on the floor: a 2-D pattern (periods 0.4 m and 0.3 m)."""
    return 0.5 + 0.25 * torch.sin(2 * math.pi * p[..., 0] / 0.4) * torch.sin(2 * math.pi * p[..., 1] / 0.3)


def _plane_frame(T: torch.Tensor) -> LiveFrame:
    """The floor plane seen from T (1, 4, 4), with the texture's intensity."""
    K = S.intrinsics(H, W, dtype=torch.float64)[None]
    depth, normals, valid = S.render(S.single_plane(), T, K, H, W)
    V = unproject_depth(depth, K)
    X = V @ T[:, :3, :3].transpose(-1, -2)[:, None] + T[:, None, None, :3, 3]
    return LiveFrame(V, normals, valid, K.contiguous(), torch.where(valid, _texture(X), torch.zeros_like(X[..., 0])))


def test_luminance_weights():
    rgb = torch.eye(3, dtype=torch.float64)
    assert torch.equal(luminance(rgb), torch.tensor(LUMA, dtype=torch.float64))
    assert abs(sum(LUMA) - 1.0) < 1e-12
    with pytest.raises(ValueError, match=r"rgb: expected \(\.\.\., 3\)"):
        luminance(torch.zeros(4, 2))


def test_tangent_gradients_of_a_linear_intensity_on_a_tilted_plane():
    # camera at the origin looking along +z at the plane z = 2 + 0.3 x; intensity linear in the world point, so its
    # tangent gradient is the projection of the world gradient a onto the plane, and central differences are exact
    K = S.intrinsics(H, W, dtype=torch.float64)[None]
    rays = unproject_depth(torch.ones(1, H, W, 1, dtype=torch.float64), K)  # z = 1
    depth = 2.0 / (1.0 - 0.3 * rays[..., 0])  # x = depth · ray_x on the plane
    P = rays * depth[..., None]
    n = torch.tensor([0.3, 0.0, -1.0], dtype=torch.float64)
    n = n / n.norm()
    a = torch.tensor([0.7, -0.4, 0.2], dtype=torch.float64)
    intensity = 0.5 + P @ a
    pts, nrm = P.reshape(1, -1, 3), n.expand(1, H * W, 3)
    ok = torch.ones(1, H * W, dtype=torch.bool)
    assoc = ProjectiveAssociation(pts, ok, torch.eye(4, dtype=torch.float64)[None], K, H, W)
    d = tangent_gradients(assoc, pts, nrm, intensity.reshape(1, -1)).reshape(H, W, 3)
    expected = a - (a @ n) * n
    inner = d[1:-1, 1:-1].reshape(-1, 3)
    assert torch.allclose(inner, expected.expand_as(inner), atol=1e-9)
    border = torch.ones(H, W, dtype=torch.bool)
    border[1:-1, 1:-1] = False
    assert torch.equal(d[border], torch.zeros_like(d[border]))  # no central difference at the image border


def test_tangent_gradients_stop_at_depth_edges():
    # two planes at z = 1 and z = 3 (left and right halves): the columns next to the step get no gradient
    K = S.intrinsics(H, W, dtype=torch.float64)[None]
    z = torch.where(torch.arange(W) < W // 2, 1.0, 3.0).to(torch.float64).expand(1, H, W)[..., None]
    P = unproject_depth(z, K)
    n = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(1, H * W, 3)
    pts = P.reshape(1, -1, 3)
    assoc = ProjectiveAssociation(pts, torch.ones(1, H * W, dtype=torch.bool), torch.eye(4, dtype=torch.float64)[None],
                                  K, H, W)
    d = tangent_gradients(assoc, pts, n, pts[..., 0].clone()).reshape(H, W, 3)  # intensity = x
    assert torch.equal(d[1:-1, W // 2 - 1:W // 2 + 1], torch.zeros(H - 2, 2, 3, dtype=torch.float64))
    assert torch.allclose(d[1:-1, 2:W // 2 - 1, 0], torch.ones(H - 2, W // 2 - 3, dtype=torch.float64))


def test_tangent_gradients_gradcheck():
    h, w = 5, 6
    K = S.intrinsics(h, w, dtype=torch.float64)[None]
    gen = torch.Generator().manual_seed(3)
    z = 2.0 + 0.01 * torch.rand(1, h, w, 1, generator=gen, dtype=torch.float64)
    pts = unproject_depth(z, K).reshape(1, -1, 3)
    n = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(1, h * w, 3).clone()
    assoc = ProjectiveAssociation(pts, torch.ones(1, h * w, dtype=torch.bool), torch.eye(4, dtype=torch.float64)[None],
                                  K, h, w)
    i0 = torch.rand(1, h * w, generator=gen, dtype=torch.float64)
    torch.autograd.gradcheck(lambda p, nn, i: tangent_gradients(assoc, p, nn, i),
                             (pts.clone().requires_grad_(), n.requires_grad_(), i0.requires_grad_()))


def _random_pairs(gen, B=2, N=40, dtype=torch.float64):
    x = torch.randn(B, N, 3, generator=gen, dtype=dtype)
    q = x + 0.05 * torch.randn(B, N, 3, generator=gen, dtype=dtype)
    n = torch.randn(B, N, 3, generator=gen, dtype=dtype)
    n = n / n.norm(dim=-1, keepdim=True)
    d = torch.randn(B, N, 3, generator=gen, dtype=dtype)
    d = d - (d * n).sum(-1, keepdim=True) * n  # tangent
    w = (torch.rand(B, N, generator=gen, dtype=dtype) > 0.2).to(dtype)
    color = ColorPairs(d, 0.1 * torch.randn(B, N, generator=gen, dtype=dtype), 0.5)
    return x, q, n, w, color


def test_system_gradient_is_the_derivative_of_the_error():
    # g = Σ w Jᵀ r / Σ w is half the derivative of the error at the identity update, colour rows included
    x, q, n, w, color = _random_pairs(torch.Generator().manual_seed(0))
    system = point_to_plane_system(x, q, n, w, color)
    xi = torch.zeros(2, 6, dtype=torch.float64, requires_grad=True)
    D, _ = pose_update(xi, system.centroid.detach(), system.spread.detach(), math.inf, math.inf)
    xd = x @ D[:, :3, :3].transpose(-1, -2) + D[:, None, :3, 3]
    e = mean_square_residual(xd, q, n, w, color)
    (grad,) = torch.autograd.grad(e.sum(), xi)
    assert torch.allclose(grad, 2 * system.g, atol=1e-12)
    assert torch.allclose(e.detach(), system.error, atol=1e-14)
    plain = point_to_plane_system(x, q, n, w)
    assert torch.all(system.error > plain.error)  # the colour residuals add to the error


def test_textured_plane_is_registered_only_with_colour():
    # a plane constrains 3 of 6 directions: point-to-plane alone reports it degenerate and leaves the in-plane
    # motion; the texture's colour term constrains the other three and recovers the motion
    T_ref = _looking_down()
    T_live = se3_exp(torch.tensor([[0.03, -0.02, 0.0, 0.0, 0.0, math.radians(2)]], dtype=torch.float64)) @ T_ref
    ref, live = _plane_frame(T_ref), _plane_frame(T_live)
    target = OdometryTarget.from_frame(ref, T_ref)
    geometry = make_odometry("icp", downsample=1)(live, target, T_ref)
    assert geometry.failed.all() and "degenerate geometry" in geometry.reason[0]
    colour = make_odometry("icp", downsample=1, color_weight=0.033, iterations=40)(live, target, T_ref)
    assert not colour.failed.any(), colour.reason
    err = se3_inverse(T_live) @ colour.T_world_cam
    assert float(err[0, :3, 3].norm()) < 2e-4, err  # 0.2 mm
    assert float((se3_inverse(T_live) @ geometry.T_world_cam)[0, :3, 3].norm()) > 0.02


def test_colour_term_ignores_the_colour_scale():
    # intensities are divided by the target's mean: radiance × 1000 (or an exposure) tracks to the same pose
    T_ref = _looking_down()
    T_live = se3_exp(torch.tensor([[0.02, 0.01, 0.0, 0.0, 0.0, math.radians(1)]], dtype=torch.float64)) @ T_ref
    ref, live = _plane_frame(T_ref), _plane_frame(T_live)
    odom = make_odometry("icp", downsample=1, color_weight=0.033, iterations=40)
    a = odom(live, OdometryTarget.from_frame(ref, T_ref), T_ref).T_world_cam

    def scaled(f):
        return LiveFrame(f.vertex_map_cam, f.normal_map_cam, f.valid, f.K, 1000.0 * f.intensity)

    b = odom(scaled(live), OdometryTarget.from_frame(scaled(ref), T_ref), T_ref).T_world_cam
    assert torch.allclose(a, b, atol=1e-9)
    live_i, tgt_i = relative_intensity(torch.zeros(1, 3), torch.zeros(1, 4), torch.ones(1, 4, dtype=torch.bool))
    assert torch.equal(live_i, torch.zeros(1, 3)) and torch.equal(tgt_i, torch.zeros(1, 4))  # black: no NaN


def test_huber_weights_a_highlight_down():
    # a highlight that only the live view sees (view-dependent shading breaks brightness constancy): the Huber
    # weights keep the registration, the plain least-squares colour term is pulled off
    T_ref = _looking_down()
    T_live = se3_exp(torch.tensor([[0.03, -0.02, 0.0, 0.0, 0.0, math.radians(2)]], dtype=torch.float64)) @ T_ref
    ref, live = _plane_frame(T_ref), _plane_frame(T_live)
    v, u = torch.meshgrid(torch.arange(H), torch.arange(W), indexing="ij")
    blob = ((u - 0.6 * W) ** 2 + (v - 0.4 * H) ** 2 < (0.15 * W) ** 2)[None]
    lit = LiveFrame(live.vertex_map_cam, live.normal_map_cam, live.valid, live.K,
                    torch.where(blob, live.intensity + 1.5, live.intensity))
    target = OdometryTarget.from_frame(ref, T_ref)

    def error(**kw):
        r = make_odometry("icp", downsample=1, color_weight=0.033, iterations=40, **kw)(lit, target, T_ref)
        return float((se3_inverse(T_live) @ r.T_world_cam)[0, :3, 3].norm())

    plain, robust = error(color_huber=0.0), error()
    assert robust < 1e-3 and plain > 3 * robust, (plain, robust)


def test_huber_weighted_rows():
    x, q, n, w, color = _random_pairs(torch.Generator().manual_seed(2))
    r = color.residual(x, q)
    h = huber_weighted(color, x, q, 0.05)
    rh = h.residual(x, q)
    small = r.abs() <= 0.05
    assert torch.allclose(rh[small], r[small])  # inside the threshold: unchanged
    assert torch.allclose(rh[~small] ** 2, 0.05 * r[~small].abs())  # outside: r² becomes δ |r| (Huber's slope)
    assert huber_weighted(color, x, q, 0.0) is color


def test_relative_intensity_saturates_light_sources():
    # the median maps to 1/2 whatever the scale; a lamp 1000× the median ends near 1, not at 1000× the rest
    target = torch.tensor([[0.1, 0.2, 0.2, 0.3, 200.0]], dtype=torch.float64)
    live, tgt = relative_intensity(target.clone(), target, torch.ones(1, 5, dtype=torch.bool))
    assert torch.allclose(tgt[0, 2], torch.tensor(0.5, dtype=torch.float64))
    assert 0.99 < float(tgt[0, 4]) < 1.0 and torch.equal(live, tgt)
    _, scaled = relative_intensity(target, 7.0 * target, torch.ones(1, 5, dtype=torch.bool))
    assert torch.allclose(scaled, tgt)


def test_soft_lm_update_with_colour_gradcheck():
    x, q, n, w, color = _random_pairs(torch.Generator().manual_seed(1), B=1, N=12)
    T = torch.eye(4, dtype=torch.float64)[None]
    lam = torch.full((1,), 1e-3, dtype=torch.float64)
    opts = GradICPOptions()

    def f(offset, gradient):
        return soft_lm_update(T, x, q, n, w, lam, opts, ColorPairs(gradient, offset, color.weight))[0]

    torch.autograd.gradcheck(f, (color.offset.clone().requires_grad_(), color.gradient.clone().requires_grad_()))


@pytest.mark.parametrize("name", ["icp", "gradicp"])
def test_pointfusion_tracks_with_colour(name):
    from method.fusion.pointfusion import PointFusion

    poses = S.orbit_trajectory(5, dtype=torch.float64)
    frames = S.scene_frames(S.box_room(), poses, 48, 64, dtype=torch.float64)
    slam = PointFusion(odom=name, odom_options={"color_weight": 0.033, "downsample": 1})
    _, est = slam(frames)
    err = (se3_inverse(poses) @ est[0])[:, :3, 3].norm(dim=-1)
    assert float(err.max()) < 1e-3, err
    assert slam._odom.options.color_weight == 0.033


def test_colour_term_bad_input():
    with pytest.raises(ValueError, match="association='projective'"):
        make_odometry("icp", color_weight=0.1, association="nn")
    with pytest.raises(ValueError, match="color_weight and color_huber: expected >= 0"):
        make_odometry("icp", color_weight=-1.0)
    T = _looking_down()
    live = _plane_frame(T)
    bare = LiveFrame(live.vertex_map_cam, live.normal_map_cam, live.valid, live.K)
    with pytest.raises(ValueError, match=r"live.intensity \(B, H, W\) and target.intensity \(B, M\) are needed"):
        make_odometry("icp", color_weight=0.1)(bare, OdometryTarget.from_frame(live, T), T)
    with pytest.raises(ValueError, match="intensity"):
        LiveFrame(live.vertex_map_cam, live.normal_map_cam, live.valid, live.K, torch.zeros(1, H, W + 1,
                                                                                            dtype=torch.float64))
