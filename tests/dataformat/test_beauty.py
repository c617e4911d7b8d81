"""dataformat.beauty: the stored (exposed) beauty back to radiance through a real EXR round trip."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from dataformat import EXPOSURE_ATTRIBUTE, exposure_of, read_exr_header, read_radiance, scene_radiance, write_exr


def test_radiance_round_trip_is_exact(tmp_path):
    """A radiance image exposed by 2**stops, written with the float attribute, reads back to float32 rounding: two
    float32 multiplies, each within 2**-24 relative, so within 2**-23; bit for bit for whole stops (a power of two).
    OpenImageIO, an independent reader, sees a float attribute, not a string."""
    rng = np.random.default_rng(0)
    radiance = rng.lognormal(-2.0, 2.0, size=(5, 7, 3)).astype(np.float32)
    for stops in (-7.625, -3.0, 0.0, 3.25):
        exposed = radiance * np.float32(2.0**stops)
        path = tmp_path / f"{stops}.exr"
        write_exr(path, {c: exposed[..., i] for i, c in enumerate("RGB")},
                  attributes={EXPOSURE_ATTRIBUTE: np.float32(stops)})  # a numpy scalar is stored as a float
        got = read_radiance(path)
        np.testing.assert_allclose(got, radiance, rtol=2.0**-23, atol=0)
        assert np.array_equal(got, radiance) or stops != int(stops)
        _, attrs = read_exr_header(path)
        assert attrs[EXPOSURE_ATTRIBUTE] == stops and isinstance(attrs[EXPOSURE_ATTRIBUTE], float)
        spec = oiio.ImageInput.open(str(path)).spec()
        assert [str(a.type) for a in spec.extra_attribs if a.name == EXPOSURE_ATTRIBUTE] == ["float"]


def test_exposure_absent_and_malformed(tmp_path):
    """No attribute: 0 stops (a beauty stored as rendered); a string (early builds) or NaN is an error naming it."""
    ch = {c: np.ones((2, 2), np.float32) for c in "RGB"}
    assert np.array_equal(scene_radiance(ch, {}), np.ones((2, 2, 3), np.float32))
    with pytest.raises(ValueError, match=r"f\.exr: exposure_stops = '1\.25': expected a finite float"):
        exposure_of({EXPOSURE_ATTRIBUTE: "1.25"}, where="f.exr")
    with pytest.raises(ValueError, match="exposure_stops = nan"):
        scene_radiance(ch, {EXPOSURE_ATTRIBUTE: float("nan")})
    with pytest.raises(ValueError, match=r"frame: no beauty \(channels \['B'\] missing"):
        scene_radiance({"R": ch["R"], "G": ch["G"]}, {})


def test_exposure_record_first_writer_wins(tmp_path):
    """A scene's exposure record: absent -> None; the first record for a key stays (a second writer gets its stops
    back); another key (a changed scene) or a damaged file is replaced; no temporary is left."""
    from dataformat import layout
    from dataformat.beauty import EXPOSURE_FILE, record_exposure, recorded_exposure

    assert recorded_exposure(tmp_path, "k1") is None
    assert record_exposure(tmp_path, "k1", 1.25) == 1.25
    assert record_exposure(tmp_path, "k1", 1.375) == 1.25  # a second process metering the same scene adopts it
    assert recorded_exposure(tmp_path, "k1") == 1.25 and recorded_exposure(tmp_path, "k2") is None
    assert record_exposure(tmp_path, "k2", -2.0) == -2.0 and recorded_exposure(tmp_path, "k2") == -2.0
    (tmp_path / EXPOSURE_FILE).write_text('{"key": "k2", "sto')  # torn by hand
    assert recorded_exposure(tmp_path, "k2") is None and record_exposure(tmp_path, "k2", 0.5) == 0.5
    assert sorted(p.name for p in tmp_path.iterdir()) == [EXPOSURE_FILE]
    assert layout.exposure_file("room_0003") == f"scenes/room_0003/{EXPOSURE_FILE}"
