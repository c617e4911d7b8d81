"""The stiff/extreme grid: finite values and gradients in float32 for the BRDF and every loss,
float32 against float64 within a stated tolerance where the BRDF is defined, and the numerics helpers."""

from __future__ import annotations

import math

import pytest
import torch

from method.material import (
    brdf,
    disentangled_reflection_loss,
    disentangled_rendering_loss,
    extreme_grid,
    get_convention,
    integrated_reflection_loss,
    integrated_rendering_loss,
    map_l1_loss,
    radiance,
    reflection_loss,
    rendering_loss,
)
from method.material import numerics as nm
from method.material.brdf import dot_terms, ggx
from method.material.float32_error import value_rtol

ARGS = ("normal", "diffuse", "roughness", "specular", "light", "view")
ULP2 = 2.4e-7  # two float32 ulps at 1.0 (2 · 2^-23)


def _inputs(grid, requires_grad=False):
    return [getattr(grid, k).clone().requires_grad_(requires_grad) for k in ARGS]


def test_grid_covers_the_issue_values():
    g = extreme_grid(torch.float64)
    labels = " | ".join(g.labels)
    for token in ("R=0 ", "R=1e-07", "R=0.001", "R=0.013", "R=0.1 ", "R=1 ", "S=1e-45", "S=0.04", "N.l=-0.001",
                  "N.l=1e-07", "N.v=0.5", "|N|=0.001", "|N|=7", "l=-v", "light below horizon", "peak", "zero normal"):
        assert token in labels, token
    assert len(g) == 6 * 4 * 4 * 2 * 2 * 3 + 6 * 4 * 7
    assert g.defined.dtype == torch.bool and (~g.defined).any() and g.defined.any()


def test_defined_rows_have_a_determined_half_vector():
    """No row marked defined has |l̂ + v̂| < HALF_VECTOR_MIN = 1e-4 (h turns by ≤ 2.4e-7/1e-4 rad under a
    float32 rounding of the directions), in the float64 grid and in the float32 grid the BRDF sees."""
    assert nm.HALF_VECTOR_MIN == 1e-4
    for dtype in (torch.float64, torch.float32):
        g = extreme_grid(dtype)
        l, v = g.light.double(), g.view.double()
        lv = (l / l.norm(dim=-1, keepdim=True) + v / v.norm(dim=-1, keepdim=True)).norm(dim=-1)  # (M,)
        low = g.defined & (lv < nm.HALF_VECTOR_MIN)
        assert not low.any(), [(g.labels[i], lv[i].item()) for i in torch.nonzero(low)[:5, 0]]
        # the undefined rows, listed independently of the grid's rule: l = −v exactly or to float32
        # precision (N·l ∈ {0, 1e-7}, N·v = 0 on opposite azimuths), and zero normals
        want = [("l=-v" in s) or ("zero normal" in s)
                or (("N.l=0 " in s or "N.l=1e-07 " in s) and "N.v=0 az=3.14" in s) for s in g.labels]
        assert g.defined.tolist() == [not w for w in want]
        for i, s in enumerate(g.labels):
            if "l=-v" in s:
                assert lv[i] < 1e-6, s  # antiparallel (to rounding)
            if "light below horizon" in s:  # a real below-horizon light, not antiparallel to v
                n = g.normal[i].double() / g.normal[i].double().norm()
                assert (n @ l[i]).item() == pytest.approx(-0.5, abs=1e-6)
                assert lv[i].item() == pytest.approx(math.sqrt(1.5), abs=1e-6) and g.defined[i], s


def test_brdf_and_radiance_finite_with_finite_gradients_float32(device):
    grid = extreme_grid(torch.float32, device)
    for fn in (brdf, radiance):
        x = _inputs(grid, requires_grad=True)
        f = fn(*x)
        assert torch.isfinite(f).all(), [grid.labels[i] for i in torch.nonzero(~torch.isfinite(f).all(-1))[:5, 0]]
        assert (f >= 0).all()
        f.sum().backward()
        for name, t in zip(ARGS, x):
            bad = ~torch.isfinite(t.grad).all(-1)
            assert not bad.any(), (fn.__name__, name, [grid.labels[i] for i in torch.nonzero(bad)[:5, 0]])


