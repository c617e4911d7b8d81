"""Root conftest: the docstring examples of the packages run as tests (``pytest --doctest-modules``).

``torch`` and ``np`` are in every example's namespace (kornia's conftest does the same), so an example
shows the call, not its imports.
"""

import numpy as np
import pytest
import torch


@pytest.fixture(autouse=True)
def _doctest_namespace(doctest_namespace):
    doctest_namespace["torch"] = torch
    doctest_namespace["np"] = np
