"""generator.pipeline.compare (``python -m generator compare A B``): two builds agree in their labels, the beauty
within a tolerance; each difference is named with its file and channel."""

import numpy as np
from export_fixtures import make_dataset

from dataformat import layout, read_exr, read_exr_header, write_exr
from generator.__main__ import main
from generator.pipeline.compare import compare_builds


def _rewrite(root, rel, change):
    """Rewrite one frame EXR with ``change(channels)`` applied (its header's attributes kept)."""
    ch = read_exr(root / rel)
    change(ch)
    write_exr(root / rel, ch, attributes=read_exr_header(root / rel)[1] or None)


def test_two_builds_of_one_definition_agree_and_beauty_noise_is_tolerated(tmp_path, capsys):
    a, b = make_dataset(tmp_path / "a"), make_dataset(tmp_path / "b")
    res = compare_builds(a, b)
    assert res.agree and res.frames == 6 and res.label_channels > 6 * 4 and res.beauty_max_rel == 0.0
    rel = layout.frame_file("room_0000", 1)
    _rewrite(b, rel, lambda ch: ch.update(R=ch["R"] * np.float32(1 + 1e-5)))
    res = compare_builds(a, b)
    assert res.agree and 0 < res.beauty_max_rel < 1e-4
    assert main(["compare", str(a), str(b)]) == 0
    assert "agree: 6 frames" in capsys.readouterr().out


def test_a_label_pixel_or_a_scene_file_that_differs_is_named(tmp_path, capsys):
    a, b = make_dataset(tmp_path / "a"), make_dataset(tmp_path / "b")
    rel = layout.frame_file("room_0001", 0)

    def poke(ch):
        ch["depth.Z"][2, 3] += 1

    _rewrite(b, rel, poke)
    cams = b / layout.cameras_file("room_0000")
    cams.write_text(cams.read_text().replace('"width": 8', '"width": 8 '))
    res = compare_builds(a, b)
    assert f"{rel}: depth.Z differs at 1 pixels, first (row 2, col 3)" in res.differences[-1]
    assert f"{layout.cameras_file('room_0000')}: differs" in res.differences
    assert main(["compare", str(a), str(b)]) == 1
    assert "differ in 2 place(s)" in capsys.readouterr().err
