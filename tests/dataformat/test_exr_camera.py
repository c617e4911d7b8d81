"""The camera in the EXR header (dataformat.cameras.exr_camera_attributes) against OpenEXR's definitions.

ImfStandardAttributes.h: ``worldToCamera`` maps world points to a left-handed camera space with x right,
y up and z the viewing direction; ``worldToNDC`` maps world points to NDC, x right, y down, (0, 0) and
(1, 1) the upper-left and lower-right corners of the display window (RenderMan's NDC: the outer pixel
edges); "multiply the 3D point by the worldToNDC matrix and discard the z coordinate", with Imath's
row-vector product and divide by w (``Matrix44::multVecMatrix``). The header is read back by
OpenImageIO (not by the OpenEXR binding that wrote it) and applied the Imath way, written out below;
the reference is the OpenCV projection with K and T_world_cam in float64.
"""

import numpy as np
import OpenImageIO as oiio
import pytest

from dataformat.cameras import (
    EXR_CAMERA_ATTRIBUTES,
    cameras_from_exr_attributes,
    exr_camera_attributes,
    exr_camera_problems,
)
from dataformat.exr import read_exr_header, write_exr

W, H = 64, 48


def imath_mult_vec_matrix(m: np.ndarray, p) -> np.ndarray:
    """Imath ``Matrix44::multVecMatrix``: a = x·m00 + y·m10 + z·m20 + m30, …, then divide by w."""
    x, y, z = (float(v) for v in p)
    a, b, c, w = (x * m[0][j] + y * m[1][j] + z * m[2][j] + m[3][j] for j in range(4))
    return np.array([a / w, b / w, c / w])


def header_via_oiio(path) -> dict[str, np.ndarray]:
    """The camera attributes as OpenImageIO reports them (matrix types: row-major float[16] / float[9])."""
    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        out = {}
        for a in spec.extra_attribs:
            if a.name in EXR_CAMERA_ATTRIBUTES:
                v = np.asarray(a.value, dtype=np.float64)
                out[a.name] = v.reshape(3, 3) if a.name == "intrinsics" else v.reshape(4, 4)
        return out
    finally:
        inp.close()


def random_rigid(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))  # a rotation, det +1
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = q, rng.uniform(-5, 5, 3)
    return T


def opencv_project(K, T_world_cam, p_world):
    """Reference: p_cam = R^T (p_world - t); (col, row) = (fx x/z + cx, fy y/z + cy); depth = z."""
    p_cam = T_world_cam[:3, :3].T @ (np.asarray(p_world) - T_world_cam[:3, 3])
    return (K @ (p_cam / p_cam[2]))[:2], p_cam


def test_projection_matches_opencv_through_the_header(tmp_path):
    rng = np.random.default_rng(12)
    for i in range(5):
        K = np.array([[rng.uniform(30, 90), 0, rng.uniform(20, 40)], [0, rng.uniform(30, 90), rng.uniform(15, 30)],
                      [0, 0, 1]])
        T = random_rigid(rng)
        path = tmp_path / f"{i}.exr"
        write_exr(path, {"R": np.zeros((H, W), np.float32)}, attributes=exr_camera_attributes(K, T, W, H))
        hdr = header_via_oiio(path)
        assert set(hdr) == set(EXR_CAMERA_ATTRIBUTES)
        assert np.allclose(hdr["intrinsics"], K, rtol=1e-7)
        # left-handed camera space from a right-handed world: the linear part has determinant -1
        assert np.linalg.det(hdr["worldToCamera"][:3, :3]) == pytest.approx(-1.0, abs=1e-6)
        for _ in range(20):
            p_cam_cv = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0.3, 12.0)])
            p_world = T[:3, :3] @ p_cam_cv + T[:3, 3]
            (col, row), p_cam = opencv_project(K, T, p_world)
            u, v, _ = imath_mult_vec_matrix(hdr["worldToNDC"], p_world)
            # NDC (0, 0) is the upper-left corner of pixel (0, 0), whose centre is at col = row = 0
            assert u * W - 0.5 == pytest.approx(col, abs=2e-4) and v * H - 0.5 == pytest.approx(row, abs=2e-4)
            x, y, z = imath_mult_vec_matrix(hdr["worldToCamera"], p_world)
            # OpenEXR camera: x right, y up (OpenCV's y is down), z = depth along the optical axis
            assert np.allclose([x, -y, z], p_cam, atol=2e-5 * max(1.0, np.abs(T[:3, 3]).max()))


