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

Peers: the cross-checks import their reference (Pinocchio, pytransform3d,
rosbags, ...) with ``pytest.importorskip`` and skip, naming the
``test-peers`` extra, where it is not installed.  With
``NINPOS_REQUIRE_PEERS=1`` (as CI runs) a missing peer is a failure instead:
the run stops at once if any module of the ``test-peers`` extra does not
import (or dm_control's MJCF files, ``pip install --no-deps dm-control``, are
missing), and an ``importorskip`` that would skip fails its test (or module).
Skips for other reasons (a SciPy without ``RigidTransform``, a URDF
Pinocchio refuses) stay skips.
"""

import importlib
import importlib.metadata
import importlib.util
import os
import re
import zlib

import numpy as np
import pytest

#: Distributions of the test-peers extra imported under another name.
_IMPORT_NAME = {"pin": "pinocchio", "example-robot-data": "example_robot_data"}


def _peer_modules(rootpath):
    """Import names of the ``test-peers`` extra: from the pyproject.toml
    beside the tests where Python reads TOML (3.11+), else from ninpos's
    installed metadata."""
    try:
        import tomllib

        with open(rootpath / "pyproject.toml", "rb") as f:
            dists = tomllib.load(f)["project"]["optional-dependencies"]["test-peers"]
    except (ImportError, OSError, KeyError):
        try:
            requires = importlib.metadata.requires("ninpos") or []
        except importlib.metadata.PackageNotFoundError:
            requires = []
        dists = [r for r in requires
                 if re.search(r"""extra\s*==\s*['"]test-peers['"]""", r)]
    mods = []
    for req in dists:
        dist = re.match(r"[A-Za-z0-9_.-]+", req).group(0).lower()
        mods.append(_IMPORT_NAME.get(dist, dist.replace("-", "_")))
    return mods


def pytest_configure(config):
    if os.environ.get("NINPOS_REQUIRE_PEERS") != "1":
        return
    mods = _peer_modules(config.rootpath)
    if not mods:
        raise pytest.UsageError("NINPOS_REQUIRE_PEERS=1, but neither pyproject.toml nor "
                                "ninpos's installed metadata names a test-peers extra")
    missing = []
    for mod in mods:
        if mod == "example_robot_data":     # data, no module: the URDF folder
            from ninpos.urdf import example_robots

            if example_robots() is None:
                missing.append("example-robot-data (its robots folder is not found)")
            continue
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            missing.append(f"{mod} ({exc})")
    if "mujoco" in mods and importlib.util.find_spec("dm_control") is None:
        # the MuJoCo cross-check's files (dm_control is not imported)
        missing.append("dm_control's MJCF files (pip install --no-deps dm-control)")
    if missing:
        raise pytest.UsageError("NINPOS_REQUIRE_PEERS=1, but these peers do not import: "
                                + "; ".join(missing)
                                + " (pip install 'ninpos[test-peers]')")
    skip_if_missing = pytest.importorskip

    def importorskip_or_fail(modname, *args, **kwargs):
        try:
            return skip_if_missing(modname, *args, **kwargs)
        except pytest.skip.Exception as exc:
            pytest.fail(f"NINPOS_REQUIRE_PEERS=1: {modname} is required: {exc}", pytrace=False)

    pytest.importorskip = importorskip_or_fail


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
