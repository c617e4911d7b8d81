"""bench.tracks.longseq: the sequence, the per-run summary, targets and memory rows (analytic cases), and one
subprocess measurement per method family on a tiny sequence."""

import numpy as np
import pandas as pd
import pytest

from bench.protocol import measure_all
from bench.tracks import TRACKS
from bench.tracks.longseq import COLUMNS, Job, LongSeqTrack, checkpoints, sequence, summarize


def _poses(L, drift_per_frame=0.0):
    """(L, 4, 4) poses moving 1 cm along x per frame; the estimate drifts ``drift_per_frame`` m/frame along y."""
    gt = np.tile(np.eye(4), (L, 1, 1))
    gt[:, 0, 3] = 0.01 * np.arange(L)
    est = gt.copy()
    est[:, 1, 3] = drift_per_frame * np.arange(L)
    return est, gt


def test_registered_and_checkpoints():
    assert TRACKS["longseq"] == "bench.tracks.longseq:LongSeqTrack"
    assert checkpoints(24) == [0, 9, 19, 23] and checkpoints(300)[-2:] == [289, 299]


def test_summary_columns_analytic():
    # frame i takes (i + 1) ms: frames 1–10 average 6.5 ms, their median 6.5 ms; the 10 frames up to frame 100
    # (1-based: 91–100) have median 95.5 ms; the last 10 of 120: 115.5 ms; no frame 300
    s = [(i + 1) * 1e-3 for i in range(120)]
    est, gt = _poses(120, drift_per_frame=1e-3)
    r = summarize(s, est, gt, tracked=True)
    assert r["s_per_frame_1_10"] == pytest.approx(6.5e-3) and r["s_per_frame_10"] == pytest.approx(6.5e-3)
    assert r["s_per_frame_100"] == pytest.approx(95.5e-3) and np.isnan(r["s_per_frame_300"])
    assert r["s_per_frame_last"] == pytest.approx(115.5e-3)
    # 1 mm/frame of drift: every 100-frame relative pose is 10 cm off, per 100 frames 0.1 m
    assert r["drift_m_per_100"] == pytest.approx(0.1)
    # a short sequence: Δ = L − 1 = 19 frames, 19 mm, scaled to 100 frames
    est, gt = _poses(20, drift_per_frame=1e-3)
    assert summarize(s[:20], est, gt, tracked=True)["drift_m_per_100"] == pytest.approx(0.1)
    assert summarize(s[:20], gt, gt, tracked=True)["ate_m"] == pytest.approx(0.0, abs=1e-12)
    assert "ate_m" not in summarize(s[:20], est, gt, tracked=False)
    # the tracker's own seconds: frames 1 … L − 1 of odometry_s; without them (Open3D's ICP) the whole frame
    odo = [0.5e-3] * 20
    assert summarize(s[:20], est, gt, tracked=True, odometry_s=odo)["odometry_s_per_frame"] == pytest.approx(0.5e-3)
    assert summarize(s[:20], est, gt, tracked=True)["odometry_s_per_frame"] == pytest.approx(np.mean(s[1:20]))
    assert np.isnan(summarize(s[:20], est, gt, tracked=False)["odometry_s_per_frame"])


def _run(cond, method, mode="forward", **kw):
    r = {c: np.nan for c in COLUMNS} | {"condition": cond, "method": method, "mode": mode, "status": "ok",
                                        "height": 480, "width": 640, "frames": 300, "wall_s": 2.0}
    return r | kw


def test_targets_from_hand_made_rows():
    rows = [_run("exact", "ours_fusion", s_per_frame=0.05, s_per_frame_10=0.05, s_per_frame_last=0.06),
            _run("exact", "open3d_tsdf", s_per_frame=0.04, s_per_frame_10=0.04, s_per_frame_last=0.08),
            _run("exact", "ours_icp", s_per_frame=0.09, s_per_frame_10=0.03, s_per_frame_last=0.03, ate_m=0.002,
                 odometry_s_per_frame=0.03),  # the whole step (0.09 s) fuses too: the tracker's 0.03 s is compared
            _run("exact", "open3d_icp_multiscale", s_per_frame=0.04, s_per_frame_10=0.04, s_per_frame_last=0.04,
                 ate_m=0.001, odometry_s_per_frame=0.04),
            _run("exact", "ours_gradicp", "backward", s_per_frame=0.2, s_per_frame_10=0.2, s_per_frame_last=0.2,
                 ate_m=0.0012),
            _run("exact", "gradslam_fusion") | {"status": "skipped: gradslam absent"}]
    t = LongSeqTrack.targets(pd.DataFrame(rows))
    flat = t[t["target"].str.startswith("time per frame flat")].set_index("method")
    assert bool(flat.loc["ours_fusion", "met"]) and flat.loc["ours_fusion", "ratio"] == pytest.approx(1.2)
    assert not bool(flat.loc["open3d_tsdf", "met"]) and flat.loc["open3d_tsdf", "ratio"] == pytest.approx(2.0)
    assert "gradslam_fusion" not in flat.index  # a skipped run has no targets
    fusion = t[t["target"] == "fusion time per frame ≤ Open3D TSDF's"].iloc[0]
    assert fusion["ratio"] == pytest.approx(1.25) and not bool(fusion["met"])
    icp = t[t["target"] == "ICP time per frame ≤ Open3D multi-scale ICP's"].iloc[0]
    assert icp["ratio"] == pytest.approx(0.75) and not bool(icp["met"])  # faster, but at twice the ATE
    ate = t[t["target"] == "ATE ≤ 1.25× Open3D multi-scale's"].set_index("method")
    assert not bool(ate.loc["ours_icp", "met"]) and bool(ate.loc["ours_gradicp", "met"])
    assert ate.loc["ours_gradicp", "ratio"] == pytest.approx(1.2)


