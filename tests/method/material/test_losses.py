"""Losses under both conventions: zero iff equal, disentangled gradients, naive and hand-computed references,
absent maps, L_IR's closed form and its gap to E[L_DR]."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import method
from method.material import numerics as nm
from method.material.estimators import monte_carlo_expectation
from method.material.lightview import LightView, sample_flat_lightview, sample_point_lightview
from method.material.losses import (
    disentangled_reflection_loss,
    disentangled_rendering_loss,
    integrated_reflection_loss,
    integrated_rendering_loss,
    map_l1_loss,
    mixed_rendering_loss,
    reflection_loss,
    rendering_loss,
)

KEYS = ("normal", "diffuse", "roughness", "specular")
FLAT_LOSSES = (map_l1_loss, rendering_loss, disentangled_rendering_loss, integrated_rendering_loss)
POINT_LOSSES = (reflection_loss, disentangled_reflection_loss, integrated_reflection_loss)
SAMPLED = (rendering_loss, disentangled_rendering_loss, reflection_loss, disentangled_reflection_loss)
CONVENTIONS = ("thesis", "deschaintre")
WITH_CONVENTION = (map_l1_loss, *SAMPLED)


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


def call(fn, pred, target, normals=None, seed=0, convention="deschaintre", **kw):
    if fn in SAMPLED:
        kw["generator"] = torch.Generator().manual_seed(seed)
    if fn in WITH_CONVENTION:
        kw["convention"] = convention
    if fn in POINT_LOSSES:
        return fn(pred, target, normals, **kw)
    return fn(pred, target, **kw)


# ------------------------------------------------------------------ zero iff equal
@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("fn", FLAT_LOSSES, ids=lambda f: f.__name__)
def test_flat_loss_zero_when_equal_positive_otherwise(fn, dtype, convention):
    target = make_maps(0, dtype=dtype)
    assert call(fn, {k: v.clone() for k, v in target.items()}, target, convention=convention).item() == 0.0
    other = make_maps(1, dtype=dtype)
    for k in KEYS:
        pred = {**target, k: other[k]}
        assert call(fn, pred, target, convention=convention).item() > 0, k


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("fn", POINT_LOSSES, ids=lambda f: f.__name__)
def test_point_loss_zero_when_equal_positive_otherwise(fn, dtype, convention):
    normals, target = make_points(0, dtype=dtype)
    assert call(fn, {k: v.clone() for k, v in target.items()}, target, normals, convention=convention).item() == 0.0
    _, other = make_points(1, dtype=dtype)
    for k in target:
        assert call(fn, {**target, k: other[k]}, target, normals, convention=convention).item() > 0, k


# ------------------------------------------------------------------ disentangled gradients
@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("wrong", KEYS)
def test_disentangled_gradient_reaches_only_the_wrong_map(wrong, convention):
    target = make_maps(0)
    pred = {k: v.clone().requires_grad_() for k, v in target.items()}
    with torch.no_grad():
        pred[wrong].copy_(make_maps(1)[wrong])
    disentangled_rendering_loss(pred, target, generator=torch.Generator().manual_seed(0),
                                convention=convention).backward()
    for k in KEYS:
        if k == wrong:
            assert pred[k].grad.abs().sum() > 0
        else:
            assert torch.equal(pred[k].grad, torch.zeros_like(pred[k])), k  # exactly zero
    # the entangled L_R sends gradient into every map (the thesis's point, §4.3)
    pred2 = {k: v.detach().clone().requires_grad_() for k, v in pred.items()}
    rendering_loss(pred2, target, generator=torch.Generator().manual_seed(0), convention=convention).backward()
    assert all(pred2[k].grad.abs().sum() > 0 for k in ("diffuse", "roughness", "specular"))


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("wrong", ("diffuse", "roughness", "specular"))
def test_disentangled_reflection_gradient_reaches_only_the_wrong_value(wrong, convention):
    normals, target = make_points(0)
    _, other = make_points(1)
    pred = {k: (other[k] if k == wrong else v).clone().requires_grad_() for k, v in target.items()}
    disentangled_reflection_loss(pred, target, normals, generator=torch.Generator().manual_seed(0),
                                 convention=convention).backward()
    for k in pred:
        assert (pred[k].grad.abs().sum() > 0) == (k == wrong), k
        if k != wrong:
            assert torch.equal(pred[k].grad, torch.zeros_like(pred[k]))


# ------------------------------------------------------------------ against naive implementations
def naive_quantity(m, light, view, convention, geometric=None):
    """The compared quantity from the public BRDF (D/π, DESIGN.md), written from the conventions' definitions:
    thesis f; deschaintre 1.5 π (f − D S/π) max(N̂·l̂, 0) / max(l̂·n_g, 0.001) (their D(1 − S)/π diffuse term).
    m: channels-last values broadcasting against light/view (..., 3); geometric None = +z."""
    f = method.brdf(m["normal"], m["diffuse"], m["roughness"], m["specular"], light, view)
    if convention == "thesis":
        return f
    n, l = torch.nn.functional.normalize(m["normal"], dim=-1), torch.nn.functional.normalize(light, dim=-1)
    a = (n * l).sum(-1, keepdim=True).clamp_min(0)
    cos_g = l[..., 2:3] if geometric is None else (l * geometric).sum(-1, keepdim=True)
    return 1.5 * math.pi * (f - m["diffuse"] * m["specular"] / math.pi) * a / cos_g.clamp_min(1e-3)


def naive_l1(a, b, convention):
    if convention == "thesis":
        return (a - b).abs().mean()
    return (torch.log(a + 0.1) - torch.log(b + 0.1)).abs().mean()


def _flat_naive(maps, lv, convention):
    m = {k: v.permute(0, 2, 3, 1)[:, None] for k, v in maps.items()}  # (B, 1, H, W, C)
    return naive_quantity(m, lv.light, lv.view, convention)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_rendering_losses_match_naive_renders(dtype, convention):
    target, pred = make_maps(0, dtype=dtype), make_maps(1, dtype=dtype)
    B, _, H, W = target["normal"].shape
    for scheme in ("published", "hemisphere"):
        lv = sample_flat_lightview(B, H, W, 9, torch.Generator().manual_seed(7), scheme=scheme, dtype=dtype)
        gt = _flat_naive(target, lv, convention)
        want_r = naive_l1(_flat_naive(pred, lv, convention), gt, convention)
        # eq. 5: each term renders one predicted map with the ground truth for the rest
        want_dr = sum(naive_l1(_flat_naive({**target, k: pred[k]}, lv, convention), gt, convention) for k in KEYS)
        g = lambda: torch.Generator().manual_seed(7)  # noqa: E731
        tol = dict(rtol=1e-5, atol=1e-6) if dtype == torch.float32 else dict(rtol=1e-12, atol=1e-12)
        kw = dict(scheme=scheme, convention=convention)
        torch.testing.assert_close(rendering_loss(pred, target, 9, g(), **kw), want_r, **tol)
        torch.testing.assert_close(disentangled_rendering_loss(pred, target, 9, g(), **kw), want_dr, **tol)
        torch.testing.assert_close(disentangled_rendering_loss(pred, target, 9, g(), closed_form=False, **kw),
                                   want_dr, **tol)
        torch.testing.assert_close(rendering_loss(pred, target, lightview=lv, convention=convention), want_r, **tol)
        torch.testing.assert_close(mixed_rendering_loss(pred, target, 9, g(), **kw),
                                   want_r + 0.1 * map_l1_loss(pred, target, convention=convention), **tol)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_reflection_losses_match_naive_renders_and_ignore_masked_points(convention):
    normals, target = make_points(0, dtype=torch.float64)
    _, pred = make_points(1, dtype=torch.float64)
    lv = sample_point_lightview(normals, 6, torch.Generator().manual_seed(3))
    nrm = normals[:, None]  # (B, 1, N, 3): shading and geometric normal of each point

    def quantity(p):
        return naive_quantity({"normal": nrm, **{k: v[:, None] for k, v in p.items()}}, lv.light, lv.view,
                              convention, geometric=nrm)

    gt = quantity(target)
    g = lambda: torch.Generator().manual_seed(3)  # noqa: E731
    torch.testing.assert_close(reflection_loss(pred, target, normals, 6, g(), convention=convention),
                               naive_l1(quantity(pred), gt, convention))
    want = sum(naive_l1(quantity({**target, k: pred[k]}), gt, convention) for k in target)
    for cf in (True, False):
        torch.testing.assert_close(disentangled_reflection_loss(pred, target, normals, 6, g(), convention=convention,
                                                                closed_form=cf), want)
    # masked points do not count: changing them leaves every loss unchanged
    mask = torch.rand(normals.shape[:2], generator=torch.Generator().manual_seed(0)) > 0.3
    garbage = {k: torch.where(mask[..., None], v, torch.rand_like(v)) for k, v in pred.items()}
    for fn in POINT_LOSSES:
        a = call(fn, pred, target, normals, seed=3, mask=mask, convention=convention)
        b = call(fn, garbage, target, normals, seed=3, mask=mask, convention=convention)
        torch.testing.assert_close(a, b)


def test_both_conventions_by_hand_on_a_2x2_map():
    """A 2×2 swatch, N = +z everywhere, target D = 0.5, S = 0.04, R = 1; the prediction is wrong in one map per
    pixel: (0,0) D = 0.3, (0,1) R = 0.5, (1,1) S = 0.5, (1,0) right. One configuration, l = v = N (head-on):
    h = N, N·l = N·v = N·h = v·h = 1, so k-terms g_l = g_v = 1, D_ggx = 1/(π R⁴), lobe = 0.25 D_ggx = 1/(4π R⁴),
    F = S + (1 − S) w, w = 2^(−5.55473 − 6.98316).
      thesis:      f = D/π + F/(4π R⁴);                    L1 of f.
      deschaintre: x = 1.5 π (D(1 − S)/π + F/(4π R⁴)) · 1 / max(l_z = 1, 0.001);  L1 of log(x + 0.1).
    Each pixel differs in one map only, so L_R = L_DR (the other pixels' terms are 0) = (1/4) Σ_px |Δ| (3 equal
    channels); the map L1: thesis (|ΔD| + |ΔR| + |ΔS|)/4; deschaintre (|Δlog(D+0.01)| + 2|ΔR| + |Δlog(S+0.01)|)/4.
    """
    w = 2.0 ** (-5.55473 - 6.98316)

    def f_thesis(d, s, r):
        return d / math.pi + (s + (1 - s) * w) / (4 * math.pi * r**4)

    def x_desch(d, s, r):
        return 1.5 * math.pi * (d * (1 - s) / math.pi + (s + (1 - s) * w) / (4 * math.pi * r**4))

    gt = (0.5, 0.04, 1.0)
    wrong = [(0.3, 0.04, 1.0), (0.5, 0.04, 0.5), (0.5, 0.5, 1.0)]  # pixels (0,0), (0,1), (1,1)
    want_thesis = sum(abs(f_thesis(*p) - f_thesis(*gt)) for p in wrong) / 4
    want_desch = sum(abs(math.log(x_desch(*p) + 0.1) - math.log(x_desch(*gt) + 0.1)) for p in wrong) / 4
    l1_thesis = (0.2 + 0.5 + 0.46) / 4
    l1_desch = (abs(math.log(0.31) - math.log(0.51)) + 2 * 0.5 + abs(math.log(0.51) - math.log(0.05))) / 4

    d64 = dict(dtype=torch.float64)
    target = {"normal": torch.tensor([0.0, 0.0, 1.0], **d64).view(1, 3, 1, 1).expand(1, 3, 2, 2).clone(),
              "diffuse": torch.full((1, 3, 2, 2), 0.5, **d64), "roughness": torch.full((1, 1, 2, 2), 1.0, **d64),
              "specular": torch.full((1, 3, 2, 2), 0.04, **d64)}
    pred = {k: v.clone() for k, v in target.items()}
    pred["diffuse"][..., 0, 0] = 0.3
    pred["roughness"][..., 0, 1] = 0.5
    pred["specular"][..., 1, 1] = 0.5
    z = torch.tensor([0.0, 0.0, 1.0], **d64).expand(1, 1, 2, 2, 3)
    lv = LightView(z, z)
    for conv, want, l1 in (("thesis", want_thesis, l1_thesis), ("deschaintre", want_desch, l1_desch)):
        assert rendering_loss(pred, target, lightview=lv, convention=conv).item() == pytest.approx(want, rel=1e-12)
        for cf in (True, False):
            got = disentangled_rendering_loss(pred, target, lightview=lv, convention=conv, closed_form=cf).item()
            assert got == pytest.approx(want, rel=1e-12), (conv, cf)
        assert map_l1_loss(pred, target, convention=conv).item() == pytest.approx(l1, rel=1e-12)
        assert mixed_rendering_loss(pred, target, lightview=lv, convention=conv).item() == pytest.approx(
            want + 0.1 * l1, rel=1e-12)
    # thesis: L_DR's diffuse term is |D − D̂|/π whatever the light and view (the note under eq. 5)
    g = torch.Generator().manual_seed(0)
    only_d = {**target, "diffuse": pred["diffuse"]}
    got = disentangled_rendering_loss(only_d, target, 9, g, scheme="hemisphere", convention="thesis").item()
    assert got == pytest.approx(0.2 / math.pi / 4, rel=1e-12)


def test_map_l1_and_integrated_terms_by_hand():
    target, pred = make_maps(0, dtype=torch.float64), make_maps(1, dtype=torch.float64)
    l1 = sum((pred[k] - target[k]).abs().mean() for k in KEYS)
    torch.testing.assert_close(map_l1_loss(pred, target, convention="thesis"), l1)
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
    for fn, conv in ((fn, conv) for fn in FLAT_LOSSES for conv in CONVENTIONS):
        for p in pred.values():
            p.grad = None
        call(fn, pred, partial, convention=conv).backward()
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
    and the standard error shrinks by ≥ 2.4× from n = 64 to n = 1024 (ideal 4×). The gap itself is
    measured and reported, not asserted: L_IR is an upper-bound approximation (simplifications 1–5
    of §4.6.3) of a different transform (log of the specular lobe vs log(x + 0.1) of the deschaintre radiance)."""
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
        # ideal ratio 4 (√16); each batch-means stderr over 16 chunks has a relative sd ≈ 1/√(2·15) = 0.18, so the
        # ratio's log has sd ≈ 0.26 and 4·exp(−2·0.26) = 2.4 is its two-sigma low end
        assert est[64].stderr >= 2.4 * est[1024].stderr, (k, est)
        lir = integrated_rendering_loss(pred, target).item()
        rows.append((k, lir, ref.mean, ref.stderr))
        record_property(f"lir_vs_mc_ldr[{k}]", {"L_IR": lir, "E[L_DR]": ref.mean, "stderr": ref.stderr})
    with capsys.disabled():
        print("\n[L_IR vs Monte-Carlo E[L_DR], hemisphere l, v, n = 4096, 8×8 swatch]")
        for k, lir, mc, se in rows:
            print(f"  {k:9s} L_IR {lir:10.4f}   E[L_DR] {mc:8.4f} ± {se:.4f}   gap {lir - mc:+10.4f}")


