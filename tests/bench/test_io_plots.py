"""bench.io and bench.plots: atomic tidy writers and the line-plot helper."""

import matplotlib
import matplotlib.axes
import numpy as np
import pandas as pd
import pytest

from bench.io import read_csv, save_figure, write_csv, write_json
from bench.plots import new_figure, plot_lines


def test_csv_round_trip_and_missing(tmp_path):
    df = pd.DataFrame({"loss": ["L1", "L_R"], "ssim": [0.5, 0.25], "wall_s": [1.0, np.nan]})
    write_csv(tmp_path / "t" / "a.csv", df)
    pd.testing.assert_frame_equal(read_csv(tmp_path / "t" / "a.csv"), df)
    assert [p.name for p in (tmp_path / "t").iterdir()] == ["a.csv"]
    with pytest.raises(FileNotFoundError, match=r"b\.csv: missing \(has the t track run\?\)"):
        read_csv(tmp_path / "t" / "b.csv")


def test_json_refuses_nan(tmp_path):
    write_json(tmp_path / "ok.json", {"b": [1], "a": None})
    assert (tmp_path / "ok.json").read_text() == '{\n  "a": null,\n  "b": [\n    1\n  ]\n}\n'
    with pytest.raises(ValueError, match="NaN"):
        write_json(tmp_path / "bad.json", {"x": float("nan")})


def _png_size(path):
    import OpenImageIO as oiio

    img = oiio.ImageInput.open(str(path))
    spec = img.spec()
    img.close()
    return spec.width, spec.height


def test_plot_lines_panels_and_lines(tmp_path, monkeypatch):
    df = pd.DataFrame({"step": [1, 2, 1, 2, 1, 2], "err": [3.0, 2.0, 4.0, 1.0, 5.0, 0.5],
                       "method": ["a", "a", "b", "b", "a", "a"], "room": ["r0"] * 4 + ["r1"] * 2})
    drawn = []
    real_plot = matplotlib.axes.Axes.plot
    monkeypatch.setattr(matplotlib.axes.Axes, "plot", lambda ax, *a, **k: drawn.append(k["label"]) or
                        real_plot(ax, *a, **k))
    path = plot_lines(df, "step", "err", tmp_path / "p.png", group="method", panel="room", logy=True)
    assert drawn == ["a", "b", "a"]  # one line per (panel, method)
    w, h = _png_size(path)
    assert (w, h) == (int(2 * 5.0 * 110), int(3.6 * 110))  # two panels side by side at 110 dpi
    with pytest.raises(KeyError, match=r"\['nope'\]"):
        plot_lines(df, "step", "nope", tmp_path / "q.png")
    assert not (tmp_path / "q.png").exists()


def test_save_figure_keeps_format(tmp_path):
    fig, axes = new_figure(1)
    axes[0, 0].plot([0, 1], [0, 1])
    save_figure(fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
