"""The loss_estimators track on a tiny profile: its tables are complete and consistent, recomputed by hand."""

from __future__ import annotations

import math

import pandas as pd
import pytest
import torch

from bench.tables import Figure, Table
from bench.tracks import loss_estimators as LE
from bench.tracks.base import TrackContext

TINY = LE.LossEstimatorProfile(resolution=12, batch=1, reps=2, n_ref=126, repeats=4, n_mc_lir=128, alphas=(0.3,),
                               n_grid=(1, 3, 81))


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    root = tmp_path_factory.mktemp("le")
    out = root / "results" / "loss_estimators"
    out.mkdir(parents=True)
    ctx = TrackContext(root / "data", out, "tiny", 0, "cpu")  # no dataset: seeded synthetic maps
    track = LE.LossEstimatorTrack()
    saved = dict(LE.PROFILES)
    LE.PROFILES["tiny"] = TINY
    try:
        assert track.skip_reason(ctx) is None
        track.run(ctx)
        items = track.report_items(out)
    finally:
        LE.PROFILES.clear()
        LE.PROFILES.update(saved)
    return ctx, items


def test_step_times_cover_every_loss_with_ratios_to_lr9(measured):
    ctx, _ = measured
    step = pd.read_csv(ctx.out_dir / "step_time.csv").set_index("loss")
    assert {"L1", "L_R", "L_DR", "L_DR(5)", "L_DR(3)", "L_DR autograd", "L_IR", "reflection",
            "disentangled_reflection", "disentangled_reflection autograd", "integrated_reflection"} == set(step.index)
    assert (step["median_s"] > 0).all() and step["median_s"].map(math.isfinite).all()
    assert step.loc["L_R", "ratio_to_lr9"] == 1.0
    for _, r in step.iterrows():
        assert r["ratio_to_lr9"] == pytest.approx(r["median_s"] / step.loc["L_R", "median_s"], rel=1e-12)
    assert step.loc["L_IR", "target_ratio"] == 0.2 and step.loc["L_DR", "target_ratio"] == 1.0


def test_report_items_are_the_csv_rows_and_the_verdicts_the_ratios(measured):
    ctx, items = measured
    out = ctx.out_dir
    tables = {t.title: t.frame for t in items if isinstance(t, Table)}
    assert list(tables) == ["Cost per training step", "Reference expectations", "Estimator error against renders",
                            "L_IR against E[L_DR]"]
    assert [f.path for f in items if isinstance(f, Figure)] == ["estimator_error.png"]
    step = pd.read_csv(out / "step_time.csv")
    shown = tables["Cost per training step"]
    numeric = [c for c in shown.columns if c != "meets_target"]
    pd.testing.assert_frame_equal(shown[numeric], step[numeric])
    # the verdicts: "yes"/"no" where a target exists (L_IR ≤ 0.2, L_DR ≤ 1 × L_R(9)), empty elsewhere
    want = {"L_IR": 0.2, "L_DR": 1.0}
    for loss, verdict, ratio in zip(shown["loss"], shown["meets_target"], step["ratio_to_lr9"]):
        assert verdict == ("" if loss not in want else "yes" if ratio <= want[loss] else "no"), loss
    err = pd.read_csv(out / "estimator_error.csv")
    refs, draws = tables["Reference expectations"], tables["Estimator error against renders"]
    assert list(refs["loss"]) == ["L_R", "L_DR"] and len(draws) == 2 * len(TINY.n_grid)
    for frame, rows in ((refs, err[err["reference"]]), (draws, err[~err["reference"]])):
        pd.testing.assert_frame_equal(frame, rows[list(frame.columns)].reset_index(drop=True))
    gap = pd.read_csv(out / "lir.csv")
    pd.testing.assert_frame_equal(tables["L_IR against E[L_DR]"], gap[list(LE.LIR_COLUMNS)])
    assert "wall_s" in gap.columns and all("wall_s" in f.columns for f in tables.values())


@pytest.mark.parametrize(("ratio", "target", "want"), [(0.2, 0.2, "yes"), (0.2000001, 0.2, "no"),
                                                       (0.0, 1.0, "yes"), (5.0, float("nan"), "")])
def test_meets_target_at_the_boundary(ratio, target, want):
    assert LE.meets_target(ratio, target) == want


