"""Shared test configuration and fixtures.

Tests marked ``slow`` (long fuzzing, a million-cycle leak loop, the
GIL-progress measurement) are deselected unless the run selects markers
itself: ``python -m pytest -m slow`` runs them, plain ``python -m pytest``
does not.  Deselected, not skipped: they do not appear as skips hiding
anything in the default summary.

Fixtures: ``rng``, a NumPy generator seeded from the test's id (each test
draws its own reproducible data, whatever else runs).  Random transforms come
from ``helpers.random_tf``.  ``consumer_build`` builds the Cython consumers of
``tests/consumer/`` once per session (``tests/consumer/build.py``);
``consumer`` (the public C API) and ``internal_consumer`` (the internal
``_node`` / ``_kernels`` interface) are its two modules, shared by
``test_cython_api.py``, ``test_headers.py`` and the benchmark smoke test.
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


@pytest.fixture(scope="session")
def consumer_build(tmp_path_factory):
    """The consumers of ``tests/consumer/``, built once: modules and build log."""
    from consumer.build import build

    try:
        return build(tmp_path_factory.mktemp("ninpos_consumers"))
    except RuntimeError as exc:
        pytest.fail(str(exc))


@pytest.fixture(scope="session")
def consumer(consumer_build):
    """``tests/consumer/ninpos_consumer.pyx``: the public C API, as a user builds it."""
    return consumer_build.modules["ninpos_consumer"]


@pytest.fixture(scope="session")
def internal_consumer(consumer_build):
    """``tests/consumer/ninpos_internal_consumer.pyx``: the internal interface."""
    return consumer_build.modules["ninpos_internal_consumer"]


@pytest.fixture
def sigint():
    """Ctrl-C reaches Python during the test: SIGINT handled by
    ``signal.default_int_handler`` (a process started in the background of a
    non-interactive shell, as CI may be, inherits SIGINT ignored, and then
    ``_thread.interrupt_main`` does nothing)."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)
