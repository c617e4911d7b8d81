"""The stability track: it runs, its report is recomputed from cases.csv, and it catches injected instabilities."""

from __future__ import annotations

import importlib
import math

import pandas as pd
import pytest
import torch

from bench.tables import Table
from bench.tracks import stability as S
from bench.tracks.base import TrackContext
from method.material.float32_error import GRAD_RTOL_BASE, value_rtol


def _ctx(tmp_path) -> TrackContext:
    out = tmp_path / "results" / "stability"
    out.mkdir(parents=True)
    return TrackContext(tmp_path / "data", out, "quick", 0, "cpu")


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    ctx = _ctx(tmp_path_factory.mktemp("stab"))
    track = S.StabilityTrack()
    assert track.skip_reason(ctx) is None
    track.run(ctx)
    return ctx, pd.read_csv(ctx.out_dir / "cases.csv"), track.report(ctx.out_dir)


def _tables(out_dir) -> list[Table]:
    return [i for i in S.StabilityTrack().report_items(out_dir) if isinstance(i, Table)]


class TestHelpers:
    def test_vertex_maps_of_a_plane(self):
        # Plane z = 2 seen head-on: depth 2 everywhere, normal (0, 0, −1) facing the camera;
        # pixel (col, row) back-projects to ((col − cx)·2/f, (row − cy)·2/f, 2).
        K = S._intrinsics(6, 8, 10.0, torch.float64)
        V, N, ok = S._vertex_maps(S.PLANE, K, 6, 8)
        assert ok.all() and torch.allclose(V[..., 2], torch.full((6, 8), 2.0, dtype=torch.float64))
        assert torch.allclose(N, torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(6, 8, 3))
        assert V[0, 0, 0].item() == pytest.approx((0 - 3.5) * 2 / 10) and V[5, 7, 1].item() == pytest.approx(0.5)
        # The camera moved 1 m towards the plane: depth 1.
        V, _, _ = S._vertex_maps(S.PLANE, K, 6, 8, S._pose(t=(0.0, 0.0, 1.0)))
        assert torch.allclose(V[..., 2], torch.ones(6, 8, dtype=torch.float64))

    def test_report_numbers(self):
        assert (S._e(2.4e-7), S._e(1e-4), S._e(1.5e-3)) == ("2.4e-7", "1e-4", "1.5e-3")


