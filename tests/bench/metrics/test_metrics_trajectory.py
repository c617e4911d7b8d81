"""ATE/RPE: analytic cases (rigid/similarity transforms, known offsets) and a naive reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from bench.metrics.trajectory import ate_rmse, rotation_angle_deg, rpe, rpe_rmse, umeyama_alignment


def _trajectory(n: int, rng: np.random.Generator) -> np.ndarray:
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.from_rotvec(rng.normal(scale=0.5, size=(n, 3))).as_matrix()
    T[:, :3, 3] = np.cumsum(rng.normal(scale=0.3, size=(n, 3)), 0)
    return T


def _rigid(rng, scale=1.0) -> np.ndarray:
    S = np.eye(4)
    S[:3, :3] = scale * Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    S[:3, 3] = rng.normal(size=3) * 3
    return S


class TestATE:
    def test_rigid_transform_gives_zero(self):
        rng = np.random.default_rng(0)
        gt = _trajectory(12, rng)
        est = _rigid(rng) @ gt
        assert ate_rmse(torch.from_numpy(est), torch.from_numpy(gt)) < 1e-9

    def test_similarity_needs_sim3(self):
        rng = np.random.default_rng(1)
        gt = _trajectory(10, rng)
        S = _rigid(rng)
        est = gt.copy()
        est[:, :3, 3] = 0.5 * est[:, :3, 3] @ S[:3, :3].T + S[:3, 3]  # positions scaled by 0.5, moved
        assert ate_rmse(est, gt, sim3=True) < 1e-9
        assert ate_rmse(est, gt) > 1e-2

    def test_known_offset_unalignable(self):
        # gt on the x axis at x = 0..3; est offset by y = (d, −d, −d, d): zero mean and
        # Σ x_centred·y = d(−1.5 + 0.5 − 0.5 + 1.5) = 0, so no rotation or translation reduces it,
        # and every point stays d away: ATE = d.
        gt = np.tile(np.eye(4), (4, 1, 1))
        gt[:, 0, 3] = [0.0, 1.0, 2.0, 3.0]
        est = gt.copy()
        d = 0.1
        est[:, 1, 3] = [d, -d, -d, d]  # symmetric about the line's centre and its mirror
        assert ate_rmse(est, gt) == pytest.approx(d, abs=1e-9)

    def test_umeyama_recovers_transform(self):
        rng = np.random.default_rng(2)
        src = rng.normal(size=(20, 3))
        R = Rotation.random(random_state=3).as_matrix()
        dst = 2.5 * src @ R.T + np.array([1.0, -2.0, 0.5])
        a = umeyama_alignment(src, dst, with_scale=True)
        assert np.allclose(a.R, R, atol=1e-10) and a.scale == pytest.approx(2.5) and np.allclose(a.t, [1, -2, 0.5])
        assert np.linalg.det(umeyama_alignment(src, -src).R) == pytest.approx(1.0)  # reflection refused

    def test_matches_naive_numerical_minimum(self):
        # Naive reference: the RMSE minimised over rigid transforms (rotation vector, translation) by a generic
        # optimiser from several starts; ours equals that minimum, and the residual of its own alignment.
        from scipy.optimize import minimize

        rng = np.random.default_rng(4)
        gt = _trajectory(8, rng)
        est = _trajectory(8, rng)
        ours = ate_rmse(est, gt)
        a = umeyama_alignment(est[:, :3, 3], gt[:, :3, 3])
        loop = math.sqrt(sum(np.sum((gt[i, :3, 3] - (a.R @ est[i, :3, 3] + a.t)) ** 2) for i in range(8)) / 8)
        assert ours == pytest.approx(loop, rel=1e-12)

        def rmse(x):
            p = est[:, :3, 3] @ Rotation.from_rotvec(x[:3]).as_matrix().T + x[3:]
            return math.sqrt(((p - gt[:, :3, 3]) ** 2).sum(1).mean())

        best = min(minimize(rmse, np.concatenate([Rotation.random(random_state=s).as_rotvec(), np.zeros(3)]),
                            method="Nelder-Mead", options=dict(xatol=1e-10, fatol=1e-12, maxiter=20000)).fun
                   for s in range(6))
        assert best >= ours - 1e-9 and best == pytest.approx(ours, rel=1e-6)

    def test_rejects_bad_input(self):
        T = np.tile(np.eye(4), (3, 1, 1))
        with pytest.raises(ValueError, match="T_est: expected as many poses as T_gt"):
            ate_rmse(T[:2], T)
        with pytest.raises(ValueError, match=r"T_gt: expected shape \(N, 4, 4\)"):
            ate_rmse(T, T[:, :3])
        bad = T.copy()
        bad[0, :3, :3] *= 2
        with pytest.raises(ValueError, match="T_est: expected rigid 4×4 transforms"):
            ate_rmse(bad, T)
        bad = T.copy()
        bad[1, 0, 3] = np.nan
        with pytest.raises(ValueError, match="T_gt: expected finite poses"):
            ate_rmse(T, bad)
        with pytest.raises(ValueError, match="at least one pose"):
            ate_rmse(T[:0], T[:0])


class TestRPE:
    def test_identical_and_rigidly_moved_are_zero(self):
        rng = np.random.default_rng(5)
        gt = _trajectory(6, rng)
        e = rpe(_rigid(rng) @ gt, gt)  # a global transform leaves relative motions unchanged
        assert e.trans_m.shape == (5,) and e.trans_m.max() < 1e-9 and e.rot_deg.max() < 1e-6

    def test_known_drift(self):
        # est moves 1.1 m per frame along x where gt moves 1 m, and yaws 2° per frame more:
        # each relative error is (translation 0.1 m rotated, rotation 2°).
        n = 5
        gt = np.tile(np.eye(4), (n, 1, 1))
        gt[:, 0, 3] = np.arange(n)
        est = np.tile(np.eye(4), (n, 1, 1))
        for i in range(n):
            est[i, :3, :3] = Rotation.from_euler("z", 2 * i, degrees=True).as_matrix()
        for i in range(1, n):  # body-frame step of 1.1 m along x
            est[i, :3, 3] = est[i - 1, :3, 3] + est[i - 1, :3, :3] @ [1.1, 0, 0]
        e = rpe(est, gt)
        assert np.allclose(e.trans_m, 0.1, atol=1e-12) and np.allclose(e.rot_deg, 2.0, atol=1e-9)
        # delta = 2: est moves 1.1 along x, turns 2°, moves 1.1 along the turned x; gt moves (2, 0).
        a = math.radians(2)
        want_t = math.hypot(1.1 + 1.1 * math.cos(a) - 2, 1.1 * math.sin(a))
        t, r = rpe_rmse(est, gt, delta=2)
        assert t == pytest.approx(want_t, abs=1e-12) and r == pytest.approx(4.0, abs=1e-9)

    def test_rotation_angle_small_and_large(self):
        for deg in (1e-7, 0.5, 90.0, 179.9999):
            R = Rotation.from_rotvec([0, 0, math.radians(deg)]).as_matrix()
            assert rotation_angle_deg(R) == pytest.approx(deg, rel=1e-7)

    def test_rejects_bad_delta(self):
        T = np.tile(np.eye(4), (3, 1, 1))
        with pytest.raises(ValueError, match="delta: expected 1 <= delta < N = 3"):
            rpe(T, T, delta=3)
