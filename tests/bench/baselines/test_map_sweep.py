"""bench.baselines.map_sweep: the merge sweep scores as the geometry track does, and its ceilings nest."""

import numpy as np

from bench.baselines.map_sweep import sweep
from bench.metrics.mapquality import accuracy_completeness
from bench.metrics.surface_samples import MAP_THRESHOLD_M, surface_samples
from bench.tracks.geometry import _merging, _synthetic_sequence


def test_sweep_rows_and_ceilings():
    df = sweep([(24, 32)], 4, [0.02, 0.2], [False, True], ceiling=True)
    ceil = df[df["method"].str.startswith("unfused")].set_index("method")
    central, one_sided, every = (ceil.loc[f"unfused: {k}"] for k in ("central normals", "one-sided normals",
                                                                       "every pixel"))
    # nested point sets (central ⊂ one-sided ⊂ every pixel): points and recall can only grow
    assert central["points"] < one_sided["points"] < every["points"] == 4 * 24 * 32
    assert central["recall"] <= one_sided["recall"] <= every["recall"]
    merge = df[df["method"] == "merge"]
    for side in (False, True):
        rows = merge[merge["one_sided"] == side].sort_values("radius_m")
        assert rows["points"].is_monotonic_decreasing and len(rows) == 2  # a larger radius keeps fewer points
        # no fused map of these pixels is more complete than the pixels themselves
        assert (rows["recall"] <= (one_sided if side else central)["recall"] + 1e-12).all()


def test_sweep_scores_like_the_track():
    # the row equals PointFusion run with the track's options and scored with the track's ground truth
    from bench.baselines.map_sweep import _frames
    from method.fusion.pointfusion import PointFusion

    seq = _synthetic_sequence(24, 32, 3)
    pcs, _ = PointFusion(odom="gt", **_merging(0.02, one_sided_normals=True))(_frames(seq))
    n = int(pcs.num_points_per_pointcloud()[0])
    q = accuracy_completeness(pcs.points_padded[0, :n].detach().double().numpy(), surface_samples(seq, 3),
                              MAP_THRESHOLD_M)
    row = sweep([(24, 32)], 3, [0.02], [True]).iloc[0]
    assert row["points"] == n and np.isclose(row["recall"], q.recall) and np.isclose(row["precision"], q.precision)
    assert np.isclose(row["accuracy_mean_m"], q.accuracy_mean_m)
    # the unfused pixels of exact depth lie on the surface (float32 vertices: ~µm); the fused map is as near
    ceil = sweep([(24, 32)], 3, [], [True], ceiling=True).set_index("method")
    assert (ceil["surface_error_mean_m"] < 1e-5).all(), ceil
    assert 0 <= row["surface_error_mean_m"] < row["accuracy_mean_m"]


def test_sweep_crease_mask_rows():
    # one row per crease setting; the mask only takes crease pixels out of the map, so it keeps fewer points
    df = sweep([(24, 32)], 3, [0.02], [True], crease_degs=(30.0, None))
    masked, plain = df.iloc[0], df.iloc[1]
    assert masked["crease_deg"] == 30.0 and np.isnan(plain["crease_deg"])
    assert masked["points"] < plain["points"] and masked["recall"] <= plain["recall"]
