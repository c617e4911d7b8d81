"""Losses: zero iff equal, disentangled gradients, absent maps, L_IR's closed form and its gap to E[L_DR]."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import method
from method.material import numerics as nm
from method.material.estimators import monte_carlo_expectation
from method.material.lightview import sample_flat_lightview, sample_point_lightview
from method.material.losses import (
    disentangled_reflection_loss,
    disentangled_rendering_loss,
    integrated_reflection_loss,
    integrated_rendering_loss,
    map_l1_loss,
    reflection_loss,
    rendering_loss,
)
from method.material.render_flat import render_flat
from method.material.render_points import render_points

KEYS = ("normal", "diffuse", "roughness", "specular")
FLAT_LOSSES = (map_l1_loss, rendering_loss, disentangled_rendering_loss, integrated_rendering_loss)
POINT_LOSSES = (reflection_loss, disentangled_reflection_loss, integrated_reflection_loss)
SAMPLED = (rendering_loss, disentangled_rendering_loss, reflection_loss, disentangled_reflection_loss)


def make_maps(seed: int, B=2, H=6, W=5, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    n = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).view(1, 3, 1, 1) + 0.3 * torch.randn(
        B, 3, H, W, generator=g, dtype=torch.float64)
    maps = {
        "normal": torch.nn.functional.normalize(n, dim=1),
        "diffuse": torch.rand(B, 3, H, W, generator=g, dtype=torch.float64),
        "roughness": 0.15 + 0.8 * torch.rand(B, 1, H, W, generator=g, dtype=torch.float64),
        "specular": 0.02 + 0.9 * torch.rand(B, 3, H, W, generator=g, dtype=torch.float64),
    }
    return {k: v.to(dtype) for k, v in maps.items()}


def make_points(seed: int, B=2, N=50, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    normals = torch.nn.functional.normalize(torch.randn(B, N, 3, generator=g, dtype=torch.float64), dim=-1)
    vals = {"diffuse": torch.rand(B, N, 3, generator=g, dtype=torch.float64),
            "roughness": 0.15 + 0.8 * torch.rand(B, N, 1, generator=g, dtype=torch.float64),
            "specular": 0.02 + 0.9 * torch.rand(B, N, 3, generator=g, dtype=torch.float64)}
    return normals.to(dtype), {k: v.to(dtype) for k, v in vals.items()}


def call(fn, pred, target, normals=None, seed=0, **kw):
    if fn in SAMPLED:
        kw["generator"] = torch.Generator().manual_seed(seed)
    if fn in POINT_LOSSES:
        return fn(pred, target, normals, **kw)
    return fn(pred, target, **kw)


# ------------------------------------------------------------------ zero iff equal
@pytest.mark.parametrize("fn", FLAT_LOSSES, ids=lambda f: f.__name__)
def test_flat_loss_zero_when_equal_positive_otherwise(fn, dtype):
    target = make_maps(0, dtype=dtype)
    assert call(fn, {k: v.clone() for k, v in target.items()}, target).item() == 0.0
    other = make_maps(1, dtype=dtype)
    for k in KEYS:
        pred = {**target, k: other[k]}
        assert call(fn, pred, target).item() > 0, k


@pytest.mark.parametrize("fn", POINT_LOSSES, ids=lambda f: f.__name__)
def test_point_loss_zero_when_equal_positive_otherwise(fn, dtype):
    normals, target = make_points(0, dtype=dtype)
    assert call(fn, {k: v.clone() for k, v in target.items()}, target, normals).item() == 0.0
    _, other = make_points(1, dtype=dtype)
    for k in target:
        assert call(fn, {**target, k: other[k]}, target, normals).item() > 0, k


# ------------------------------------------------------------------ disentangled gradients
@pytest.mark.parametrize("wrong", KEYS)
def test_disentangled_gradient_reaches_only_the_wrong_map(wrong):
    target = make_maps(0)
    pred = {k: v.clone().requires_grad_() for k, v in target.items()}
    with torch.no_grad():
        pred[wrong].copy_(make_maps(1)[wrong])
    disentangled_rendering_loss(pred, target, generator=torch.Generator().manual_seed(0)).backward()
    for k in KEYS:
        if k == wrong:
            assert pred[k].grad.abs().sum() > 0
        else:
            assert torch.equal(pred[k].grad, torch.zeros_like(pred[k])), k  # exactly zero
    # the entangled L_R sends gradient into every map (the thesis's point, §4.3)
    pred2 = {k: v.detach().clone().requires_grad_() for k, v in pred.items()}
    rendering_loss(pred2, target, generator=torch.Generator().manual_seed(0)).backward()
    assert all(pred2[k].grad.abs().sum() > 0 for k in ("diffuse", "roughness", "specular"))


@pytest.mark.parametrize("wrong", ("diffuse", "roughness", "specular"))
def test_disentangled_reflection_gradient_reaches_only_the_wrong_value(wrong):
    normals, target = make_points(0)
    _, other = make_points(1)
    pred = {k: (other[k] if k == wrong else v).clone().requires_grad_() for k, v in target.items()}
    disentangled_reflection_loss(pred, target, normals, generator=torch.Generator().manual_seed(0)).backward()
    for k in pred:
        assert (pred[k].grad.abs().sum() > 0) == (k == wrong), k
        if k != wrong:
            assert torch.equal(pred[k].grad, torch.zeros_like(pred[k]))


# ------------------------------------------------------------------ against naive implementations
def _log_l1(a, b):
    return (torch.log(a + 0.01) - torch.log(b + 0.01)).abs().mean()


def test_rendering_losses_match_naive_renders(dtype):
    target, pred = make_maps(0, dtype=dtype), make_maps(1, dtype=dtype)
    B, _, H, W = target["normal"].shape
    for scheme in ("published", "hemisphere"):
        lv = sample_flat_lightview(B, H, W, 9, torch.Generator().manual_seed(7), scheme=scheme, dtype=dtype)
        gt = render_flat(target, lv)
        want_r = _log_l1(render_flat(pred, lv), gt)
        # eq. 5: each term renders one predicted map with the ground truth for the rest
        want_dr = sum(_log_l1(render_flat({**target, k: pred[k]}, lv), gt) for k in KEYS)
        g = lambda: torch.Generator().manual_seed(7)  # noqa: E731
        tol = dict(rtol=1e-5, atol=1e-6) if dtype == torch.float32 else dict(rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(rendering_loss(pred, target, 9, g(), scheme=scheme), want_r, **tol)
        torch.testing.assert_close(disentangled_rendering_loss(pred, target, 9, g(), scheme=scheme), want_dr, **tol)


def test_reflection_losses_match_naive_renders_and_ignore_masked_points():
    normals, target = make_points(0, dtype=torch.float64)
    _, pred = make_points(1, dtype=torch.float64)
    lv = sample_point_lightview(normals, 6, torch.Generator().manual_seed(3))
    gt = render_points(normals, target["diffuse"], target["roughness"], target["specular"], lv)

    def term(p):
        return (torch.log(render_points(normals, p["diffuse"], p["roughness"], p["specular"], lv) + 0.01)
                - torch.log(gt + 0.01)).abs().mean()

    g = lambda: torch.Generator().manual_seed(3)  # noqa: E731
    torch.testing.assert_close(reflection_loss(pred, target, normals, 6, g()), term(pred))
    torch.testing.assert_close(disentangled_reflection_loss(pred, target, normals, 6, g()),
                               sum(term({**target, k: pred[k]}) for k in target))
    # masked points do not count: changing them leaves every loss unchanged
    mask = torch.rand(normals.shape[:2], generator=torch.Generator().manual_seed(0)) > 0.3
    garbage = {k: torch.where(mask[..., None], v, torch.rand_like(v)) for k, v in pred.items()}
    for fn in POINT_LOSSES:
        a = call(fn, pred, target, normals, seed=3, mask=mask)
        b = call(fn, garbage, target, normals, seed=3, mask=mask)
        torch.testing.assert_close(a, b)


def test_map_l1_and_integrated_terms_by_hand():
    target, pred = make_maps(0, dtype=torch.float64), make_maps(1, dtype=torch.float64)
    l1 = sum((pred[k] - target[k]).abs().mean() for k in KEYS)
    torch.testing.assert_close(map_l1_loss(pred, target), l1)
    R, Rh = pred["roughness"], target["roughness"]
    S, Sh = pred["specular"], target["specular"]
    want = ((pred["normal"] - target["normal"]).abs().mean()
            + (pred["diffuse"] - target["diffuse"]).abs().mean() / math.pi
            + (2 * (1 / Rh**2 - 1 / R**2).abs() + 2 / 3 * (Rh**4 - R**4).abs()).mean()
            + (S.log() - Sh.log()).abs().mean())
    torch.testing.assert_close(integrated_rendering_loss(pred, target), want)


# ------------------------------------------------------------------ absent maps
def test_absent_target_map_drops_its_term_and_gets_no_gradient():
    target, other = make_maps(0), make_maps(1)
    partial = {k: v for k, v in target.items() if k != "specular"}
    pred = {k: other[k].clone().requires_grad_() for k in KEYS}
    for fn in FLAT_LOSSES:
        for p in pred.values():
            p.grad = None
        call(fn, pred, partial).backward()
        assert pred["specular"].grad is None or torch.equal(pred["specular"].grad, torch.zeros(2, 3, 6, 5)), fn
    # L1 / L_IR: the remaining terms are exactly those of the full loss minus the specular term
    full = integrated_rendering_loss(other, target)
    spec = (torch.log(other["specular"]) - torch.log(target["specular"])).abs().mean()
    torch.testing.assert_close(integrated_rendering_loss(other, partial), full - spec)
    # L_DR: a target without specular renders with the prediction's specular in both renders
    g = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    shared = {**target, "specular": other["specular"]}
    want = sum(disentangled_rendering_loss({**shared, k: other[k]}, shared, generator=g()) for k in partial)
    torch.testing.assert_close(disentangled_rendering_loss(other, partial, generator=g()), want)


def test_missing_maps_raise_named_errors():
    target = make_maps(0)
    with pytest.raises(ValueError, match="pred: missing 'roughness'"):
        rendering_loss({k: v for k, v in target.items() if k != "roughness"}, target)
    no_s = {k: v for k, v in target.items() if k != "specular"}
    with pytest.raises(ValueError, match="neither holds 'specular'"):
        disentangled_rendering_loss(no_s, no_s)
    with pytest.raises(ValueError, match="none of the maps"):
        integrated_rendering_loss(target, {})
    with pytest.raises(ValueError, match=r"target\['diffuse'\]"):
        map_l1_loss(target, {**target, "diffuse": target["diffuse"][:, :1]})
    normals, pts = make_points(0)
    with pytest.raises(ValueError, match="unknown per-point value 'normal'"):
        reflection_loss({**pts, "normal": normals}, pts, normals)


# ------------------------------------------------------------------ L_IR: closed form
def _trapezoid(y, t):
    return float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2)


@pytest.mark.parametrize("r, rh", [(0.2, 0.7), (0.9, 0.3), (0.05, 1.0), (0.5, 0.5001)])
def test_integrated_roughness_term_is_the_integral_of_eq20_bound(r, rh, capsys):
    """Independent derivation (thesis §4.6.3): with l = v, t = N·v ~ U(0, 1), the specular render is
    A/((Bt+1)²(Ct²+1)²) (eq. 15/18, B = (1−R²/2)/(R²/2), C = R⁴ − 1). Its log-difference under R
    vs R̂, with log(1+x) → x, is 2(B̂−B)t + 2(Ĉ−C)t²; by the triangle inequality its integral over
    t is at most ∫ 2|B̂−B|t + 2|Ĉ−C|t² dt, which L_IR evaluates in closed form (eq. 21/22).
    We integrate it numerically and compare to L_IR's roughness term."""
    t = np.linspace(0.0, 1.0, 200001)
    B, Bh = (1 - r**2 / 2) / (r**2 / 2), (1 - rh**2 / 2) / (rh**2 / 2)
    C, Ch = r**4 - 1, rh**4 - 1
    bound = _trapezoid(2 * abs(Bh - B) * t + 2 * abs(Ch - C) * t**2, t)
    linear = _trapezoid(np.abs(2 * (Bh - B) * t + 2 * (Ch - C) * t**2), t)
    exact = _trapezoid(np.abs(np.log((Bh * t + 1) ** 2 * (Ch * t**2 + 1) ** 2)
                              - np.log((B * t + 1) ** 2 * (C * t**2 + 1) ** 2)), t)
    pred = {"roughness": torch.full((1, 1, 1, 1), r, dtype=torch.float64)}
    target = {"roughness": torch.full((1, 1, 1, 1), rh, dtype=torch.float64)}
    closed = integrated_rendering_loss(pred, target).item()
    assert closed == pytest.approx(bound, rel=1e-8)
    assert linear <= closed * (1 + 1e-9)
    with capsys.disabled():
        print(f"\n[L_IR roughness R={r} R̂={rh}] closed form {closed:.6g}; linearised integral {linear:.6g}; "
              f"exact log integral {exact:.6g}")


