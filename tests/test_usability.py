"""What a new user trips over: each point says what the library does instead of
failing silently or with another library's message (docs/design.md, "The model"
and "Errors and status codes")."""

import copy
import pickle
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ninpos import (
    WCS,
    Affine3,
    Bridge,
    CoordCloud,
    Coordsys,
    CoordValue,
    Offset3,
    Rigid2,
    Rigid3,
    WCS_t,
    mapCS,
    transforms,
)

TFS = {
    Rigid3: transforms.from_rotvec([0.1, 0.2, 0.3], [1.0, 2.0, 3.0]),
    Affine3: np.diag([2.0, 3.0, 4.0, 1.0]),
    Offset3: np.array([1.0, 2.0, 3.0]),
    Rigid2: np.array([[0.0, -1.0, 1.0], [1.0, 0.0, 2.0], [0.0, 0.0, 1.0]]),
}


# -- WCS is a WCS handle in every respect --------------------------------------------


def test_wcs_is_a_coordsys_handle():
    assert isinstance(WCS, Coordsys) and isinstance(WCS, WCS_t)
    assert WCS.is_wcs and WCS.depth == 0 and WCS.parent is None and not WCS.locked
    assert WCS.name is None and WCS.traits is Rigid3
    np.testing.assert_array_equal(WCS.tf_to_WCS(), np.eye(4))
    np.testing.assert_array_equal(WCS.tf_from_WCS(), np.eye(4))
    np.testing.assert_array_equal(WCS.tf, np.eye(4))
    out = np.full((4, 4), 7.0)
    assert WCS.tf_to_WCS(out=out) is out
    np.testing.assert_array_equal(out, np.eye(4))
    assert WCS == Coordsys() and hash(WCS) == hash(Coordsys())
    assert WCS_t() is WCS


def test_wcs_makes_values_and_clouds():
    cam = Coordsys(WCS, transforms.translation([0.0, 0.0, 1.0]))
    p = WCS.point([1.0, 2.0, 3.0])
    assert isinstance(p, CoordValue) and p.cs == WCS and not p.is_vector
    np.testing.assert_array_equal(p.q_in(cam), [1.0, 2.0, 2.0])
    v = WCS.vector([1.0, 0.0, 0.0])
    assert v.is_vector
    np.testing.assert_array_equal(WCS.origin().q, [0.0, 0.0, 0.0])
    c = WCS.cloud(np.zeros((4, 3)))
    assert isinstance(c, CoordCloud) and len(c) == 4 and c.cs == WCS
    np.testing.assert_array_equal(c.array_in(cam), np.tile([0.0, 0.0, -1.0], (4, 1)))
    np.testing.assert_array_equal(WCS.origin_to(cam), [0.0, 0.0, -1.0])
    with WCS:   # nothing to cache: the world never moves
        assert not WCS.locked
    assert WCS.try_lock() is True
    WCS.unlock()


def test_wcs_refuses_to_move_and_takes_no_attributes():
    with pytest.raises(ValueError, match="cannot set tf of a WCS handle"):
        WCS.tf = transforms.translation([5.0, 0.0, 0.0])
    np.testing.assert_array_equal(WCS.tf, np.eye(4))
    np.testing.assert_array_equal(WCS.tf_to_WCS(), np.eye(4))
    with pytest.raises(AttributeError):
        WCS.anything = 1
    assert not hasattr(WCS, "anything")
    with pytest.raises(ValueError, match="no backend to hold a name"):
        WCS.name = "world"
    assert WCS.name is None
    with pytest.raises(ValueError, match="no parent to set"):
        WCS.set_parent(Coordsys(WCS, np.eye(4)))


def test_wcs_copies_and_pickles_as_itself():
    assert copy.copy(WCS) is WCS and copy.deepcopy(WCS) is WCS
    assert pickle.loads(pickle.dumps(WCS)) is WCS
    assert WCS.linked_copy() == WCS
    assert repr(WCS) == "WCS"


@pytest.mark.parametrize("tr", [Affine3, Offset3, Rigid2])
def test_wcs_takes_the_other_operands_traits(tr):
    cs = Coordsys(WCS, TFS[tr], traits=tr)
    assert cs.traits is tr and cs.parent == WCS
    t = mapCS(cs, WCS)
    assert t.traits is tr and t.dst.traits is tr
    np.testing.assert_array_equal(t.tf, cs.tf_to_WCS())
    assert Bridge(WCS, cs).traits is tr
    other = Coordsys(WCS, TFS[tr], traits=tr)
    other.set_parent(WCS)
    assert other.parent == WCS


# -- cs.tf is read-only --------------------------------------------------------------