def test_analytic_camera_and_image_corners():
    """Camera at (0, 0, 1) looking along world +x, world z up.

    OpenCV camera axes in world coordinates: x (right) = -y_w, y (down) = -z_w, z (forward) = +x_w.
    The world point (3, 0, 2) is 3 m ahead and 1 m above the optical centre: OpenEXR camera (0, +1, 3)
    (y up), pixel row cy - fy/3, column cx.
    """
    fx = fy = 48.0
    cx, cy = W / 2 - 0.5, H / 2 - 0.5
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]])
    T[:3, 3] = [0, 0, 1]
    a = {k: v.astype(np.float64) for k, v in exr_camera_attributes(K, T, W, H).items()}
    assert np.allclose(imath_mult_vec_matrix(a["worldToCamera"], [3, 0, 2]), [0, 1, 3])
    u, v, inv_z = imath_mult_vec_matrix(a["worldToNDC"], [3, 0, 2])
    assert (u * W - 0.5, v * H - 0.5) == pytest.approx((cx, cy - fy / 3)) and inv_z == pytest.approx(1 / 3)
    # the image's upper-left corner (col = row = -0.5, the outer edge of pixel (0, 0)) at depth 2 m:
    # camera (x, y) = ((-0.5 - cx)·2/fx, (-0.5 - cy)·2/fy) → NDC (0, 0); the lower-right corner → (1, 1)
    for (col, row), want in (((-0.5, -0.5), (0, 0)), ((W - 0.5, H - 0.5), (1, 1))):
        p_cam = np.array([(col - cx) * 2 / fx, (row - cy) * 2 / fy, 2.0])
        p_world = T[:3, :3] @ p_cam + T[:3, 3]
        assert imath_mult_vec_matrix(a["worldToNDC"], p_world)[:2] == pytest.approx(want, abs=1e-12)


def test_round_trip_and_problems(tmp_path):
    rng = np.random.default_rng(3)
    K = np.array([[55.0, 0, 31.5], [0, 55.0, 23.5], [0, 0, 1]])
    T = random_rigid(rng)
    path = tmp_path / "f.exr"
    write_exr(path, {"R": np.zeros((H, W), np.float32)}, attributes=exr_camera_attributes(K, T, W, H))
    _, attrs = read_exr_header(path)
    K2, T2 = cameras_from_exr_attributes(attrs)
    assert np.allclose(K2, K, rtol=1e-7) and np.allclose(T2, T, atol=1e-6)
    assert exr_camera_problems(attrs, K, T, W, H) == []

    moved = T.copy()
    moved[0, 3] += 1e-3  # 1 mm: far above float32 rounding (~6e-7 m at 5 m)
    assert any("'worldToCamera' differs" in p for p in exr_camera_problems(attrs, K, moved, W, H))
    assert any("'worldToNDC' differs" in p for p in exr_camera_problems(attrs, K, T, W + 2, H))
    assert exr_camera_problems({k: v for k, v in attrs.items() if k != "intrinsics"}, K, T, W, H) == [
        "lacks the header attribute 'intrinsics'"]
    bad = dict(attrs, worldToNDC=np.full((4, 4), np.nan, np.float32))
    assert any("'worldToNDC' differs" in p for p in exr_camera_problems(bad, K, T, W, H))
    with pytest.raises(KeyError, match="worldToCamera"):
        cameras_from_exr_attributes({"intrinsics": K})


def test_write_exr_stores_a_transposed_view_as_its_values(tmp_path):
    """The OpenEXR binding reads an attribute's buffer in memory order; write_exr must hand it C order."""
    A = np.arange(16, dtype=np.float32).reshape(4, 4)
    write_exr(tmp_path / "t.exr", {"R": np.zeros((2, 2), np.float32)}, attributes={"worldToCamera": A.T})
    assert np.array_equal(read_exr_header(tmp_path / "t.exr")[1]["worldToCamera"], A.T)
    assert np.array_equal(header_via_oiio(tmp_path / "t.exr")["worldToCamera"], A.T)