def test_integrated_specular_term_is_the_exact_hemisphere_integral():
    """|log S − log Ŝ| is exact: under l = v the specular render is S/π · g(t; R̂) for both, so the
    log-ratio is independent of t; integrate eq. 15's specular part numerically over t ~ U(0,1)."""
    rh = 0.4
    t = np.linspace(1e-6, 1.0, 100001)
    k = rh**2 / 2

    def spec15(s):
        return 0.25 * s / math.pi / (t * (1 - k) + k) ** 2 * rh**4 / (t**2 * (rh**4 - 1) + 1) ** 2

    for s, sh in ((0.04, 0.5), (0.9, 0.02)):
        numeric = _trapezoid(np.abs(np.log(spec15(s)) - np.log(spec15(sh))), t) / (t[-1] - t[0])
        got = integrated_rendering_loss({"specular": torch.full((1, 3, 1, 1), s, dtype=torch.float64)},
                                        {"specular": torch.full((1, 3, 1, 1), sh, dtype=torch.float64)}).item()
        assert got == pytest.approx(numeric, rel=1e-9)
    # the diffuse term: eq. 16's |R_{N̂,D,R̂,Ŝ} − R_{N̂,D̂,R̂,Ŝ}| = |D − D̂|/π, independent of l and v
    got = integrated_rendering_loss({"diffuse": torch.full((1, 3, 1, 1), 0.8, dtype=torch.float64)},
                                    {"diffuse": torch.full((1, 3, 1, 1), 0.2, dtype=torch.float64)}).item()
    assert got == pytest.approx(0.6 / math.pi, rel=1e-12)