class TestTrack:
    def test_cases_and_report(self, measured):
        ctx, cases, report = measured
        assert list(cases.columns) == S.COLUMNS and cases["wall_s"].notna().all()
        comps = set(cases["component"])
        assert {"brdf", "rendering_loss", "disentangled_rendering_loss", "disentangled_rendering_loss(autograd)",
                "integrated_rendering_loss",
                "gradicp", "pointfusion"} <= comps
        sections = pd.read_csv(ctx.out_dir / "sections.csv")
        assert (sections["status"] == "measured").all(), sections
        assert (ctx.out_dir / "stability.png").stat().st_size > 1000
        # summary.csv and the summary table of the report, recomputed from cases.csv by hand.
        summary = pd.read_csv(ctx.out_dir / "summary.csv").set_index("component")
        shown = _tables(ctx.out_dir)[0].frame.set_index("component")
        for comp, g in cases.groupby("component"):
            row = shown.loc[comp]
            assert row["cases"] == len(g) and row["defined"] == g["defined"].sum()
            assert row["nonfinite_values"] == g["n_nonfinite_values"].sum()
            assert row["nonfinite_grads"] == g["n_nonfinite_grads"].sum()
            assert row["failing"] == (~g["passed"]).sum()
            worst = g.loc[g["defined"], "err_grad"].max()
            assert row["worst_err_grad"] == pytest.approx(worst, rel=1e-12, nan_ok=True)
            assert f"| {comp} | {len(g)} |" in report  # and the Markdown shows that frame
            assert summary.loc[comp, "failing"] == (~g["passed"]).sum()
            assert summary.loc[comp, "nonfinite_grads"] == g["n_nonfinite_grads"].sum()
            assert summary.loc[comp, "wall_s"] == pytest.approx(g["wall_s"].sum())

    def test_odometry_flags(self, measured):
        _, cases, _ = measured
        od = cases[cases["component"] == "gradicp"].set_index("case")
        # Degenerate/disjoint inputs must be flagged failed (and stay finite); the control must converge.
        for case in ("single plane", "no overlap (target 50 m away)", "no valid live pixel"):
            assert "failed=True" in od.loc[case, "note"] and od.loc[case, "n_nonfinite_values"] == 0
        assert od.loc["corner (control)", "passed"] and "failed=False" in od.loc["corner (control)", "note"]

    def test_brdf_grid_is_finite(self, measured):
        _, cases, _ = measured
        b = cases[cases["component"] == "brdf"]
        assert len(b) > 1000 and b["n_nonfinite_values"].sum() == 0 and b["n_nonfinite_grads"].sum() == 0

    def test_brdf_criterion_recomputed_from_cases(self, measured):
        # passed = finite and, on defined rows, err_value ≤ tol_value (= float32_error.value_rtol, recomputed
        # here) and grad_ratio ≤ 1; the report's count of failing BRDF rows is the same.
        from method.material.numerics import extreme_grid

        _, cases, report = measured
        b = cases[cases["component"] == "brdf"].reset_index(drop=True)
        g = extreme_grid(torch.float32)
        assert list(b["case"]) == list(g.labels) and list(b["defined"]) == g.defined.tolist()
        tol = value_rtol(g.normal, g.light, g.view, g.roughness)[:, 0]
        assert b["tol_value"].to_numpy() == pytest.approx(tol.numpy(), rel=1e-12)
        finite = (b["n_nonfinite_values"] == 0) & (b["n_nonfinite_grads"] == 0)
        ok = finite & (~b["defined"] | ((b["err_value"] <= b["tol_value"]) & (b["grad_ratio"] <= 1)))
        assert (b["passed"] == ok).all()
        assert (b["grad_ratio"] >= b["err_grad"] / b["tol_grad"] * (1 - 1e-12)).all()  # max over the six inputs
        assert (b["tol_grad"] >= GRAD_RTOL_BASE).all()
        assert f"BRDF, {int(b['defined'].sum())} defined rows: raw worst value error " in report
        assert f"rows failing this criterion: {int((~b['passed'] & b['defined']).sum())} (listed below)" in report

    def test_detects_gradient_precision_loss(self, monkeypatch):
        # float32 gradients taken at inputs rounded to bfloat16 (values untouched, straight-through):
        # a gradient-only precision bug, which the conditioning-aware gradient tolerance must catch.
        B = importlib.import_module("method.material.brdf")
        good = B.brdf

        def sloppy(*x):
            if x[0].dtype != torch.float32:
                return good(*x)
            rounded = good(*[t + (t.to(torch.bfloat16).float() - t).detach() for t in x])
            return good(*x).detach() + (rounded - rounded.detach())

        before = pd.DataFrame(S.brdf_cases(0))
        monkeypatch.setattr(B, "brdf", sloppy)
        rows = pd.DataFrame(S.brdf_cases(0))
        assert (rows["err_value"] == before["err_value"]).all() and before["passed"].all()
        assert (~rows["passed"] & rows["defined"]).sum() > 100 and (rows["grad_ratio"] > 1).sum() > 100

    def test_detects_an_unclamped_brdf(self, tmp_path, monkeypatch):
        # The textbook GGX form R⁴/(π((N·h)²(R⁴−1)+1)²) without the roughness floor is 0/0 at R = 0 on the peak.
        B = importlib.import_module("method.material.brdf")  # method.material re-exports the function `brdf`

        def naive(normal, diffuse, roughness, specular, light, view):
            n = normal / normal.norm(dim=-1, keepdim=True)
            l = light / light.norm(dim=-1, keepdim=True)
            v = view / view.norm(dim=-1, keepdim=True)
            h = (l + v) / (l + v).norm(dim=-1, keepdim=True)
            nh = (n * h).sum(-1, keepdim=True)
            a = roughness**4
            d = a / (math.pi * (nh**2 * (a - 1) + 1) ** 2)
            return diffuse / math.pi + specular * d

        monkeypatch.setattr(B, "brdf", naive)
        rows = pd.DataFrame(S.brdf_cases(0))
        assert rows["n_nonfinite_values"].sum() > 0 and (~rows["passed"]).sum() > 0

    def test_missing_component_is_reported(self, tmp_path, monkeypatch):
        def missing(seed):
            raise ModuleNotFoundError("No module named 'method.fusion.pointfusion'")

        monkeypatch.setattr(S, "SECTIONS", {"brdf": S.brdf_cases, "pointfusion": missing})
        ctx = _ctx(tmp_path)
        S.StabilityTrack().run(ctx)
        sections = pd.read_csv(ctx.out_dir / "sections.csv").set_index("section")
        assert sections.loc["pointfusion", "status"] == "unavailable" and sections.loc["brdf", "status"] == "measured"
        missing = next(t for t in _tables(ctx.out_dir) if t.caption == "Sections not measured:").frame
        assert missing.to_dict("records") == [{"section": "pointfusion", "status": "unavailable",
                                               "error": "ModuleNotFoundError: No module named "
                                                        "'method.fusion.pointfusion'"}]
        assert set(pd.read_csv(ctx.out_dir / "cases.csv")["component"]) == {"brdf"}  # nothing made up
