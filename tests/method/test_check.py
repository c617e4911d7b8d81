"""method._check: the one shape helper — enforced numbers, documented letters, leading '*'."""

import pytest
import torch

from method._check import check_finite, check_same_device_dtype, check_shape


class TestCheckShape:
    def test_accepts_matching_shapes(self):
        check_shape(torch.zeros(2, 5, 3), "B N 3", "points")
        check_shape(torch.zeros(3), "* 3", "v")
        check_shape(torch.zeros(4, 2, 7, 3), "* 3", "v")

    @pytest.mark.parametrize(
        "shape, spec, msg",
        [
            ((2, 5, 4), "B N 3", r"points: expected shape \(B, N, 3\), got \(2, 5, 4\)"),
            ((2, 5), "B N 3", r"points: expected shape \(B, N, 3\), got \(2, 5\)"),
            ((7, 4), "* 3", r"points: expected shape \(\*, 3\), got \(7, 4\)"),
            ((), "* 3", r"points: expected shape \(\*, 3\), got \(\)"),
        ],
    )
    def test_rejects_with_name_and_expected(self, shape, spec, msg):
        with pytest.raises(ValueError, match=msg):
            check_shape(torch.zeros(shape), spec, "points")

    def test_rejects_non_tensor(self):
        with pytest.raises(TypeError, match="depth: expected a torch.Tensor"):
            check_shape([1.0, 2.0], "N", "depth")


def test_device_dtype_and_finite():
    a = torch.zeros(2)
    with pytest.raises(ValueError, match="b: expected dtype torch.float32"):
        check_same_device_dtype("a", a, "b", a.double())
    with pytest.raises(ValueError, match="depth: expected finite values, found 1 NaN/inf"):
        check_finite(torch.tensor([0.0, float("nan")]), "depth")
    check_finite(a, "a")
