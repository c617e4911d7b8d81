"""method.geometry.vertex_normal: analytic planes and spheres, masks, gradients."""

import torch

from method.geometry.projection import pixel_rays
from method.geometry.vertex_normal import normal_map, vertex_map
from method.io import synthetic as S

K = torch.tensor([[[60.0, 0.0, 9.5], [0.0, 60.0, 7.5], [0.0, 0.0, 1.0]]], dtype=torch.float64)
H, W = 16, 20


def plane_depth(n, d0):
    """z-depth (1, H, W, 1) of the plane n·p = d0 (camera frame = world frame), by the analytic ray caster."""
    depth, _, hit = S.render([S.Primitive("plane", (*n.tolist(), d0))], torch.eye(4, dtype=torch.float64)[None], K,
                             H, W)
    assert hit.all()
    return depth


def test_plane_normals_exact():
    n = torch.tensor([0.3, -0.2, -1.0], dtype=torch.float64)
    n = n / n.norm()  # faces the camera (n_z < 0)
    depth = plane_depth(n, -2.0)
    V = vertex_map(depth, K)
    N, ok = normal_map(V, depth[..., 0] > 0, max_bend_deg=1.0)  # planes have collinear differences
    assert ok[0, 1:-1, 1:-1].all() and not ok[0, 0].any() and not ok[0, :, -1].any()
    assert (N[ok] - n).abs().max() < 1e-12
    assert ((V[ok] * N[ok]).sum(-1) < 0).all()  # faces the camera


def test_sphere_normals_second_order():
    # sphere of radius 1 centred at (0, 0, 3): central differences are O(h²) accurate
    r = pixel_rays(K, H, W)[0]
    rn = r / r.norm(dim=-1, keepdim=True)
    c = torch.tensor([0.0, 0.0, 3.0], dtype=torch.float64)
    b = rn @ c
    disc = b**2 - (c @ c - 1.0)
    hit = disc > 0
    t = torch.where(hit, b - disc.clamp_min(0).sqrt(), torch.zeros_like(b))
    depth = (t * rn[..., 2])[None, ..., None]
    V = vertex_map(depth, K)
    N, ok = normal_map(V, depth[..., 0] > 0)
    truth = (V - c) / (V - c).norm(dim=-1, keepdim=True)
    ang = torch.rad2deg(torch.acos((N[ok] * truth[ok]).sum(-1).clamp(-1, 1)))
    assert ok.sum() > 50 and ang.max() < 1.0


def test_holes_and_discontinuities_masked():
    depth = torch.full((1, H, W, 1), 2.0, dtype=torch.float64)
    depth[0, 5, 5] = 0.0  # hole: itself and its 4-neighbours lose their normal
    depth[0, :, 14:] = 3.0  # 50 % jump: columns 13 and 14 straddle a discontinuity
    N, ok = normal_map(vertex_map(depth, K), depth[..., 0] > 0)
    for v, u in [(5, 5), (4, 5), (6, 5), (5, 4), (5, 6)]:
        assert not ok[0, v, u] and (N[0, v, u] == 0).all()
    assert ok[0, 4, 4] and ok[0, 7, 7]
    assert not ok[0, 3:12, 13].any() and not ok[0, 3:12, 14].any() and ok[0, 3:12, 15].all()
    # a 4 % step stays below the default 5 % threshold
    depth2 = torch.full((1, H, W, 1), 2.0, dtype=torch.float64)
    depth2[0, :, 10:] = 2.08
    assert normal_map(vertex_map(depth2, K), depth2[..., 0] > 0)[1][0, 3:12, 9].all()


def test_crease_masked_with_max_bend():
    # two planes meeting at 90° along the column u = 10 (z = 2 − x for x > 0: a V-shaped crease)
    r = pixel_rays(K, H, W)
    t_flat = 2.0 / r[..., 2]
    t_slope = 2.0 / (r[..., 2] + r[..., 0])
    depth = torch.where(r[..., 0] > 0, t_slope, t_flat)[..., None]
    V = vertex_map(depth, K)
    _, ok_plain = normal_map(V, depth[..., 0] > 0)
    _, ok_crease = normal_map(V, depth[..., 0] > 0, max_bend_deg=10.0)
    assert ok_plain[0, 3:12, 9:11].all()  # no depth jump there: only the bend test can catch it
    assert not ok_crease[0, 3:12, 9:11].any() and ok_crease[0, 3:12, 5].all() and ok_crease[0, 3:12, 14].all()


