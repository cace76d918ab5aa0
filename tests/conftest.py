"""Shared test configuration and fixtures.

Tests marked ``slow`` (long fuzzing, a million-cycle leak loop, the
GIL-progress measurement) are deselected unless the run selects markers
itself: ``python -m pytest -m slow`` runs them, plain ``python -m pytest``
does not.  Deselected, not skipped: they do not appear as skips hiding
anything in the default summary.

Fixtures: ``rng``, a NumPy generator seeded from the test's id (each test
draws its own reproducible data, whatever else runs).  Random transforms come
from ``helpers.random_tf``.
"""

import zlib

import numpy as np
import pytest


def pytest_collection_modifyitems(config, items):
    if config.getoption("-m"):
        return  # an explicit marker expression decides
    keep, drop = [], []
    for item in items:
        (drop if item.get_closest_marker("slow") else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


@pytest.fixture
def rng(request):
    """A generator seeded from the test's node id: reproducible per test."""
    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))