# ------------------------------------------------------------------ L_IR vs Monte Carlo E[L_DR]
@pytest.fixture
def one_thread():
    """Tiny tensors: intra-op threads only add synchronisation (16x slower on a loaded 2-core box)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def test_integrated_loss_gap_to_monte_carlo_disentangled(capsys, record_property, one_thread):
    """E_{l,v}[L_DR] over light and view uniform on the hemisphere, by Monte Carlo (batch means), per
    map and in total, against L_IR. The estimator must converge: estimates at n = 64, 256, 1024
    lie within 4 standard errors (their own and the reference's, combined) of an n = 4096 reference,
    and the standard error shrinks by ≥ 3× from n = 64 to n = 1024 (ideal 4×). The gap itself is
    measured and reported, not asserted: L_IR is an upper-bound approximation (simplifications 1–5
    of §4.6.3) of a different transform (log of the specular lobe vs log(x + 0.01) of the radiance)."""
    target = make_maps(0, B=1, H=8, W=8, dtype=torch.float64)
    other = make_maps(1, B=1, H=8, W=8, dtype=torch.float64)
    gen = torch.Generator().manual_seed(11)
    rows = []
    for k in (*KEYS, "all"):
        pred = other if k == "all" else {**target, k: other[k]}
        ref = monte_carlo_expectation(disentangled_rendering_loss, pred, target, 4096, gen, chunk=256)
        est = {n: monte_carlo_expectation(disentangled_rendering_loss, pred, target, n, gen, chunk=n // 16)
               for n in (64, 256, 1024)}
        for n, e in est.items():
            assert abs(e.mean - ref.mean) <= 4 * math.hypot(e.stderr, ref.stderr), (k, n, e, ref)
        assert est[64].stderr >= 3 * est[1024].stderr, (k, est)
        lir = integrated_rendering_loss(pred, target).item()
        rows.append((k, lir, ref.mean, ref.stderr))
        record_property(f"lir_vs_mc_ldr[{k}]", {"L_IR": lir, "E[L_DR]": ref.mean, "stderr": ref.stderr})
    with capsys.disabled():
        print("\n[L_IR vs Monte-Carlo E[L_DR], hemisphere l, v, n = 4096, 8×8 swatch]")
        for k, lir, mc, se in rows:
            print(f"  {k:9s} L_IR {lir:10.4f}   E[L_DR] {mc:8.4f} ± {se:.4f}   gap {lir - mc:+10.4f}")


# ------------------------------------------------------------------ gradcheck
@pytest.mark.parametrize("fn", FLAT_LOSSES, ids=lambda f: f.__name__)
def test_gradcheck_flat_float64(fn):
    target = make_maps(0, B=1, H=2, W=2, dtype=torch.float64)
    pred = make_maps(1, B=1, H=2, W=2, dtype=torch.float64)
    xs = [pred[k].clone().requires_grad_() for k in KEYS]
    f = lambda *x: call(fn, dict(zip(KEYS, x)), target, seed=5)  # noqa: E731
    assert torch.autograd.gradcheck(f, xs, eps=1e-6, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("fn", POINT_LOSSES, ids=lambda f: f.__name__)
def test_gradcheck_points_float64(fn):
    normals, target = make_points(0, B=1, N=4, dtype=torch.float64)
    _, pred = make_points(1, B=1, N=4, dtype=torch.float64)
    keys = tuple(target)
    xs = [pred[k].clone().requires_grad_() for k in keys]
    f = lambda *x: call(fn, dict(zip(keys, x)), target, normals, seed=5)  # noqa: E731
    assert torch.autograd.gradcheck(f, xs, eps=1e-6, atol=1e-5, rtol=1e-4)


def test_public_names():
    assert method.rendering_loss is rendering_loss
    assert method.disentangled_rendering_loss is disentangled_rendering_loss
    assert method.integrated_rendering_loss is integrated_rendering_loss
    assert nm.IR_ROUGHNESS_MIN == 1e-2 and nm.SPECULAR_MIN == 1e-3
