"""``mapCS`` and ``CoordTf`` on single quantities (docs/design.md, "Walks and locks")."""

import copy
import pickle

import numpy as np
import pytest

from ninpos import (
    WCS,
    Coordsys,
    CoordTf,
    CoordValue,
    HopLimitExceededError,
    Offset3,
    Rigid2,
    mapCS,
    transforms,
)

from helpers import chain, planar, rigid, world_of


@pytest.fixture
def tree(rng):
    """world <- r <- a1 <- a2 (branch a), r <- b1 (branch b)."""
    r = Coordsys(WCS, rigid(rng), name="r")
    a1 = Coordsys(r, rigid(rng), name="a1")
    a2 = Coordsys(a1, rigid(rng), name="a2")
    b1 = Coordsys(r, rigid(rng), name="b1")
    return r, a1, a2, b1


def ref_map(src, dst):
    inv = np.linalg.inv(world_of(dst)) if dst != WCS else np.eye(4)
    return inv @ (world_of(src) if src != WCS else np.eye(4))


def test_mapcs_matches_world_composition(tree):
    r, a1, a2, b1 = tree
    for src in tree + (Coordsys(),):
        for dst in tree + (Coordsys(),):
            t = mapCS(src, dst)
            assert isinstance(t, CoordTf)
            np.testing.assert_allclose(t.tf, ref_map(src, dst), atol=1e-12)
    np.testing.assert_allclose(mapCS(a2, WCS).tf, a2.tf_to_WCS(), atol=1e-14)
    np.testing.assert_allclose(mapCS(WCS, a2).tf, a2.tf_from_WCS(), atol=1e-12)
    np.testing.assert_array_equal(mapCS(WCS, WCS).tf, np.eye(4))
    np.testing.assert_array_equal(mapCS(a2, a2).tf, np.eye(4))


def test_mapcs_is_a_snapshot(tree, rng):
    r, a1, a2, b1 = tree
    t = mapCS(a2, b1)
    before = t.tf
    a1.tf = rigid(rng)
    np.testing.assert_array_equal(t.tf, before)


def test_ends_are_linked_copies(tree):
    r, a1, a2, b1 = tree
    t = mapCS(a2, b1)
    assert t.src == a2 and t.dst == b1
    assert t.src is not a2
    np.testing.assert_array_equal(np.asarray(t), t.tf)


def test_precision_through_common_ancestor():
    """Siblings under a node 1e9 away from the origin map to 1e-12 (the walk
    stops at their common ancestor instead of going through the world)."""
    far = Coordsys(WCS, transforms.from_euler("xyz", [0.3, -0.2, 1.1], [1e9, -2e9, 3e9]))
    a = Coordsys(far, transforms.from_euler("z", [0.4], [0.1, 0.2, 0.3]))
    b = Coordsys(far, transforms.from_euler("y", [-0.7], [-0.3, 0.0, 0.25]))
    ref = np.linalg.inv(b.tf) @ a.tf  # exact at this magnitude
    np.testing.assert_allclose(mapCS(a, b).tf, ref, rtol=0, atol=1e-12)
    through_world = np.linalg.inv(b.tf_to_WCS()) @ a.tf_to_WCS()
    assert np.abs(through_world - ref).max() > 1e-9  # what tf2's approach avoids


def test_each_side_counts_hops_to_the_ancestor():
    root = chain(50)[-1]  # a deep common ancestor: finding it is not limited
    a = chain(3, parent=root)[-1]
    b = chain(2, parent=root)[-1]
    mapCS(a, b, hop_limit=3)
    with pytest.raises(HopLimitExceededError, match="hop_limit=2"):
        mapCS(a, b, hop_limit=2)
    mapCS(b, a, hop_limit=3)
    with pytest.raises(HopLimitExceededError, match="hop_limit=2"):
        mapCS(b, a, hop_limit=2)
    np.testing.assert_array_equal(mapCS(a, a, hop_limit=0).tf, np.eye(4))


def test_locked_node_below_ancestor_ends_that_walk(tree, rng):
    r, a1, a2, b1 = tree
    a1.lock()
    a1_world = a1.tf_to_WCS()
    r.tf = rigid(rng)  # a1 keeps its cache; b1 moves
    t = mapCS(a2, b1)
    expected = np.linalg.inv(world_of(b1)) @ a1_world @ a2.tf
    np.testing.assert_allclose(t.tf, expected, atol=1e-12)
    mapCS(a2, b1, hop_limit=1)  # a2, then a1's cache: one hop on side a


