"""The C headers under ``ninpos/src/`` (docs/cython_api.md, "C headers").

They are installed next to the ``.pxd`` files, so that ``ninpos.get_include()``
is the include root of both ``cimport ninpos._node`` and
``#include "ninpos/src/pos_node.h"``.  These tests run against whatever
``import ninpos`` finds: an in-place build, an editable install or an installed
wheel (``tools/check_packaging.sh`` runs them against the wheel).
"""

import os
import re
import subprocess
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ninpos
from ninpos import WCS, Affine3, Coordsys

INCLUDE = Path(ninpos.get_include())
PKG = Path(ninpos.__file__).parent
HEADERS = ["pos_status.h", "pos_acc.h", "pos_node.h", "pos_walk.h", "pos_walk_impl.h",
           "pos_cloud.h", "pos_rosmsg.h"]
EXTERN = re.compile(r'^\s*cdef extern from "([^"]+)"', re.MULTILINE)
INCLUDE_LOCAL = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


def test_headers_are_installed_next_to_the_pxd_files():
    assert PKG == INCLUDE / "ninpos"
    assert (PKG / "_node.pxd").is_file() and (PKG / "_kernels.pxd").is_file()
    for name in HEADERS:
        assert (PKG / "src" / name).is_file(), name


def test_every_extern_header_and_its_includes_resolve():
    """Each ``cdef extern from "..."`` of the installed interface files names
    a file under the include root, and each header's own ``#include "..."``
    names a sibling header (no dependence on the order of inclusion)."""
    named = set()
    for f in list(PKG.glob("*.pxd")) + list(PKG.glob("*.pyx")):
        for rel in EXTERN.findall(f.read_text()):
            assert rel.startswith("ninpos/src/"), f"{f.name}: {rel}"
            assert (INCLUDE / rel).is_file(), f"{f.name}: {rel}"
            named.add(Path(rel).name)
    assert {"pos_status.h", "pos_acc.h", "pos_node.h"} <= named
    for h in (PKG / "src").glob("*.h"):
        for rel in INCLUDE_LOCAL.findall(h.read_text()):
            assert (h.parent / rel).is_file(), f"{h.name}: {rel}"


def _cc():
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    return cc.split()


@pytest.mark.skipif(os.name != "posix", reason="uses a POSIX C compiler driver")
@pytest.mark.parametrize("name", [h for h in HEADERS if h != "pos_walk_impl.h"])
def test_each_header_compiles_on_its_own(tmp_path, name):
    """A translation unit with just this header compiles without a warning."""
    src = tmp_path / "one.c"
    src.write_text(f'#include "ninpos/src/{name}"\nint main(void) {{ return 0; }}\n')
    res = subprocess.run(
        [*_cc(), "-fsyntax-only", "-Wall", "-Wextra", "-Werror", f"-I{INCLUDE}",
         f"-I{sysconfig.get_paths()['include']}", str(src)],
        capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]


@pytest.mark.skipif(os.name != "posix", reason="uses a POSIX C compiler driver")
def test_walk_template_refuses_direct_inclusion(tmp_path):
    src = tmp_path / "impl.c"
    src.write_text('#include "ninpos/src/pos_walk_impl.h"\n')
    res = subprocess.run([*_cc(), "-fsyntax-only", f"-I{INCLUDE}", str(src)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode != 0
    assert "include ninpos/src/pos_walk.h" in res.stderr


def test_internal_consumer_builds_without_header_warnings(consumer_build, internal_consumer):
    """``tests/consumer/ninpos_internal_consumer.pyx`` (the internal interface,
    ``_node`` and ``_kernels``) builds with ``include_dirs=[ninpos.get_include()]``
    and nothing else, and the headers compile into it without a warning of
    their own."""
    assert internal_consumer.__name__ == "ninpos_internal_consumer"
    assert "ninpos/src/" not in consumer_build.log, consumer_build.log[-3000:]


def _rigid(rng):
    m = np.eye(4)
    m[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    m[:3, 3] = rng.normal(size=3)
    return m


def test_consumer_sees_the_status_and_kind_values(internal_consumer):
    from ninpos._node import _get_simd

    c = internal_consumer.codes()
    assert c == dict(POS_OK=0, POS_ERR_HOP_LIMIT=1, POS_ERR_SINGULAR=2, POS_ERR_NOMEM=8,
                     POS_RIGID3=0, POS_AFFINE3=1, POS_RIGID2=3, simd=c["simd"])
    assert ("portable", "avx")[c["simd"]] == _get_simd()[1]


def test_consumer_kernels_match_numpy(internal_consumer):
    rng = np.random.default_rng(11)
    a, b = _rigid(rng), _rigid(rng)
    np.testing.assert_allclose(np.reshape(internal_consumer.compose(a.ravel(), b.ravel()),
                                          (4, 4)), a @ b, atol=1e-14)
    s = np.diag([2.0, 3.0, 0.5, 1.0])
    s[:3, 3] = [1.0, -2.0, 0.25]
    rc, inv = internal_consumer.invert_affine(s.ravel())
    assert rc == 0
    np.testing.assert_allclose(np.reshape(inv, (4, 4)), np.linalg.inv(s), atol=1e-14)
    sing = np.eye(4)
    sing[1, 1] = 0.0
    assert internal_consumer.invert_affine(sing.ravel())[0] == 2
    scaled = a.copy()
    scaled[:3, :3] *= 2.0
    assert internal_consumer.check(a.ravel(), 0) == 0
    assert internal_consumer.check(scaled.ravel(), 0) == 5
    assert internal_consumer.check(scaled.ravel(), 1) == 0


def test_consumer_reads_the_node_and_walks(internal_consumer):
    rng = np.random.default_rng(12)
    locs = [_rigid(rng) for _ in range(5)]
    cs = WCS
    for m in locs:
        cs = Coordsys(cs, m)
    f = internal_consumer.node_fields(cs)
    assert (f["kind"], f["locked"], f["has_parent"]) == (0, 0, True)
    np.testing.assert_array_equal(np.reshape(f["local"], (4, 4)), cs.tf)
    cs.lock()
    assert internal_consumer.node_fields(cs)["locked"] == 1
    cs.unlock()
    rc, m = internal_consumer.walk(cs, 5)
    assert rc == 0
    np.testing.assert_array_equal(np.reshape(m, (4, 4)), cs.tf_to_WCS())
    ref = np.linalg.multi_dot(locs)
    np.testing.assert_allclose(np.reshape(m, (4, 4)), ref, atol=1e-12)
    assert internal_consumer.walk(cs, 4) == (1, None)
    aff = Coordsys(WCS, np.diag([2.0, 1.0, 1.0, 1.0]), traits=Affine3)
    assert internal_consumer.node_fields(aff)["kind"] == 1