def test_float32_matches_float64_within_stated_tolerance():
    """Tolerance per row: 1e-4 relative, plus the first-order effect of a 2-ulp (2.4e-7) error in the
    float32 cosines through the Smith terms 1/(k + N·l), 1/(k + N·v) and in h = (l+v)/|l+v|:
    rtol = 1e-4 + 2.4e-7 · (1/(k + N·l) + 1/(k + N·v) + 1/|l̂ + v̂|), k = max(R, 1e-3)²/2.
    Both evaluations take the same (float32-representable) inputs; rows where h is 0/0 (l = −v, zero
    normal) are excluded as undefined. Measured worst: 1.5e-2 relative at R ≤ 1e-3, N·l = N·v = 0
    (k = 5e-7), 1.1e-4 where k + cos ≥ 1e-3."""
    g32 = extreme_grid(torch.float32)
    x32 = _inputs(g32)
    x64 = [t.double() for t in x32]
    f32 = brdf(*x32).double()
    f64 = brdf(*x64)
    # the formula above, written out here independently of float32_error.value_rtol
    dots = dot_terms(x64[0], x64[4], x64[5])
    k = 0.5 * x64[2].clamp_min(nm.ROUGHNESS_MIN) ** 2
    lv = nm.safe_normalize(x64[4]) + nm.safe_normalize(x64[5])
    rtol = 1e-4 + ULP2 * (1 / (k + dots.n_dot_l) + 1 / (k + dots.n_dot_v) + 1 / nm.safe_norm(lv))
    torch.testing.assert_close(value_rtol(g32.normal, g32.light, g32.view, g32.roughness), rtol, rtol=1e-6,
                               atol=0)
    rel = (f32 - f64).abs() / f64.abs()
    ok = (rel <= rtol).all(-1) | ~g32.defined
    worst = torch.argmax(torch.where(g32.defined, (rel / rtol).max(-1).values, 0))
    assert ok.all(), (g32.labels[worst], rel[worst].tolist(), rtol[worst].tolist())
    # and where the cosines are well-conditioned the tolerance is the plain 2e-4
    well = g32.defined & (torch.minimum(k + dots.n_dot_l, k + dots.n_dot_v)[:, 0] >= 1e-2)
    assert well.sum() > 100 and rel[well].max() < 2e-4


