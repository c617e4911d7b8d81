"""The docstring examples of dataformat (pyproject's testpaths collect generator, method and bench, not dataformat)."""

import doctest
import importlib
import pkgutil

import numpy as np
import pytest

import dataformat

MODULES = sorted(m.name for m in pkgutil.iter_modules(dataformat.__path__, "dataformat."))


@pytest.mark.parametrize("name", MODULES)
def test_examples(name):
    res = doctest.testmod(importlib.import_module(name), extraglobs={"np": np}, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} examples failed"
