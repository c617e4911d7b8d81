"""method.io.synthetic: exact depth/normals of the analytic scenes, and the step sizes of the jerky path."""

import math

import numpy as np
import pytest
import torch

from method.geometry.projection import unproject_depth
from method.geometry.se3 import se3_inverse, se3_log
from method.io import synthetic as S

F64 = torch.float64


def test_room_depth_is_the_wall_distance():
    # camera at (0, 0, 1.25) looking along +x in the 4 × 3 × 2.5 room: the optical axis meets the wall x = 2
    # at z-depth 2 m; every pixel's point lies on a face of the room (or a box / the sphere) within 1e-9 m
    T = S.look_at((0.0, 0.0, 1.25), (1.0, 0.0, 1.25))[None]
    H, W = 31, 41
    K = S.intrinsics(H, W, dtype=F64)
    depth, n, ok = S.render(S.box_room(), T, K, H, W)
    assert ok.all() and depth[0, 15, 20, 0].item() == pytest.approx(2.0, abs=1e-12)
    p = unproject_depth(depth, K[None])[0].reshape(-1, 3) @ T[0, :3, :3].T + T[0, :3, 3]
    room = torch.tensor([[-2.0, -1.5, 0.0], [2.0, 1.5, 2.5]], dtype=F64)
    on_room = torch.cat([p - room[0], room[1] - p], -1).abs().amin(-1) < 1e-9
    sphere = ((p - torch.tensor([0.2, -0.8, 0.5], dtype=F64)).norm(dim=-1) - 0.35).abs() < 1e-9
    boxes = [torch.tensor(b, dtype=F64).reshape(2, 3) for b in ((0.6, 0.3, 0.0, 1.2, 0.9, 0.7),
                                                                (-1.3, -1.0, 0.0, -0.7, -0.2, 1.1))]
    on_box = torch.zeros_like(on_room)
    for b in boxes:
        inside = ((p >= b[0] - 1e-9) & (p <= b[1] + 1e-9)).all(-1)
        on_box |= inside & (torch.cat([p - b[0], b[1] - p], -1).abs().amin(-1) < 1e-9)
    assert (on_room | sphere | on_box).all()
    # normals: unit, facing the camera (n · ray < 0)
    rays = unproject_depth(torch.ones_like(depth), K[None])
    assert ((n.norm(dim=-1) - 1).abs() < 1e-12).all() and ((n * rays).sum(-1) < 0).all()


def test_scene_frames_colour_and_poses():
    T = S.orbit_trajectory(2, dtype=F64)
    f = S.scene_frames(S.box_room(), T, 12, 16, dtype=F64)
    assert f.shape == (1, 2, 12, 16) and torch.equal(f.poses[0], T)
    assert f.rgb.min() >= 0.1 - 1e-12 and f.rgb.max() <= 0.9 + 1e-12  # 0.5 ± 0.4


@pytest.mark.parametrize("step_deg, step_m", [(2.0, 0.04), (10.0, 0.2)])
def test_jerky_trajectory_steps_are_exact_and_bounded(step_deg, step_m):
    P = S.jerky_trajectory(40, step_deg, step_m, np.random.default_rng(3), dtype=F64)
    rel = se3_inverse(P[:-1]) @ P[1:]
    angle = se3_log(rel)[:, 3:].norm(dim=-1)
    travel = (P[1:, :3, 3] - P[:-1, :3, 3]).norm(dim=-1)
    assert torch.allclose(angle, torch.full_like(angle, math.radians(step_deg)), atol=1e-9)
    assert torch.allclose(travel, torch.full_like(travel, step_m), atol=1e-12)
    # the direction changes every frame (not a smooth path): consecutive translation directions differ
    u = torch.nn.functional.normalize(P[1:, :3, 3] - P[:-1, :3, 3], dim=-1)
    assert ((u[1:] * u[:-1]).sum(-1) < 0.99).all()
    # reverting towards the start keeps the path near it: a random walk of 39 steps would drift ~√39 steps
    off = (P[:, :3, 3] - P[0, :3, 3]).norm(dim=-1)
    assert off.max() < 2.5 * step_m
    again = S.jerky_trajectory(40, step_deg, step_m, np.random.default_rng(3), dtype=F64)
    assert torch.equal(P, again)  # seeded


