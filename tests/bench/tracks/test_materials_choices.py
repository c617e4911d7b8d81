"""bench.tracks.materials_choices on a tiny flat dataset: one run's row (its val SSIM, the references) and the
step-cost mode."""

from __future__ import annotations

import json

import pytest
import torch
from test_materials_track import write_flat_dataset  # the same dir: pytest puts it on sys.path

from bench.tracks.materials_choices import main


@pytest.fixture(autouse=True)
def _threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)  # main() sets one thread


def test_one_run_reports_val_ssim_and_references(tmp_path, capsys):
    write_flat_dataset(tmp_path / "data", n_train=3, n_test=1, n_val=2, size=24)
    csv = tmp_path / "rows.csv"
    row = main([str(tmp_path / "data"), "--steps", "2", "--crop", "16", "--train", "2", "--val", "2", "--views", "2",
                "--widths", "4,8", "--features", "4", "--normal-weight", "10", "--csv", str(csv)])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == row
    for k in ("normal", "diffuse", "roughness", "specular", "mean", "train_mean_normal", "oracle_constant_mean"):
        assert 0.0 <= row[k] <= 1.0, k
    assert row["steps"] == 2 and row["params"] > 0 and row["cpu_s_per_step"] > 0 and csv.is_file()
    # a subset of the maps needs the map L1 (the other losses have no per-map target)
    with pytest.raises(SystemExit, match="--loss l1"):
        main([str(tmp_path / "data"), "--steps", "1", "--maps", "normal", "--loss", "rendering"])


def test_step_cost_times_every_loss_of_a_profile(tmp_path):
    write_flat_dataset(tmp_path / "data", n_train=3, n_test=1, n_val=1, size=24)
    rows = main([str(tmp_path / "data"), "--step-cost", "quick", "--steps", "1"])["step_cost"]
    assert [r["loss"] for r in rows] == ["L1", "L_R+L1", "L_R", "L_DR", "L_IR"]
    assert all(r["cpu_s_per_step"] > 0 and r["profile"] == "quick" for r in rows)
