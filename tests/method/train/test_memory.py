"""method.train.memory.peak_bytes against allocations of known size (CPU; CUDA where present)."""

from __future__ import annotations

import pytest
import torch

from method.train.memory import peak_bytes

MIB = 2**20


def _chain(n: int, x: torch.Tensor) -> None:
    """n float32 tensors of x's size alive at once (no autograd: nothing else is kept)."""
    ys = [x * (i + 1) for i in range(n)]
    del ys


@pytest.mark.parametrize("where", ["cpu"] + (["cuda"] if torch.cuda.is_available() else []))
def test_peak_grows_by_one_tensor_per_link(where):
    dev = torch.device(where)
    x = torch.zeros(256, 1024, device=dev)  # 1 MiB
    got = {n: peak_bytes(lambda n=n: _chain(n, x), dev) for n in (1, 3, 5)}
    assert got[1] == pytest.approx(MIB, rel=0.01)
    assert got[5] - got[3] == pytest.approx(2 * MIB, rel=0.01)
    assert got[3] - got[1] == pytest.approx(2 * MIB, rel=0.01)


def test_a_backward_keeps_what_its_graph_saved():
    dev = torch.device("cpu")
    x = torch.zeros(256, 1024, requires_grad=True)  # 1 MiB
    # each relu saves its 1 MiB output for the backward: 4 links hold at least 4 MiB at the peak
    got = peak_bytes(lambda: torch.stack([(x * (i + 1)).relu().sum() for i in range(4)]).sum().backward(), dev)
    assert got >= 4 * MIB


def test_what_was_allocated_before_does_not_count():
    dev = torch.device("cpu")
    held = torch.ones(4 * MIB // 4)  # 4 MiB alive throughout
    assert peak_bytes(lambda: held + 0, dev) == pytest.approx(4 * MIB, rel=0.001)  # only the new result
    assert peak_bytes(lambda: None, dev) == 0


def test_a_device_that_is_neither_is_refused():
    with pytest.raises(ValueError, match="cpu or cuda"):
        peak_bytes(lambda: None, torch.device("meta"))
