"""Regression tests for the fast paths: the in-place read of plain float64
arrays in ``tf`` validation, the register-held walk accumulators, and
``mapCS`` without per-call Python overhead.  Cross-checked against NumPy."""

import numpy as np
import pytest

from ninpos import WCS, Coordsys, Rigid2, Rigid3, mapCS

from helpers import rigid


@pytest.mark.parametrize(("bad", "match"), [
    (np.full((4, 4), np.nan), "NaN or inf"),
    (np.eye(4) * 2.0, "last row|orthonormal"),
    (np.diag([1.0, 1.0, 2.0, 1.0]), "orthonormal"),
    (np.diag([1.0, 1.0, -1.0, 1.0]), "determinant -1"),
    (np.eye(3), "shape"),
    (np.eye(4)[:, :3].copy(), "shape"),
    (np.eye(16).reshape(4, 4, 16)[:, :, 0].copy(), "last row|orthonormal"),
])
def test_fast_path_still_validates(bad, match):
    cs = Coordsys(WCS, rigid(1))
    before = cs.tf
    with pytest.raises(ValueError, match=match):
        cs.tf = bad
    np.testing.assert_array_equal(cs.tf, before)
    with pytest.raises(ValueError, match=match):
        Coordsys(WCS, bad)


def test_nan_in_one_entry_rejected():
    t = rigid(2)
    t[1, 3] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        Rigid3.validate(t)


@pytest.mark.parametrize("make", [
    lambda t: np.asfortranarray(t),                 # not C-contiguous
    lambda t: t.astype(np.float32),                 # other dtype
    lambda t: t.astype(">f8"),                      # byte-swapped
    lambda t: np.ascontiguousarray(np.stack([t, t], axis=-1)[..., 0]),
    lambda t: t.tolist(),                           # not an array
    lambda t: t.view(np.matrix),                    # ndarray subclass
])
def test_other_layouts_take_the_general_path(make):
    t = rigid(3)
    got = Coordsys(WCS, make(t)).tf
    np.testing.assert_allclose(got, t, atol=1e-6)


def test_fast_path_keeps_no_reference_to_the_input():
    t = rigid(4)
    cs = Coordsys(WCS, t)
    t[0, 3] += 5.0
    assert cs.tf[0, 3] == pytest.approx(t[0, 3] - 5.0)


def test_rigid2_fast_path_and_validation():
    c, s = np.cos(0.3), np.sin(0.3)
    planar = np.array([[c, -s, 1.0], [s, c, 2.0], [0.0, 0.0, 1.0]])
    cs = Coordsys(WCS, planar, traits=Rigid2)
    np.testing.assert_array_equal(cs.tf, planar)
    bad = planar.copy()
    bad[2, 2] = 2.0
    with pytest.raises(ValueError, match="last row"):
        cs.tf = bad
    np.testing.assert_array_equal(cs.tf, planar)


@pytest.mark.parametrize("depth", [1, 2, 5, 37])
def test_walk_matches_numpy(depth):
    tfs = [rigid(10 + i) for i in range(depth)]
    cs = WCS
    for t in tfs:
        cs = Coordsys(cs, t)
    np.testing.assert_allclose(cs.tf_to_WCS(), np.linalg.multi_dot([np.eye(4), *tfs]),
                               atol=1e-12)


def test_compose_aliasing():
    a, b = rigid(20), rigid(21)
    np.testing.assert_allclose(Rigid3.compose(a, b), a @ b, atol=1e-14)
    np.testing.assert_allclose(Rigid3.compose(a, a), a @ a, atol=1e-14)


@pytest.mark.parametrize(("da", "db"), [(1, 1), (3, 7), (12, 2), (0, 4)])
def test_mapcs_matches_numpy_with_locks(da, db):
    root = Coordsys(WCS, rigid(30))
    ta = [rigid(40 + i) for i in range(da)]
    tb = [rigid(60 + i) for i in range(db)]
    a = b = root
    for t in ta:
        a = Coordsys(a, t)
    for t in tb:
        b = Coordsys(b, t)
    wa = np.linalg.multi_dot([np.eye(4), rigid(30), *ta, np.eye(4)])
    wb = np.linalg.multi_dot([np.eye(4), rigid(30), *tb, np.eye(4)])
    expect = np.linalg.inv(wb) @ wa
    t = mapCS(a, b)
    np.testing.assert_allclose(t.tf, expect, atol=1e-10)
    assert t.src == a and t.dst == b and t.src is not a
    # A locked node on one side keeps the old value after its ancestors move.
    if db > 1:
        b.parent.lock()
        root.tf = rigid(99)
        np.testing.assert_allclose(mapCS(a, b).tf,
                                   np.linalg.inv(wb) @ (np.linalg.multi_dot(
                                       [np.eye(4), rigid(99), *ta, np.eye(4)])), atol=1e-10)


def test_mapcs_subclass_ends_are_linked_copies():
    class Frame(Coordsys):
        pass

    a = Frame(WCS, rigid(70))
    t = mapCS(a, WCS)
    assert type(t.src) is Frame and t.src == a and t.src is not a
    assert t.dst == WCS
