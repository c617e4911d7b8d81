"""The camera the generator writes into each room frame's EXR header, on the tiny dataset (Blender).

Every pixel with depth is back-projected with cameras.json (OpenCV K, T_world_cam) to a world point;
projecting that point with the header's ``worldToNDC`` the way OpenEXR defines it (Imath row vector,
divide by w, NDC (0, 0)-(1, 1) the image's outer corners) must land on the pixel's centre, and
``worldToCamera`` must give the depth as its z (OpenEXR camera: x right, y up, z forward).
"""

import numpy as np
import pytest

from dataformat import latest_records, read_cameras, read_exr, read_exr_header, read_manifest

pytestmark = [pytest.mark.blender, pytest.mark.slow]


def test_header_camera_reprojects_every_pixel(tiny_dataset):
    records = [r for r in latest_records(read_manifest(tiny_dataset / "manifest.jsonl", strict=True)).values()
               if r.family == "room"]
    assert records
    for r in records:
        cams = read_cameras(tiny_dataset / "scenes" / r.scene_id / "cameras.json")
        K, T = cams.K, cams.T_world_cam[r.frame]
        depth = read_exr(tiny_dataset / r.file)["depth.Z"].astype(np.float64)
        row, col = np.nonzero(depth > 0)
        z = depth[row, col]
        p_cam = np.stack([(col - K[0, 2]) / K[0, 0] * z, (row - K[1, 2]) / K[1, 1] * z, z], -1)  # (M, 3)
        p_world = p_cam @ T[:3, :3].T + T[:3, 3]
        _, attrs = read_exr_header(tiny_dataset / r.file)
        hom = np.concatenate([p_world, np.ones((len(z), 1))], -1)  # (M, 4) row vectors
        ndc = hom @ attrs["worldToNDC"].astype(np.float64)
        u, v = ndc[:, 0] / ndc[:, 3], ndc[:, 1] / ndc[:, 3]
        # float32 matrices, points up to ~6 m away: within a thousandth of a pixel
        assert np.abs(u * cams.width - 0.5 - col).max() < 1e-3 and np.abs(v * cams.height - 0.5 - row).max() < 1e-3
        cam = hom @ attrs["worldToCamera"].astype(np.float64)
        assert np.allclose(cam[:, 2] / cam[:, 3], z, atol=1e-5)
        assert np.allclose(cam[:, 1], -p_cam[:, 1], atol=1e-5)  # y up
        assert np.allclose(attrs["intrinsics"], K, rtol=1e-7)
