"""dataformat.exr: round trip against OpenImageIO (an independent reader), header attributes, bad files."""

import numpy as np
import pytest

from dataformat.exr import read_exr, read_exr_header, write_exr


def test_round_trip_and_openimageio_agree(tmp_path):
    import OpenImageIO as oiio

    rng = np.random.default_rng(0)
    chans = {"R": rng.random((5, 7)), "depth.Z": rng.random((5, 7)) * 1e5, "normal.X": -rng.random((5, 7))}
    path = tmp_path / "f.exr"
    write_exr(path, chans)
    back = read_exr(path)
    assert set(back) == set(chans)
    for k, v in chans.items():
        assert back[k].dtype == np.float32 and np.array_equal(back[k], v.astype(np.float32))
    img = oiio.ImageInput.open(str(path))
    spec = img.spec()
    px = img.read_image(format="float")
    img.close()
    names = list(spec.channelnames)
    for k, v in chans.items():
        assert np.array_equal(px[..., names.index(k)], v.astype(np.float32))


def test_half_channels(tmp_path):
    write_exr(tmp_path / "h.exr", {"a": np.full((2, 2), 1 / 3), "b": np.full((2, 2), 1 / 3)}, half=("a",))
    back = read_exr(tmp_path / "h.exr")
    assert back["a"][0, 0] == np.float32(np.float16(1 / 3)) and back["b"][0, 0] == np.float32(1 / 3)


def test_attributes_round_trip(tmp_path):
    M = np.arange(16, dtype=np.float32).reshape(4, 4)
    write_exr(tmp_path / "a.exr", {"R": np.zeros((2, 3))}, attributes={"worldToCamera": M, "note": "x"})
    channels, attrs = read_exr_header(tmp_path / "a.exr")
    assert channels == ["R"] and attrs["note"] == "x" and np.array_equal(attrs["worldToCamera"], M)


def test_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.exr"):
        read_exr(tmp_path / "missing.exr")
    (tmp_path / "junk.exr").write_bytes(b"not an exr")
    with pytest.raises(ValueError, match="junk.exr: not a readable EXR"):
        read_exr(tmp_path / "junk.exr")
    with pytest.raises(ValueError, match="one shape"):
        write_exr(tmp_path / "x.exr", {"a": np.zeros((2, 2)), "b": np.zeros((2, 3))})
    with pytest.raises(ValueError, match="structural"):
        write_exr(tmp_path / "x.exr", {"a": np.zeros((2, 2))}, attributes={"channels": []})
    assert not (tmp_path / "x.exr").exists()
