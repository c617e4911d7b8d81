"""The renderer interface: open a scene spec, render its frames → ``{channel: (H, W) float32}``.

Channels are the dataset's (``dataformat.PASS_CHANNELS``: ``R G B``, ``depth.Z``, ``normal.X`` …,
``instance.Y``); a renderer's own names stay inside its package (Blender's: ``generator.render.blender.channels``).
The worker (``generator.pipeline.worker``) is the process loop around it: it asks an :class:`OpenScene` for each frame's
beauty and labels, exposes the beauty, and writes the EXR and preview. Poses, intrinsics and the pass layout are
exported from the spec, never read back from a renderer.

No renderer is imported here: the Blender one is ``generator.render.blender.renderer.BlenderRenderer``
(importing it imports bpy).
"""

from __future__ import annotations

from types import TracebackType
from typing import Protocol

import numpy as np

from generator.spec import SceneSpec

Channels = dict[str, np.ndarray]
"""``{channel: (H, W) float32}`` in the dataset's channel names (``dataformat.PASS_CHANNELS``)."""


class OpenScene(Protocol):
    """One scene spec, built in a renderer (``Renderer.open``): renders its frames until closed.

    ``device`` is the device it renders on (``"cpu"``, or ``"gpu:<backend>"``; ``"cpu"`` where a GPU was asked
    for and none was found). A context manager: ``with renderer.open(spec) as scene: ...`` closes it.
    """

    device: str

    def beauty(self, frame: int, *, instance: bool = False) -> Channels:
        """Frame ``frame``'s beauty: ``R G B`` linear radiance, not exposed; with ``instance`` also ``instance.Y``
        (the object index, for exposure metering), whatever the spec's passes. Rooms only."""
        ...

    def labels(self, frame: int) -> Channels:
        """Frame ``frame``'s label channels: those of ``spec.passes`` other than ``rgb``, each the first hit of
        the ray through the pixel centre."""
        ...

    def close(self) -> None:
        """Free what the scene holds (temp files, the renderer's session)."""
        ...

    def __enter__(self) -> OpenScene: ...

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None: ...


class Renderer(Protocol):
    """Builds scene specs for rendering: ``open(spec, device=...)`` → an :class:`OpenScene`.

    ``spec`` is a validated ``RoomSceneSpec`` or ``FlatSceneSpec``; its ``passes`` decide what the labels hold
    (a caller rendering other passes than the plan hands in ``dataclasses.replace(spec, passes=...)``). After
    ``open`` the scene is ready: its first render pays no one-off set-up (so each frame's seconds are its own).
    Raises ValueError for a device other than ``"cpu"`` or ``"gpu"`` or a spec the renderer cannot build.
    """

    def open(self, spec: SceneSpec, *, device: str = "cpu") -> OpenScene: ...


def frame_seed(spec: SceneSpec, frame: int) -> int:
    """Render seed of a frame: the spec's ``render.cycles_seed`` plus the frame index, mod 2³¹ − 1 (the same in
    every process, so a frame re-rendered elsewhere gets the same noise)."""
    return (int(spec.render.cycles_seed) + int(frame)) % (2**31 - 1)
