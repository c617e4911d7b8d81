"""The one input check of the numpy-backed metrics: tensor/array -> finite float64 numpy of a given layout."""

from __future__ import annotations

import numpy as np
import torch

from method import check_shape


def finite_float64(x, shape: str, name: str, what: str) -> np.ndarray:
    """``x`` as a CPU float64 numpy array of layout ``shape`` with at least one row and only finite values.

    Args:
        x: tensor or array-like.
        shape: layout for :func:`method.check_shape`, e.g. ``"N 3"``.
        name: argument name for the error message.
        what: plural noun for the rows (``"points"``, ``"poses"``).
    """
    t = torch.as_tensor(x).detach().to("cpu", torch.float64)
    check_shape(t, shape, name)
    if t.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one {what[:-1]}, got 0")
    a = t.numpy()
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: expected finite {what}, found NaN/inf")
    return a
