"""Small hand-made dataset folders for the export tests (no Blender): known values, planted edge cases.

``make_dataset(root)`` writes, through dataformat's writers:

- room_0000 (train): 3 frames 8×6, passes rgb depth normal diffuse specular roughness instance + ior;
  no path rate in scene.json (the TUM export's default applies);
- room_0001 (test): 2 frames 8×6, rgb depth normal diffuse specular roughness instance + emitter;
  a 30 Hz path stored every 2nd pose (15 Hz);
  frame 0 plants depths 0, 13.107 m (the largest that fits 16 bits), 13.2 m and 20 m (two cut to 0);
- flat_0000 (val): one 8×8 swatch with the four maps.

Values are random (seeded) in the ranges of their passes; poses are exact rotations.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dataformat import PASS_CHANNELS, layout, write_cameras, write_exr
from dataformat.checksums import sha256_file
from dataformat.manifest import append_manifest
from dataformat.seal import seal

ROOM_PASSES = ["rgb", "depth", "normal", "diffuse", "specular", "roughness", "instance"]
FAR = {(0, 0): 0.0, (0, 1): 13.107, (0, 2): 13.2, (0, 3): 20.0}
"""room_0001 frame 0: (row, col) → depth (m); 13.2 and 20 do not fit 16 bits at 5000 per metre."""
FAR_CUT = 2


def exr_channels_oiio(path: Path) -> dict[str, np.ndarray]:
    """{channel: (H, W) float32} as OpenImageIO reads the file (a reader independent of dataformat's)."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.FLOAT)  # (H, W, C)
    return {name: px[..., i] for i, name in enumerate(buf.spec().channelnames)}


def expected_pass(ch: dict[str, np.ndarray], p: str) -> np.ndarray:
    """A pass as the exports give it: its channels stacked last, (H, W) for one channel."""
    names = PASS_CHANNELS[p]
    return ch[names[0]] if len(names) == 1 else np.stack([ch[c] for c in names], -1)


def _rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _frame_arrays(rng, passes, H, W) -> dict[str, np.ndarray]:
    ch = {}
    for p in passes:
        for c in PASS_CHANNELS[p]:
            if p == "depth":
                v = rng.uniform(0.5, 9.0, (H, W))
            elif p == "rgb":
                v = rng.uniform(0.0, 1.3, (H, W))  # linear, above 1 near lights
            elif p == "instance":
                v = rng.integers(0, 7, (H, W)).astype(float)
            elif p == "emitter":
                v = (rng.random((H, W)) < 0.2).astype(float)
            elif p == "ior":
                v = rng.uniform(1.0, 2.0, (H, W))
            elif p == "normal":
                v = rng.normal(size=(H, W))
            else:
                v = rng.random((H, W))
            ch[c] = v.astype(np.float32)
    return ch


def make_dataset(root: Path, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    scenes = [
        ("room_0000", "room", "train", 3, (6, 8), ROOM_PASSES + ["ior"], {"emitter": 0.0}, {}),
        ("room_0001", "room", "test", 2, (6, 8), ROOM_PASSES + ["emitter"], {"ior": 1.5},
         {"path_rate_hz": 30, "stride": 2}),
        ("flat_0000", "flat", "val", 1, (8, 8), ["normal", "diffuse", "roughness", "specular"],
         {"rgb": None, "depth": None, "ior": 1.45, "emitter": 0.0, "instance": 1.0}, None),
    ]
    for sid, family, split, n, (H, W), passes, implied, camera in scenes:
        sdir = root / layout.scene_dir(sid)
        sdir.mkdir(parents=True)
        passes = [p for p in PASS_CHANNELS if p in passes]  # channel order
        spec = {"family": family, "passes": passes, "implied": implied, "seed": 7}
        if camera is not None:
            spec["camera"] = camera
        else:  # a swatch names its library material (the card's materials part reads it)
            spec["material"] = {"family": "plaster", "mix": None}
        (root / layout.scene_file(sid)).write_text(json.dumps(spec, sort_keys=True))
        if family == "room":
            K = np.array([[9.0, 0.0, W / 2 - 0.5], [0.0, 9.5, H / 2 - 0.5], [0.0, 0.0, 1.0]])
            T = np.tile(np.eye(4), (n, 1, 1))
            for i in range(n):
                T[i, :3, :3], T[i, :3, 3] = _rotation(rng), rng.uniform(-3, 3, 3)
            write_cameras(root / layout.cameras_file(sid), W, H, K, T)
        for f in range(n):
            ch = _frame_arrays(rng, passes, H, W)
            if sid == "room_0001" and f == 0:
                for (r, c), d in FAR.items():
                    ch["depth.Z"][r, c] = d
            rel = layout.frame_file(sid, f)
            write_exr(root / rel, ch)
            append_manifest(root / layout.MANIFEST, {
                "scene_id": sid, "family": family, "split": split, "index": 0, "frame": f, "file": rel,
                "sha256": sha256_file(root / rel), "bytes": (root / rel).stat().st_size, "passes": passes,
                "implied": implied, "seconds": {"labels": 0.1}, "seed": 7, "width": W, "height": H,
                "ranges": {}})
    info = {"name": "hand", "definition": {"seed": 1}, "generator_version": "test", "bpy_version": None,
            "created": "today", "scenes": [],
            "passes": {fam: {"present": sorted({p for s in scenes if s[1] == fam for p in s[5]}), "left_out": [],
                             "implied": {}, "scenes_with": {}, "scenes": sum(s[1] == fam for s in scenes)}
                       for fam in ("room", "flat")}}
    seal(root, info)  # dataset.json with the seal, SHA256SUMS
    return root
