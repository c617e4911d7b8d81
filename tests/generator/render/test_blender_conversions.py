"""Pure-numpy parts of the Blender half (no bpy): camera conventions, pass conversion, sRGB, atomic writes."""

from __future__ import annotations

import numpy as np
import pytest

from generator.pipeline.worker import srgb8
from generator.render.blender.channels import label_channels
from generator.spec.camera import CV_FROM_BLENDER, blender_matrix_world, intrinsics, normals_world_to_cam


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


class TestCamera:
    def test_intrinsics_analytic(self):
        # 50 mm on a 36 mm sensor, 640 px wide: fx = 50/36·640; OpenCV centre of a 640×480 image: (319.5, 239.5)
        K = intrinsics(50.0, 36.0, 640, 480)
        assert np.allclose(K, [[50 / 36 * 640, 0, 319.5], [0, 50 / 36 * 640, 239.5], [0, 0, 1]], rtol=1e-15)

    def test_intrinsics_bad_input(self):
        with pytest.raises(ValueError, match="lens_mm > 0"):
            intrinsics(0.0, 36.0, 64, 48)

    def test_blender_axes(self):
        """An OpenCV camera looking along world +y with x right = world +x, y down = world −z."""
        T = np.eye(4)
        T[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # columns: x_cam, y_cam, z_cam in world
        M = blender_matrix_world(T)
        assert np.allclose(M[:3, 2], [0, -1, 0])  # Blender looks down its local −z: −M[:, 2] = +y (forward)
        assert np.allclose(M[:3, 1], [0, 0, 1])  # Blender's camera up (+y) is world up
        assert np.allclose(blender_matrix_world(M), T) and np.allclose(CV_FROM_BLENDER @ CV_FROM_BLENDER, np.eye(4))

    def test_normals_world_to_cam(self):
        T = np.eye(4)
        T[:3, :3] = _rot_z(0.7) @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
        rng = np.random.default_rng(0)
        n_world = rng.normal(size=(5, 4, 3))
        n_world /= np.linalg.norm(n_world, axis=-1, keepdims=True)
        n_world[0, 0] = 0.0  # background
        n_cam = normals_world_to_cam(n_world, T)
        for i in range(5):  # naive loop reference: R^T n
            for j in range(4):
                expected = T[:3, :3].T @ n_world[i, j]
                assert np.allclose(n_cam[i, j], expected, atol=1e-12)


def test_label_channels_conversion():
    H, W = 2, 3
    T = np.eye(4)
    T[:3, :3] = _rot_z(np.pi / 2)
    raw = {
        "Depth.Z": np.array([[1.5, 1e10, 2.0], [3.0, 4.0, 1e10]], np.float32),
        "Normal.X": np.ones((H, W), np.float32),
        "Normal.Y": np.zeros((H, W), np.float32),
        "Normal.Z": np.zeros((H, W), np.float32),
        "Object Index.X": np.array([[1, 0, 2], [2, 3, 0]], np.float32),
        "Emission.R": np.array([[0, 2, 0], [0, 0, 0]], np.float32),
        "Emission.G": np.zeros((H, W), np.float32),
        "Emission.B": np.zeros((H, W), np.float32),
        "emitter.X": np.array([[0, 0, 0], [0, 1, 0]], np.float32),
        "roughness.X": np.full((H, W), 0.25, np.float32),
    }
    out = label_channels(raw, ["depth", "normal", "roughness", "emitter", "instance"], T)
    assert sorted(out) == sorted(
        ["depth.Z", "normal.X", "normal.Y", "normal.Z", "roughness.Y", "emitter.Y", "instance.Y"]
    )
    assert np.array_equal(out["depth.Z"], [[1.5, 0, 2.0], [3.0, 4.0, 0]])  # no hit -> 0
    # world +x seen by a camera rotated +90° about z: camera x axis = world +y, camera y axis = world −x
    assert np.allclose(np.stack([out[f"normal.{c}"] for c in "XYZ"], -1), [0.0, -1.0, 0.0], atol=1e-7)
    assert np.array_equal(out["emitter.Y"], [[0, 1, 0], [0, 1, 0]])  # light (Emission) or emissive AOV
    assert np.array_equal(out["instance.Y"], raw["Object Index.X"])
    assert all(v.dtype == np.float32 for v in out.values())


def test_srgb8_reference_points():
    # IEC 61966-2-1: linear 0.0031308 -> 0.04045 (the knee), 0.5 -> 0.7354, 0.18 -> 0.4614; clip outside [0, 1]
    x = np.array([-1.0, 0.0, 0.0031308, 0.18, 0.5, 1.0, 7.0])
    assert srgb8(x).tolist() == [0, 0, round(0.04045 * 255), round(0.46135 * 255), round(0.73536 * 255), 255, 255]