def test_mapcs_bad_input(tree, rng):
    r, a1, a2, b1 = tree
    planar_cs = Coordsys(WCS, planar(rng), traits=Rigid2)
    with pytest.raises(TypeError, match="cannot map: mismatched traits Rigid3 and Rigid2"):
        mapCS(a2, planar_cs)
    with pytest.raises(TypeError, match="a must be a Coordsys or WCS"):
        mapCS("a2", b1)
    with pytest.raises(TypeError, match="b must be a Coordsys or WCS"):
        mapCS(a2, np.eye(4))
    with pytest.raises(ValueError, match="hop_limit must be >= 0"):
        mapCS(a2, b1, hop_limit=-1)
    with pytest.raises(TypeError, match="made by mapCS"):
        CoordTf()


def test_call_on_raw_quantity_and_value(tree, rng):
    r, a1, a2, b1 = tree
    t = mapCS(a2, b1)
    q = rng.normal(size=3)
    m = ref_map(a2, b1)
    np.testing.assert_allclose(t(q), m[:3, :3] @ q + m[:3, 3], atol=1e-12)
    np.testing.assert_allclose(t(q, vector=True), m[:3, :3] @ q, atol=1e-12)
    p = t(CoordValue(a2, q))
    assert isinstance(p, CoordValue) and p.cs == b1 and not p.is_vector
    np.testing.assert_allclose(p.q, t(q), atol=0)
    v = t(a2.vector(q))
    assert v.is_vector
    np.testing.assert_allclose(v.q, m[:3, :3] @ q, atol=1e-12)


def test_call_rejects_value_in_other_cs_and_bad_quantities(tree):
    r, a1, a2, b1 = tree
    t = mapCS(a2, b1)
    with pytest.raises(ValueError, match="not in the source"):
        t(b1.point([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match=r"shape \(3,\), got \(2,\)"):
        t([1.0, 2.0])
    with pytest.raises(TypeError, match="real numeric array"):
        t("abc")
    with pytest.raises(TypeError, match="not coordinate systems"):
        t(a2)
    with pytest.raises(TypeError, match="vector= applies to raw"):
        t(a2.point(), vector=True)


def test_inverse_and_composition(tree):
    r, a1, a2, b1 = tree
    t_ab = mapCS(a2, b1)
    t_bc = mapCS(b1, r)
    t_ac = t_bc @ t_ab
    assert t_ac.src == a2 and t_ac.dst == r
    np.testing.assert_allclose(t_ac.tf, ref_map(a2, r), atol=1e-12)
    inv = t_ab.inverse()
    assert inv.src == b1 and inv.dst == a2
    np.testing.assert_allclose(inv.tf, ref_map(b1, a2), atol=1e-12)
    with pytest.raises(ValueError, match="cannot compose"):
        t_ab @ t_ab
    with pytest.raises(TypeError):
        t_ab @ np.eye(4)


def test_other_traits(rng):
    root = Coordsys(WCS, planar(rng), traits=Rigid2)
    a = Coordsys(root, planar(rng))
    b = Coordsys(root, planar(rng))
    t = mapCS(a, b)
    assert t.tf.shape == (3, 3)
    np.testing.assert_allclose(t.tf, np.linalg.inv(b.tf) @ a.tf, atol=1e-12)
    np.testing.assert_allclose(mapCS(a, WCS)(np.zeros(2)), a.origin_to(WCS))
    o = Coordsys(WCS, [1.0, 2.0, 3.0], traits=Offset3)
    p = Coordsys(WCS, [0.0, 0.0, 1.0], traits=Offset3)
    np.testing.assert_array_equal(mapCS(o, p).tf, [1.0, 2.0, 2.0])


def test_pickle_coordtf_detaches_ends_deepcopy_keeps_links(tree):
    # A snapshot pickles to its matrix and detached stand-ins of its ends,
    # never their trees (docs/design.md, "Chunked clouds and interop").
    r, a1, a2, b1 = tree
    t = mapCS(a2, b1)
    t2, a2_copy = pickle.loads(pickle.dumps((t, a2)))
    np.testing.assert_array_equal(t2.tf, t.tf)
    assert not (t2.src == a2_copy) and t2.src.parent == WCS and t2.dst.parent == WCS
    assert (t2.src.name, t2.dst.name) == ("a2", "b1")
    np.testing.assert_allclose(t2.src.tf, a2.tf_to_WCS(), atol=1e-12)
    np.testing.assert_allclose(t2.dst.tf, b1.tf_to_WCS(), atol=1e-12)
    a2_copy.tf = np.eye(4)                       # the pickled tree moves; t2 does not
    np.testing.assert_array_equal(t2.tf, t.tf)
    assert "CoordTf" in repr(t2)
    t3, a2_deep = copy.deepcopy((t, a2))
    assert t3.src == a2_deep and not (t3.src == a2)
    np.testing.assert_array_equal(t3.tf, t.tf)
    assert copy.copy(t) is t                     # immutable