# ------------------------------------------------------------------ gradcheck
@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("fn", FLAT_LOSSES, ids=lambda f: f.__name__)
def test_gradcheck_flat_float64(fn, convention):
    target = make_maps(0, B=1, H=2, W=2, dtype=torch.float64)
    pred = make_maps(1, B=1, H=2, W=2, dtype=torch.float64)
    xs = [pred[k].clone().requires_grad_() for k in KEYS]
    f = lambda *x: call(fn, dict(zip(KEYS, x)), target, seed=5, convention=convention)  # noqa: E731
    assert torch.autograd.gradcheck(f, xs, eps=1e-6, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("fn", POINT_LOSSES, ids=lambda f: f.__name__)
def test_gradcheck_points_float64(fn, convention):
    normals, target = make_points(0, B=1, N=4, dtype=torch.float64)
    _, pred = make_points(1, B=1, N=4, dtype=torch.float64)
    keys = tuple(target)
    xs = [pred[k].clone().requires_grad_() for k in keys]
    f = lambda *x: call(fn, dict(zip(keys, x)), target, normals, seed=5, convention=convention)  # noqa: E731
    assert torch.autograd.gradcheck(f, xs, eps=1e-6, atol=1e-5, rtol=1e-4)


def test_public_names():
    assert method.rendering_loss is rendering_loss
    assert method.disentangled_rendering_loss is disentangled_rendering_loss
    assert method.integrated_rendering_loss is integrated_rendering_loss
    assert nm.IR_ROUGHNESS_MIN == 1e-2 and nm.SPECULAR_MIN == 1e-3
