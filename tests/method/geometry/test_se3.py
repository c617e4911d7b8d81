"""SE(3) exp/log/transform: analytic values, matrix_exp reference, round trips, branch points, gradcheck."""

from __future__ import annotations

import math

import pytest
import torch

from method.geometry.se3 import (
    LOG_SMALL_SIN_SQ,
    NEAR_PI_COS,
    SMALL_ANGLE_SQ,
    hat,
    se3_exp,
    se3_inverse,
    se3_log,
    transform_points,
)


def _twist_matrix(xi: torch.Tensor) -> torch.Tensor:
    """The 4×4 Lie-algebra matrix of xi, for torch.linalg.matrix_exp (an independent reference)."""
    m = torch.zeros(*xi.shape[:-1], 4, 4, dtype=xi.dtype)
    m[..., :3, :3] = hat(xi[..., 3:])
    m[..., :3, 3] = xi[..., :3]
    return m


def _random_twists(n: int, angle: float, gen: torch.Generator, dtype=torch.float64) -> torch.Tensor:
    xi = torch.randn(n, 6, generator=gen, dtype=dtype)
    xi[:, 3:] = torch.nn.functional.normalize(xi[:, 3:], dim=-1) * angle
    return xi


def _assert_close(a, b, atol, what):
    err = (a - b).abs()
    idx = int(err.argmax())
    assert err.max() <= atol, f"{what}: max |diff| {err.max().item():.3e} at flat index {idx} (atol {atol:g})"


# Angles at and around every branch point of se3.py.
ANGLES = [0.0, 1e-12, 1e-7, 1e-4, 1e-3, math.sqrt(SMALL_ANGLE_SQ[torch.float64]) * 0.999,
          math.sqrt(SMALL_ANGLE_SQ[torch.float64]) * 1.001, math.sqrt(SMALL_ANGLE_SQ[torch.float32]) * 0.999,
          math.sqrt(SMALL_ANGLE_SQ[torch.float32]) * 1.001, 0.7, 2.0, math.acos(NEAR_PI_COS) - 1e-6,
          math.acos(NEAR_PI_COS) + 1e-6, math.pi - 1e-3, math.pi - 1e-7]