def test_handheld_trajectory_loops_the_room_with_a_bounded_wobble():
    # 300 frames at 1.2° of yaw: one full turn, back near the start; the wobble (3 × 3 cm per axis at most) keeps
    # every eye within √3 · 3 cm of the ellipse's point and every frame-to-frame motion hand-sized
    n = 300
    P = S.handheld_trajectory(n, np.random.default_rng(5), dtype=F64)
    ref = S.orbit_trajectory(n, step_deg=1.2, dtype=F64)  # the same ellipse without the wobble
    off = (P[:, :3, 3] - ref[:, :3, 3]).norm(dim=-1)
    assert off.max() <= math.sqrt(3) * S.HANDHELD_WOBBLE_M + 1e-9 and off.max() > 0.5 * S.HANDHELD_WOBBLE_M
    rel = se3_inverse(P[:-1]) @ P[1:]
    angle = torch.rad2deg(se3_log(rel)[:, 3:].norm(dim=-1))
    travel = (P[1:, :3, 3] - P[:-1, :3, 3]).norm(dim=-1)
    assert angle.max() < 2.5 and travel.max() < 0.05 and travel.min() > 0.01  # walking pace, never still
    assert (P[-1, :3, 3] - P[0, :3, 3]).norm() < 0.15  # the loop closes (one step short of 360°)
    # rotations stay orthonormal and the poses are seeded
    R = P[:, :3, :3]
    torch.testing.assert_close(R.transpose(1, 2) @ R, torch.eye(3, dtype=F64).expand(n, 3, 3))
    assert torch.equal(P, S.handheld_trajectory(n, np.random.default_rng(5), dtype=F64))
    assert not torch.equal(P, S.handheld_trajectory(n, np.random.default_rng(6), dtype=F64))


class TestSurfaceDistance:
    def test_rendered_points_lie_on_the_surface_and_offsets_are_measured(self):
        # every rendered pixel of box_room is on a surface (distance ~0); moved 3 mm along its normal towards
        # the camera it is 3 mm away, or nearer where another face is closer (at creases and silhouettes)
        T = torch.stack([S.look_at((0.3, 0.2, 1.3), (1.5, 0.6, 0.3)), S.look_at((-0.5, 0.4, 1.6), (0.2, -0.8, 0.5))])
        H, W = 40, 60
        K = S.intrinsics(H, W, dtype=F64)
        depth, n, ok = S.render(S.box_room(), T, K, H, W)
        p_cam = unproject_depth(depth, K.expand(2, 3, 3))
        R, t = T[:, None, None, :3, :3], T[:, None, None, :3, 3]
        p = ((R @ p_cam[..., None])[..., 0] + t)[ok]  # (N, 3) world
        n_w = (R @ n[..., None])[..., 0][ok]
        assert S.surface_distance(S.box_room(), p).max() < 1e-9
        d = S.surface_distance(S.box_room(), p + 0.003 * n_w)
        assert d.max() < 0.003 + 1e-12 and ((d - 0.003).abs() < 1e-9).float().mean() > 0.95

    def test_against_dense_surface_samples(self):
        # a naive reference: the nearest of dense samples (1 mm grid) on the sphere and a box's faces
        g = torch.Generator().manual_seed(0)
        box = S.Primitive("box", (0.0, 0.0, 0.0, 0.2, 0.1, 0.3))
        sphere = S.Primitive("sphere", (0.5, 0.0, 0.0, 0.1))
        u = torch.linspace(0, 1, 101, dtype=F64)
        a, b = torch.meshgrid(u, u, indexing="ij")
        a, b = a.reshape(-1), b.reshape(-1)
        faces = []
        for ax in range(3):
            i, j = [k for k in range(3) if k != ax]
            for side in (0.0, 1.0):
                f = torch.zeros(len(a), 3, dtype=F64)
                f[:, ax], f[:, i], f[:, j] = side, a, b
                faces.append(f * torch.tensor([0.2, 0.1, 0.3], dtype=F64))
        th, ph = torch.meshgrid(torch.linspace(0, math.pi, 400, dtype=F64), torch.linspace(0, 2 * math.pi, 800,
                                                                                             dtype=F64), indexing="ij")
        sph = torch.stack([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()], -1).reshape(-1, 3) * 0.1
        samples = torch.cat(faces + [sph + torch.tensor([0.5, 0.0, 0.0], dtype=F64)])
        q = torch.rand(300, 3, generator=g, dtype=F64) * torch.tensor([0.8, 0.4, 0.5], dtype=F64) - torch.tensor(
            [0.1, 0.15, 0.1], dtype=F64)
        ref = torch.cdist(q, samples).amin(-1)
        d = S.surface_distance([box, sphere], q)
        assert (d <= ref + 1e-12).all() and (ref - d).max() < 0.002  # samples ≤ ~1.4 mm apart

    def test_plane_and_bad_kind(self):
        d = S.surface_distance(S.single_plane(), torch.tensor([[1.0, 2.0, -0.25]], dtype=F64))
        assert d.tolist() == [0.25]
        with pytest.raises(ValueError, match="unknown primitive kind 'cone'"):
            S.surface_distance([S.Primitive("cone", (0.0,))], torch.zeros(1, 3, dtype=F64))