def test_memory_rows_linear_and_superlinear():
    frames = np.array(checkpoints(100))
    pts = 1000.0 * (frames + 1)
    lin = pd.DataFrame({"condition": "exact", "method": "a", "mode": "forward", "frame": frames, "map_points": pts,
                        "rss_mb": 100 + pts * 64 / 2**20})  # 64 B per point
    quad = lin.assign(method="b", rss_mb=100 + (pts / 1000.0) ** 2 * 64 / 2**20 * 100)  # bytes per point grow
    m = LongSeqTrack.memory_rows(pd.concat([lin, quad])).set_index("method")
    assert m.loc["a", "bytes_per_point_first_half"] == pytest.approx(64.0)
    assert m.loc["a", "ratio"] == pytest.approx(1.0) and bool(m.loc["a", "met"])
    assert m.loc["b", "ratio"] > 1.5 and not bool(m.loc["b", "met"])


def test_a_capped_method_runs_the_first_frames(tmp_path, monkeypatch):
    import bench.tracks.longseq as T

    monkeypatch.setitem(T.MAX_FRAMES, "ours_fusion", 5)
    seq = _exact_inputs(tmp_path, 24, 32, 8)
    row, frames = LongSeqTrack()._measure(Job("exact", "ours_fusion", "forward"), seq, tmp_path, None, "absent", 300)
    assert row["status"] == "ok" and row["frames"] == 5 and len(frames) == 5, row
    assert frames["position_error_m"].abs().max() == 0  # the first five true poses


def test_sequence_exact_and_structured_light():
    seqs = sequence(48, 64, 12, seed=0)
    ex, sl = seqs["exact"], seqs["structured_light"]
    assert ex["depth"].shape == sl["depth"].shape == (12, 48, 64) and ex["poses"].shape == (12, 4, 4)
    np.testing.assert_array_equal(ex["poses"], sl["poses"])
    both = (ex["depth"] > 0) & (sl["depth"] > 0)
    err = sl["depth"][both] - ex["depth"][both]
    # noisy by millimetres at 1–3 m (σ_z 1.6–13 mm, steps 3–26 mm); edge pixels shifted across a depth jump are
    # off by far more, hence the median
    assert 1e-3 < np.median(np.abs(err)) < 0.02
    assert ((ex["depth"] > 0) & (sl["depth"] == 0)).any()  # the sensor misses some depth the scene has
    np.testing.assert_array_equal(sequence(48, 64, 12, seed=0)["structured_light"]["depth"], sl["depth"])  # seeded


def _exact_inputs(tmp_path, h, w, n):
    """The exact-depth sequence (h × w × n) saved where the track reads its inputs; its arrays."""
    seq = sequence(h, w, n, seed=0)["exact"]
    (tmp_path / "inputs").mkdir()
    (tmp_path / "runs").mkdir()
    np.savez(tmp_path / "inputs" / "exact.npz", **seq)
    return seq


@pytest.mark.slow
def test_measure_runs_per_frame(tmp_path):
    seqs = {"exact": _exact_inputs(tmp_path, 48, 64, 12)}
    track = LongSeqTrack()
    rows = {}
    runs = (("ours_fusion", "backward"), ("ours_icp", "forward"), ("open3d_tsdf", "forward"),
            ("open3d_icp_multiscale", "forward"), ("gradslam_fusion", "forward"))
    measured = measure_all([Job("exact", m, d) for m, d in runs], lambda job: track._measure(
        job, seqs["exact"], tmp_path, None, "absent", 300), slots=2)  # two processes at once, as the track runs
    for job, (row, frames) in measured:
        method = job.method
        rows[method] = row
        if method != "gradslam_fusion":
            assert row["status"] == "ok", row
            assert len(frames) == 12 and (frames["wall_s"] > 0).all()
            assert frames["map_points"].notna().sum() == len(checkpoints(12))
    assert rows["ours_fusion"]["backward_s"] > 0 and rows["ours_fusion"]["map_points"] > 100
    assert rows["ours_fusion"]["surface_error_mean_m"] < 1e-3  # exact depth at the true poses
    assert rows["ours_icp"]["ate_m"] < 0.01 and rows["open3d_tsdf"]["map_points"] > 0
    assert rows["ours_icp"]["device"] == "cpu" and rows["ours_icp"]["gpu"] is None
    icp = rows["ours_icp"]  # localisation is part of the step: more than nothing, less than all of it
    assert 0 < icp["odometry_s_per_frame"] < icp["s_per_frame"], icp
    assert rows["open3d_icp_multiscale"]["odometry_s_per_frame"] == rows["open3d_icp_multiscale"]["s_per_frame"]
    assert rows["gradslam_fusion"]["status"].startswith("skipped: gradslam absent")


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="checks the message where there is no GPU")
def test_cuda_without_a_gpu_is_a_clear_error(tmp_path):
    seq = _exact_inputs(tmp_path, 24, 32, 3)
    track = LongSeqTrack()
    track.device = "cuda"
    row, frames = track._measure(Job("exact", "ours_fusion", "forward"), seq, tmp_path, None, "absent", 300)
    assert frames is None and "options.device: cuda requested, but torch sees no CUDA device" in row["status"], row