class TestSe3Exp:
    @pytest.mark.parametrize("batch", [(), (1,), (5,), (2, 3)])
    def test_smoke_batch(self, batch, device, dtype):
        xi = torch.randn(*batch, 6, device=device, dtype=dtype)
        T = se3_exp(xi)
        assert T.shape == (*batch, 4, 4) and T.dtype == dtype and T.device == xi.device
        R = T[..., :3, :3]
        eye = torch.eye(3, device=device, dtype=dtype).expand(R.shape)
        tol = 1e-5 if dtype == torch.float32 else 1e-12
        _assert_close(R @ R.transpose(-1, -2), eye, tol, "R Rᵀ = I")

    def test_analytic_quarter_turn_about_z(self):
        # ω = (0, 0, π/2), v = 0: R maps x → y; translation zero.
        xi = torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2], dtype=torch.float64)
        T = se3_exp(xi)
        expected = torch.tensor([[0.0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=torch.float64)
        _assert_close(T, expected, 1e-15, "quarter turn")

    def test_analytic_screw(self):
        # Rotation π about z with v = (0, 0, h): a pure screw, t = (0, 0, h) (V v = v along the axis).
        xi = torch.tensor([0.0, 0.0, 0.25, 0.0, 0.0, math.pi], dtype=torch.float64)
        _assert_close(se3_exp(xi)[:3, 3], torch.tensor([0.0, 0.0, 0.25], dtype=torch.float64), 1e-15, "screw t")

    @pytest.mark.parametrize("angle", ANGLES)
    @pytest.mark.parametrize("dtype_", [torch.float32, torch.float64])
    def test_matches_matrix_exp(self, angle, dtype_):
        gen = torch.Generator().manual_seed(1)
        xi = _random_twists(64, angle, gen)
        ref = torch.linalg.matrix_exp(_twist_matrix(xi))
        tol = 1e-6 if dtype_ == torch.float32 else 1e-13
        _assert_close(se3_exp(xi.to(dtype_)).double(), ref, tol, f"exp at θ={angle}")

    def test_identity(self, device, dtype):
        T = se3_exp(torch.zeros(6, device=device, dtype=dtype))
        assert torch.equal(T, torch.eye(4, device=device, dtype=dtype))


class TestSe3Log:
    @pytest.mark.parametrize("angle", ANGLES)
    def test_round_trip_float64(self, angle):
        gen = torch.Generator().manual_seed(2)
        xi = _random_twists(64, angle, gen)
        _assert_close(se3_log(se3_exp(xi)), xi, 1e-9, f"log∘exp at θ={angle}")
        T = se3_exp(xi)
        _assert_close(se3_exp(se3_log(T)), T, 1e-12, f"exp∘log at θ={angle}")

    @pytest.mark.parametrize("angle", ANGLES)
    def test_round_trip_float32(self, angle):
        gen = torch.Generator().manual_seed(3)
        xi = _random_twists(64, angle, gen)
        T32 = torch.linalg.matrix_exp(_twist_matrix(xi)).float()
        # Near π the axis is read from a rank-1 matrix: error grows like eps/sqrt(1 - cos θ)-ish; 2e-4 rad.
        _assert_close(se3_exp(se3_log(T32)).double(), T32.double(), 2e-5 if angle < 3.0 else 2e-4, "exp∘log fp32")

    def test_exactly_pi(self):
        # R = diag(1, -1, -1): a half turn about x; log must give ω = ±π x and exp(log) = T.
        T = torch.eye(4, dtype=torch.float64)
        T[1, 1] = T[2, 2] = -1.0
        T[:3, 3] = torch.tensor([0.3, 0.1, -0.2], dtype=torch.float64)
        xi = se3_log(T)
        assert torch.isfinite(xi).all()
        _assert_close(xi[3:].abs(), torch.tensor([math.pi, 0, 0], dtype=torch.float64), 1e-12, "ω at π")
        _assert_close(se3_exp(xi), T, 1e-12, "exp(log) at π")

    def test_identity_is_zero(self, device, dtype):
        xi = se3_log(torch.eye(4, device=device, dtype=dtype).expand(3, 4, 4))
        assert torch.equal(xi, torch.zeros(3, 6, device=device, dtype=dtype))


class TestGradients:
    @pytest.mark.parametrize("angle", [0.0, 1e-8, 0.02, 0.05, 0.5, 2.0])
    def test_gradcheck_exp(self, angle):
        gen = torch.Generator().manual_seed(4)
        xi = _random_twists(3, angle, gen).requires_grad_(True)
        assert torch.autograd.gradcheck(se3_exp, (xi,), eps=1e-7, atol=1e-6)

    @pytest.mark.parametrize("angle", [1e-8, 0.02, 0.05, 0.5, 2.0, 2.8])
    def test_gradcheck_log(self, angle):
        # gradcheck perturbs all 16 entries; feed an exact rotation through exp so that log is smooth.
        gen = torch.Generator().manual_seed(5)
        xi = _random_twists(3, angle, gen).requires_grad_(True)
        assert torch.autograd.gradcheck(lambda x: se3_log(se3_exp(x)), (xi,), eps=1e-7, atol=1e-6)

    def test_grad_at_identity_is_exact(self):
        # d exp(xi) / d xi at 0 are the generators: d T / d v_i = e_i in the last column, d R / d ω = hat(e_i).
        xi = torch.zeros(6, dtype=torch.float64, requires_grad=True)
        jac = torch.autograd.functional.jacobian(se3_exp, xi)  # (4, 4, 6)
        for i in range(6):
            e = torch.zeros(6, dtype=torch.float64)
            e[i] = 1.0
            _assert_close(jac[..., i], _twist_matrix(e), 1e-15, f"generator {i}")
        gl = torch.autograd.functional.jacobian(lambda x: se3_log(se3_exp(x)), xi)
        _assert_close(gl, torch.eye(6, dtype=torch.float64), 1e-15, "d log∘exp at 0")

    def test_log_series_threshold_is_continuous(self):
        # Just below/above LOG_SMALL_SIN_SQ the two branches agree to round-off.
        s = math.sqrt(LOG_SMALL_SIN_SQ)
        xi = torch.tensor([[0, 0, 0, 0, 0, math.asin(s) * f] for f in (0.9999, 1.0001)], dtype=torch.float64)
        _assert_close(se3_log(se3_exp(xi)), xi, 1e-17, "series/closed form")


class TestTransforms:
    def test_transform_points_matches_homogeneous(self, device, dtype):
        T = se3_exp(torch.randn(2, 6, device=device, dtype=dtype))
        p = torch.randn(2, 7, 3, device=device, dtype=dtype)
        ph = torch.cat([p, torch.ones_like(p[..., :1])], -1)
        ref = (ph @ T.transpose(-1, -2))[..., :3]
        tol = 1e-5 if dtype == torch.float32 else 1e-12
        _assert_close(transform_points(T, p), ref, tol, "transform_points")

    def test_inverse_and_composition(self):
        gen = torch.Generator().manual_seed(6)
        a, b = se3_exp(_random_twists(4, 1.0, gen)), se3_exp(_random_twists(4, 2.5, gen))
        eye = torch.eye(4, dtype=torch.float64).expand(4, 4, 4)
        _assert_close(se3_inverse(a) @ a, eye, 1e-14, "T⁻¹ T")
        _assert_close(se3_inverse(a @ b), se3_inverse(b) @ se3_inverse(a), 1e-14, "(ab)⁻¹")
        _assert_close(se3_inverse(a), torch.linalg.inv(a), 1e-13, "vs linalg.inv")

    def test_bad_shape_names_argument(self):
        with pytest.raises(ValueError, match="xi: expected shape"):
            se3_exp(torch.zeros(3, 5))
        with pytest.raises(ValueError, match="points: expected shape"):
            transform_points(torch.eye(4), torch.zeros(4, 2))
