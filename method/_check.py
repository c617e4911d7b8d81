"""The one shape-check helper (house style §3).

``check_shape(x, "B N 3", name="points")`` checks the number of dimensions and every numeric entry;
letters only document. A leading ``*`` allows any number of leading dimensions (``"* 3"``).
Checks can be switched off with ``METHOD_CHECKS=0`` or ``python -O``.
"""

from __future__ import annotations

import os

import torch

CHECKS_ENABLED = __debug__ and os.environ.get("METHOD_CHECKS", "1") != "0"


def check_shape(x: torch.Tensor, shape: str, name: str = "tensor") -> None:
    """Raise ``ValueError`` naming ``name`` unless ``x`` has the layout ``shape``.

    Args:
        x: tensor to check.
        shape: space-separated dims; integers are enforced, letters are documentation,
            a leading ``*`` matches any number (>= 0) of leading dims.
        name: argument name used in the error message.

    Example:
        >>> check_shape(torch.zeros(2, 5, 3), "B N 3", "points")
        >>> check_shape(torch.zeros(7, 3), "* 3", "vectors")
    """
    if not CHECKS_ENABLED:
        return
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor of shape ({shape}), got {type(x).__name__}")
    dims = shape.split()
    expected = f"{name}: expected shape ({', '.join(dims)}), got {tuple(x.shape)}"
    if dims and dims[0] == "*":
        dims = dims[1:]
        if x.dim() < len(dims):
            raise ValueError(expected)
        tail = x.shape[x.dim() - len(dims):]
    else:
        if x.dim() != len(dims):
            raise ValueError(expected)
        tail = x.shape
    for want, got in zip(dims, tail):
        if want.isdigit() and int(want) != got:
            raise ValueError(expected)


def check_same_device_dtype(name_a: str, a: torch.Tensor, name_b: str, b: torch.Tensor) -> None:
    """Raise ``ValueError`` unless ``a`` and ``b`` share device and dtype."""
    if not CHECKS_ENABLED:
        return
    if a.device != b.device:
        raise ValueError(f"{name_b}: expected device {a.device} (as {name_a}), got {b.device}")
    if a.dtype != b.dtype:
        raise ValueError(f"{name_b}: expected dtype {a.dtype} (as {name_a}), got {b.dtype}")


def check_finite(x: torch.Tensor, name: str = "tensor") -> None:
    """Raise ``ValueError`` if ``x`` holds NaN or infinity."""
    if not CHECKS_ENABLED:
        return
    if not torch.isfinite(x).all():
        bad = (~torch.isfinite(x)).sum().item()
        raise ValueError(f"{name}: expected finite values, found {bad} NaN/inf entries")