@pytest.mark.parametrize("tr", list(TFS))
def test_tf_is_read_only_and_results_are_writable(tr):
    cs = Coordsys(WCS, TFS[tr], traits=tr)
    got = cs.tf
    assert not got.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        got[..., 0] = 1.0
    np.testing.assert_array_equal(cs.tf, TFS[tr])
    for result in (cs.tf_to_WCS(), cs.tf_from_WCS(), mapCS(cs, WCS).tf, tr.identity()):
        assert result.flags.writeable
    # Setting the whole transform still moves the frame.
    moved = cs.tf_to_WCS()
    cs.tf = cs.traits.identity()
    np.testing.assert_array_equal(cs.tf, tr.identity())
    assert not np.array_equal(moved, cs.tf_to_WCS()) or np.array_equal(moved, tr.identity())


# -- a copy constructor refuses options of a new child -------------------------------


@pytest.mark.parametrize("kw", [{"name": "x"}, {"traits": Rigid3}, {"name": "x", "traits": Rigid3}])
def test_copy_constructor_with_child_options_raises(kw):
    base = Coordsys(WCS, TFS[Rigid3], name="base")
    with pytest.raises(TypeError, match=re.escape("Coordsys(parent, tf, name=...)")) as err:
        Coordsys(base, **kw)
    assert "Coordsys(other)" in str(err.value)
    assert base.name == "base" and base.parent == WCS
    np.testing.assert_array_equal(base.tf, TFS[Rigid3])
    # The two ways out work.
    child = Coordsys(base, np.eye(4), **kw)
    assert child.parent == base
    dup = Coordsys(base)
    assert dup != base and dup.name == "base"


# -- a mapping is not a matrix -------------------------------------------------------


def test_matmul_with_an_array_says_what_to_use():
    a = Coordsys(WCS, TFS[Rigid3])
    t = mapCS(a, WCS)
    br = Bridge(a, WCS)
    arr = np.zeros(3)
    for mapping in (t, br):
        for left, right in ((mapping, arr), (arr, mapping), (mapping, np.eye(4)),
                            (mapping, [1.0, 2.0, 3.0]), ([1.0, 2.0, 3.0], mapping)):
            with pytest.raises(TypeError, match=r"use t\(x\).*t\.tf"):
                left @ right
    with pytest.raises(TypeError, match=r"snapshot\(\)"):
        mapCS(WCS, a) @ br
    with pytest.raises(TypeError, match=r"snapshot\(\)"):
        br @ t
    np.testing.assert_allclose((mapCS(WCS, a) @ br.snapshot()).tf, np.eye(4), atol=1e-15)
    np.testing.assert_array_equal(np.asarray(t), t.tf)   # the matrix is still there


# -- the not-orthonormal error gives the deviation and the way out -------------------


def test_not_orthonormal_error_gives_deviation_and_way_out():
    cs = Coordsys(WCS, TFS[Rigid3])
    bad = TFS[Rigid3].copy()
    bad[:3, :3] *= 1.005   # R^T R = 1.010025 I: deviation 0.010025
    with pytest.raises(ValueError) as err:
        cs.tf = bad
    msg = str(err.value)
    assert re.search(r"max \|R\^T R - I\| = 0\.01\b", msg), msg
    assert "transforms.orthonormalize" in msg
    np.testing.assert_array_equal(cs.tf, TFS[Rigid3])
    with pytest.raises(ValueError, match=r"max \|R\^T R - I\| = 0\.01"):
        Rigid3.validate(bad)


# -- str(cloud) shows the data -------------------------------------------------------


def test_str_of_a_cloud_shows_frame_count_dtype_and_rows():
    cam = Coordsys(WCS, np.eye(4), name="cam")
    pts = np.arange(12, dtype=np.float32).reshape(4, 3)
    text = str(cam.cloud(pts))
    first, *rows = text.splitlines()
    assert "4 points" in first and "float32" in first and "'cam'" in first
    assert rows == str(pts).splitlines()
    big = str(WCS.cloud(np.zeros((100_000, 3)), vector=True))
    assert "100000 vectors" in big and "..." in big and len(big.splitlines()) < 12
    assert "CoordCloud(4 points float32" in repr(cam.cloud(pts))   # repr stays one line


# -- mappings hand values and clouds back to their classes ---------------------------


def test_values_and_clouds_wrap_themselves():
    base = Coordsys(WCS, transforms.from_rotvec([0.0, 0.0, np.pi / 2], [1.0, 0.0, 0.0]))
    t = mapCS(base, WCS)
    v = t(base.vector([1.0, 0.0, 0.0]))
    assert isinstance(v, CoordValue) and v.is_vector and v.cs == WCS
    np.testing.assert_allclose(v.q, [0.0, 1.0, 0.0], atol=1e-15)
    c = t(base.cloud(np.ones((2, 3), dtype=np.float32)))
    assert isinstance(c, CoordCloud) and c.cs == WCS and c.dtype == np.float32
    rot = Rotation.from_rotvec([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(c.array, rot.apply(np.ones((2, 3))) + [1.0, 0.0, 0.0],
                               rtol=1e-6, atol=1e-6)