def test_estimator_error_falls_with_renders_and_reference_is_consistent(measured):
    ctx, _ = measured
    err = pd.read_csv(ctx.out_dir / "estimator_error.csv")
    for loss in ("L_R", "L_DR"):
        e = err[(err["loss"] == loss) & ~err["reference"]].set_index("n_renders")
        ref = err[(err["loss"] == loss) & err["reference"]].iloc[0]
        assert ref["reference_stderr"] > 0 and int(ref["n_renders"]) >= TINY.n_ref
        assert list(e.index) == list(TINY.n_grid)
        # 81 renders estimate E[L] better than 3 (n = 1 has no directional pair: biased, not only noisy)
        assert e.loc[81, "rms_error"] < e.loc[3, "rms_error"], loss
        assert e.loc[81, "rel_rms_error"] == pytest.approx(e.loc[81, "rms_error"] / ref["reference_mean"])
    assert (ctx.out_dir / "estimator_error.png").stat().st_size > 1000


def test_lir_rows_match_the_closed_form_by_hand_and_the_terms_add_up(measured):
    ctx, _ = measured
    gap = pd.read_csv(ctx.out_dir / "lir.csv")
    target = LE._synthetic_maps(TINY.batch, TINY.resolution, torch.Generator().manual_seed(ctx.seed))
    for alpha, rows in gap.groupby("alpha"):
        pred = LE.corrupt(target, alpha)
        rows = rows.set_index("term")
        r = lambda x: x.clamp_min(0.01)  # noqa: E731  (L_IR's stated floors)
        by_hand = {
            "normal": (pred["normal"] - target["normal"]).abs().mean(),
            "diffuse": (pred["diffuse"] - target["diffuse"]).abs().mean() / math.pi,
            "roughness": (2 * (1 / r(target["roughness"]) ** 2 - 1 / r(pred["roughness"]) ** 2).abs()
                          + 2 / 3 * (r(target["roughness"]) ** 4 - r(pred["roughness"]) ** 4).abs()).mean(),
            "specular": (pred["specular"].clamp_min(1e-3).log()
                         - target["specular"].clamp_min(1e-3).log()).abs().mean(),
        }
        for term, v in by_hand.items():
            assert rows.loc[term, "L_IR"] == pytest.approx(v.item(), rel=1e-5), term
        assert rows.loc["total", "L_IR"] == pytest.approx(sum(v.item() for v in by_hand.values()), rel=1e-5)
        # E[L_DR] is linear in its terms, and every row draws the same configurations (one seed per α):
        # the total's estimate is the sum of the per-term ones to rounding
        terms = rows.drop(index="total")
        assert rows.loc["total", "E_LDR_mc"] == pytest.approx(terms["E_LDR_mc"].sum(), rel=1e-6)
        assert rows["gap"].tolist() == pytest.approx((rows["L_IR"] - rows["E_LDR_mc"]).tolist(), rel=1e-12, abs=1e-12)
        assert rows.loc["total", "E_LDR_coincident"] == pytest.approx(terms["E_LDR_coincident"].sum(), rel=1e-6)
        # the decomposition adds up: formula + transform + sampling = the whole gap
        parts = rows["gap_formula"] + rows["gap_transform"] + rows["gap_sampling"]
        assert parts.tolist() == pytest.approx(rows["gap"].tolist(), rel=1e-9, abs=1e-9)
        # the stages of the roughness term: exact ≤ … the linearised integral ≤ its bound (= L_IR's term); the
        # printed eq. 20 (a factor 2 lost) is smaller still than the correct linearisation here
        rr = rows.loc["roughness"]
        assert rr["eq20_linearised"] <= rr["L_IR"] * (1 + 1e-9) and rr["eq20_printed"] < rr["eq20_linearised"]
        assert rr["gap_linearisation"] + rr["gap_bound"] == pytest.approx(rr["gap_formula"], rel=1e-12)
        # eq. 17's normal and diffuse stages are L_IR's own terms (the L1 substitute, and exact)
        assert rows.loc["normal", "eq18_exact"] == pytest.approx(rows.loc["normal", "L_IR"], rel=1e-5)
        assert rows.loc["diffuse", "eq18_exact"] == pytest.approx(rows.loc["diffuse", "L_IR"], rel=1e-5)


def test_corrupt_is_the_identity_at_zero_and_moves_constant_maps():
    const = {"normal": torch.tensor([0.0, 0.0, 1.0]).view(1, 3, 1, 1).expand(1, 3, 4, 4),
             "diffuse": torch.full((1, 3, 4, 4), 0.2), "roughness": torch.full((1, 1, 4, 4), 0.3),
             "specular": torch.full((1, 3, 4, 4), 0.04)}
    same = LE.corrupt(const, 0.0)
    for k in const:
        torch.testing.assert_close(same[k], const[k])
    moved = LE.corrupt(const, 0.5)
    for k in const:
        assert (moved[k] - const[k]).abs().amin() > 1e-3, k