def test_gradcheck_float64_at_extremes():
    # rows away from the clamp kinks (N·l = 0, R = ROUGHNESS_MIN) so finite differences are valid;
    # R = 0 and 1e-7 lie in the floor's flat region (gradient exactly 0 there)
    g = extreme_grid(torch.float64)
    pick = [i for i, s in enumerate(g.labels)
            if any(f"R={r} " in s for r in ("0", "1e-07", "0.013", "0.1", "1"))
            and ("N.l=-0.001" in s or "N.l=1 " in s) and "N.v=0.5" in s and "|N|=0.001" not in s]
    pick = torch.tensor(pick[::7])
    x = [getattr(g, k)[pick].clone().requires_grad_() for k in ARGS]
    assert torch.autograd.gradcheck(brdf, x, eps=1e-7, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("convention", ("thesis", "deschaintre"))
def test_losses_finite_with_extreme_maps_and_zero_gt_roughness(device, convention):
    grid = extreme_grid(torch.float32, device)
    maps = grid.as_maps()  # (1, C, 1, M)
    target = {k: v.clone() for k, v in maps.items()}
    target["roughness"] = torch.zeros_like(target["roughness"])  # ground-truth roughness exactly 0
    target["specular"] = target["specular"].roll(7, dims=-1)
    target["normal"] = target["normal"].roll(3, dims=-1)
    for pred_src, tgt in ((maps, target), (target, maps)):
        for fn in (map_l1_loss, rendering_loss, disentangled_rendering_loss, integrated_rendering_loss):
            pred = {k: v.clone().requires_grad_() for k, v in pred_src.items()}
            kw = {} if fn in (map_l1_loss, integrated_rendering_loss) else dict(
                generator=torch.Generator().manual_seed(0))
            if fn is not integrated_rendering_loss:
                kw["convention"] = convention
            loss = fn(pred, tgt, **kw)
            assert torch.isfinite(loss) and loss > 0, fn.__name__
            loss.backward()
            for k, v in pred.items():
                assert torch.isfinite(v.grad).all(), (fn.__name__, k)
    # per-point: the same values as points, normals from the grid (zero and non-unit included)
    normals = grid.normal[None]  # (1, M, 3)
    pts = {k: maps[k][0, :, 0].t()[None] for k in ("diffuse", "roughness", "specular")}  # (1, M, C)
    tgt = {k: v.clone() for k, v in pts.items()}
    tgt["roughness"] = torch.zeros_like(tgt["roughness"])
    for fn in (reflection_loss, disentangled_reflection_loss, integrated_reflection_loss):
        pred = {k: v.clone().requires_grad_() for k, v in pts.items()}
        kw = {} if fn is integrated_reflection_loss else dict(generator=torch.Generator().manual_seed(0),
                                                              convention=convention)
        loss = fn(pred, tgt, normals, **kw)
        assert torch.isfinite(loss) and loss > 0, fn.__name__
        loss.backward()
        for k, v in pred.items():
            assert torch.isfinite(v.grad).all(), (fn.__name__, k)


def test_integrated_loss_gradient_bounded_by_its_floors():
    # d/dR 2|1/R̂² − 1/R²| = 4/R³ is capped by IR_ROUGHNESS_MIN; d/dS |log S − log Ŝ| = 1/S by SPECULAR_MIN
    pred = {"roughness": torch.tensor([0.0, 1e-7, nm.IR_ROUGHNESS_MIN * 1.5, 0.5]).view(1, 1, 1, 4).requires_grad_(),
            "specular": torch.tensor([0.0, 1e-45, 2e-3, 0.5]).view(1, 1, 1, 4).repeat(1, 3, 1, 1).requires_grad_()}
    target = {"roughness": torch.full((1, 1, 1, 4), 0.7), "specular": torch.full((1, 3, 1, 4), 0.04)}
    integrated_rendering_loss(pred, target).backward()
    gr, gs = pred["roughness"].grad.abs(), pred["specular"].grad.abs()
    n_r, n_s = 4, 12  # mean over elements
    assert torch.isfinite(gr).all() and torch.isfinite(gs).all()
    # |d/dR| ≤ 4/R³ + (8/3) R³ with R ≥ the floor (and R ≤ 1 here)
    assert gr.max() * n_r <= 4 / nm.IR_ROUGHNESS_MIN**3 + 8 / 3
    assert gs.max() * n_s <= 1 / nm.SPECULAR_MIN + 1e-6
    assert gr[0, 0, 0, 0] == 0 and gr[0, 0, 0, 2] > 0  # below the floor: flat; above: live


def test_safe_normalize_zero_vector_stays_zero_with_bounded_gradient():
    # below the floor the norm is the constant NORM_EPS (its gradient 0, not 0/0): y = x / 1e-8
    x = torch.zeros(2, 3, requires_grad=True)
    y = nm.safe_normalize(x)
    assert torch.equal(y, torch.zeros(2, 3))
    y.sum().backward()
    torch.testing.assert_close(x.grad, torch.full((2, 3), 1 / nm.NORM_EPS))
    n = torch.zeros(3, requires_grad=True)
    nm.safe_norm(n).sum().backward()
    assert torch.equal(n.grad, torch.zeros(3))


def test_sin2_is_stable_near_parallel_where_subtraction_is_not():
    # angle θ = 1e-5 between unit vectors: 1 − cos² = sin² θ ≈ 1e-10 (float64 reference)
    theta = 1e-5
    a = torch.tensor([0.0, 0.0, 1.0])
    b = torch.tensor([math.sin(theta), 0.0, math.cos(theta)])
    want = math.sin(theta) ** 2
    got = nm.sin2_between(a, b).item()
    naive = 1 - (a @ b).item() ** 2
    assert abs(got - want) / want < 1e-5
    assert abs(naive - want) / want > 0.5  # float32 subtraction loses it (0 here)


def test_ggx_float32_peak_where_the_printed_form_overflows():
    # Printed eq. 12: (N·h)²(R⁴ − 1) + 1. In float32 R⁴ − 1 rounds to −1 for R ≤ 0.013, so the
    # denominator is 0 at N·h = 1 and the peak is inf (DESIGN.md). Our form stays at 1/(πR⁴).
    for r in (1e-3, 0.013):
        r32 = torch.tensor(r, dtype=torch.float32)
        printed = r32**4 / (math.pi * (torch.tensor(1.0) * (r32**4 - 1) + 1) ** 2)
        assert torch.isinf(printed)
        ours = ggx(torch.ones(1), torch.zeros(1), r32.view(1))
        assert abs(ours.item() * math.pi * r**4 - 1) < 1e-5


def test_conventions_are_the_stated_ones():
    x = torch.tensor([0.0, 1.0, 1e23])
    desch, thesis = get_convention("deschaintre"), get_convention("thesis")
    torch.testing.assert_close(desch.transform(x), torch.log(x + 0.1))  # published epsilonRender
    assert torch.equal(thesis.transform(x), x)  # plain L1 (eq. 4 as printed)
    assert nm.DIFFUSE_MODEL == "D/pi" and nm.LIGHT_INTENSITY == math.pi
    d, s = torch.tensor([0.5]), torch.tensor([0.2])
    torch.testing.assert_close(desch.diffuse_f(d, s), d * (1 - s) / math.pi)
    torch.testing.assert_close(thesis.diffuse_f(d, s), d / math.pi)
    # the cosine compensation: c = 1.5 π / max(l_z, 0.001), floor at grazing light
    l = torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.6, 0.0, 0.8]])
    torch.testing.assert_close(desch.scale(l, None), 1.5 * math.pi / torch.tensor([[1.0], [1e-3], [0.8]]))
    with pytest.raises(ValueError, match="convention: expected one of"):
        get_convention("published")