def test_gradcheck_normals():
    n = torch.tensor([0.1, 0.2, -1.0], dtype=torch.float64)
    depth = plane_depth(n / n.norm(), -1.5)[:, :5, :6] + 0.01 * torch.rand(1, 5, 6, 1, dtype=torch.float64)
    Ks = K.clone()
    valid = depth[..., 0] > 0

    def f(d, k):
        return normal_map(vertex_map(d, k), valid)[0]

    assert torch.autograd.gradcheck(f, (depth.requires_grad_(), Ks.requires_grad_()))


def test_degenerate_stencil_is_invalid_with_finite_gradients():
    # all neighbours at one point: |dx × dy|² = 0 < NORMAL_EPS → invalid, zero normal, no NaN in backward
    V = torch.ones(1, 5, 5, 3, dtype=torch.float64, requires_grad=True)
    N, ok = normal_map(V, torch.ones(1, 5, 5, dtype=torch.bool))
    assert not ok.any() and (N == 0).all()
    N.sum().backward()
    assert torch.isfinite(V.grad).all()


class TestOneSided:
    """normal_map(one_sided=True): one-sided differences where only one neighbour along an axis counts."""

    def test_plane_exact_everywhere_borders_included(self):
        n = torch.tensor([0.3, -0.2, -1.0], dtype=torch.float64)
        n = n / n.norm()
        depth = plane_depth(n, -2.0)
        V = vertex_map(depth, K)
        N, ok = normal_map(V, depth[..., 0] > 0, one_sided=True, max_bend_deg=1.0)
        assert ok.all()  # corners too: one neighbour per axis is enough
        assert (N[ok] - n).abs().max() < 1e-12

    def test_equals_central_differences_where_both_neighbours_count(self):
        g = torch.Generator().manual_seed(3)
        depth = 2.0 + 0.05 * torch.rand(1, H, W, 1, generator=g, dtype=torch.float64)
        depth[0, 5, 5] = 0.0
        depth[0, :, 14:] += 1.0
        V = vertex_map(depth, K)
        N0, ok0 = normal_map(V, depth[..., 0] > 0)
        N1, ok1 = normal_map(V, depth[..., 0] > 0, one_sided=True)
        assert (ok1 | ~ok0).all() and ok1.sum() > ok0.sum()  # a superset
        assert torch.equal(N1[ok0], N0[ok0])

    def test_each_side_of_a_depth_jump_keeps_its_own_plane(self):
        # two fronto-parallel planes at 2 m and 3 m split at column 14: central differences mask columns 13
        # and 14; one-sided ones give both columns the exact normal (0, 0, −1) of their own plane
        depth = torch.full((1, H, W, 1), 2.0, dtype=torch.float64)
        depth[0, :, 14:] = 3.0
        depth[0, 5, 5] = 0.0  # a hole: its neighbours keep a normal, the hole itself does not
        N, ok = normal_map(vertex_map(depth, K), depth[..., 0] > 0, one_sided=True)
        assert ok[0, :, 13].all() and ok[0, :, 14].all() and not ok[0, 5, 5] and ok[0, 4, 5] and ok[0, 5, 4]
        torch.testing.assert_close(N[ok], torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand_as(N[ok]))

    def test_isolated_pixel_stays_invalid(self):
        depth = torch.zeros(1, 5, 5, 1, dtype=torch.float64)
        depth[0, 2, 2] = 1.0
        depth[0, 2, 3] = 1.0  # a neighbour along u only: no difference along v
        _, ok = normal_map(vertex_map(depth, K), depth[..., 0] > 0, one_sided=True)
        assert not ok.any()

    def test_gradcheck_at_the_border(self):
        n = torch.tensor([0.1, 0.2, -1.0], dtype=torch.float64)
        depth = plane_depth(n / n.norm(), -1.5)[:, :4, :5] + 0.01 * torch.rand(1, 4, 5, 1, dtype=torch.float64)
        valid = depth[..., 0] > 0

        def f(d):
            return normal_map(vertex_map(d, K), valid, one_sided=True)[0]

        assert torch.autograd.gradcheck(f, (depth.requires_grad_(),))


def test_images_without_interior_have_no_normals():
    for h, w in ((2, 5), (5, 2), (1, 1)):
        V = torch.ones(1, h, w, 3, dtype=torch.float64)
        N, ok = normal_map(V, torch.ones(1, h, w, dtype=torch.bool))
        assert N.shape == (1, h, w, 3) and ok.shape == (1, h, w) and not ok.any() and (N == 0).all()
