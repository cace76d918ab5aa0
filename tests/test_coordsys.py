"""Every call of ``Coordsys`` (docs/design.md, "The model"), with its error cases."""

import copy
import gc
import pickle

import numpy as np
import pytest

from ninpos import (
    WCS,
    Affine3,
    Coordsys,
    CoordValue,
    HopLimitExceededError,
    Offset3,
    Rigid2,
    Rigid3,
    mapCS,
)

from helpers import chain, planar, rigid, world_of


@pytest.fixture
def tree(rng):
    """world <- a <- b <- c, and a <- d."""
    a = Coordsys(WCS, rigid(rng), name="a")
    b = Coordsys(a, rigid(rng), name="b")
    c = Coordsys(b, rigid(rng), name="c")
    d = Coordsys(a, rigid(rng), name="d")
    return a, b, c, d


def snapshot(*handles):
    """Everything observable about some coordinate systems, to compare after a
    rejected call."""
    return [
        (cs.tf.tobytes(), cs.parent, cs.name, cs.locked, cs.tf_to_WCS().tobytes())
        for cs in handles
    ]


# -- construction -------------------------------------------------------------------


def test_wcs_handles():
    for cs in (Coordsys(), Coordsys(WCS), Coordsys(None)):
        assert cs.is_wcs and cs.traits is Rigid3
    w2 = Coordsys(traits=Rigid2)
    assert w2.is_wcs and w2.traits is Rigid2 and w2 == WCS
    np.testing.assert_array_equal(w2.tf_to_WCS(), np.eye(3))


def test_node_under_parent(tree, rng):
    a, b, c, d = tree
    assert c.parent == b and b.parent == a and a.parent == WCS
    assert a.parent.is_wcs
    assert c.depth == 3 and a.depth == 1
    assert c.name == "c"
    assert Coordsys(WCS, rigid(rng)).name is None


def test_child_takes_parent_traits(rng):
    root = Coordsys(WCS, planar(rng), traits=Rigid2)
    child = Coordsys(root, planar(rng))
    assert child.traits is Rigid2
    under_handle = Coordsys(Coordsys(traits=Offset3), [1.0, 2.0, 3.0])
    assert under_handle.traits is Offset3
    assert Coordsys(root, planar(rng), traits=Rigid2).traits is Rigid2


def test_traits_mismatch_with_parent_raises(rng):
    root = Coordsys(WCS, planar(rng), traits=Rigid2)
    with pytest.raises(TypeError, match="does not match the parent"):
        Coordsys(root, rigid(rng), traits=Rigid3)
    with pytest.raises(TypeError, match="does not match the parent"):
        Coordsys(Coordsys(traits=Rigid2), rigid(rng), traits=Rigid3)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"parent": 3, "tf": np.eye(4)}, TypeError, "parent must be a Coordsys or WCS, got int"),
        ({"parent": "a", "tf": np.eye(4)}, TypeError, "parent must be a Coordsys or WCS, got str"),
        ({"parent": WCS, "tf": np.eye(4), "name": 5}, TypeError, "name must be a str"),
        ({"parent": WCS, "tf": np.eye(4), "traits": "Rigid3"}, TypeError, "traits must be"),
        ({"parent": WCS, "tf": np.eye(3)}, ValueError, r"shape \(4, 4\), got \(3, 3\)"),
        ({"parent": WCS, "tf": "eye"}, TypeError, "real numeric array"),
        ({"parent": WCS, "tf": np.full((4, 4), np.nan)}, ValueError, "NaN or inf"),
        ({"parent": WCS, "tf": 2 * np.eye(4)}, ValueError, "last row"),
        ({"parent": WCS, "tf": np.diag([1.0, 1.0, 1.01, 1.0])}, ValueError, "not orthonormal"),
        ({"parent": WCS, "tf": np.diag([1.0, 1.0, -1.0, 1.0])}, ValueError, "determinant -1"),
        ({"parent": WCS, "tf": np.eye(4) * (1 + 0j)}, TypeError, "complex"),
        ({"parent": WCS, "name": "x"}, ValueError, "WCS handle has no backend"),
    ],
)
def test_constructor_rejects_bad_input(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        Coordsys(**kwargs)


def test_rigid_tolerance_is_1e6():
    ok = np.eye(4)
    ok[0, 0] = 1 + 4e-7  # |R^T R - I| ~ 8e-7
    Coordsys(WCS, ok)
    bad = np.eye(4)
    bad[0, 0] = 1 + 1e-6  # ~2e-6
    with pytest.raises(ValueError, match="not orthonormal"):
        Coordsys(WCS, bad)


def test_tf_is_kept_as_given(rng):
    tf = rigid(rng)
    tf[:3, :3] *= 1 + 3e-7  # accepted, and not re-orthonormalised
    cs = Coordsys(WCS, tf)
    np.testing.assert_array_equal(cs.tf, tf)


# -- copies -------------------------------------------------------------------------


def test_copy_keeps_parent_tf_name_and_is_unlocked(tree):
    b = tree[1]
    b.lock()
    for dup in (Coordsys(b), copy.copy(b)):
        assert dup != b
        assert dup.parent == b.parent and dup.name == "b" and not dup.locked
        np.testing.assert_array_equal(dup.tf, b.tf)
    assert Coordsys(WCS).is_wcs and copy.copy(Coordsys()).is_wcs


def test_deepcopy_clones_whole_chain(tree, rng):
    a, b, c, d = tree
    c2, d2 = copy.deepcopy([c, d])
    assert c2 != c and d2 != d
    assert c2.parent.parent == d2.parent  # shared ancestor cloned once (memo)
    assert c2.parent.parent != a
    np.testing.assert_allclose(c2.tf_to_WCS(), c.tf_to_WCS(), atol=0)
    a.tf = rigid(rng)  # independent tree
    assert not np.allclose(c2.tf_to_WCS(), c.tf_to_WCS())
    assert c2.name == "c" and c2.depth == 3


def test_deepcopy_keeps_links_between_handles(tree):
    c = tree[2]
    c2, c3 = copy.deepcopy([c, c.linked_copy()])
    assert c2 == c3


def test_linked_copy(tree):
    c = tree[2]
    link = c.linked_copy()
    assert link == c and link is not c and hash(link) == hash(c)
    assert Coordsys().linked_copy() == WCS


# -- identity and hashing -----------------------------------------------------------


def test_hash_and_dict_keys(tree):
    a, b, c, d = tree
    table = {a: "a", b: "b", WCS: "world"}
    assert table[a.linked_copy()] == "a"
    assert table[c.parent] == "b"
    assert table[Coordsys()] == "world"
    assert table[a.parent] == "world"
    assert len({a, a.linked_copy(), Coordsys(a)}) == 2


def test_wcs_handles_all_equal():
    assert Coordsys() == Coordsys(traits=Rigid2) == WCS
    assert WCS == Coordsys()
    assert WCS != 0


# -- tf_to_WCS / tf_from_WCS --------------------------------------------------------


def test_tf_to_wcs_out(tree):
    c = tree[2]
    out = np.empty((4, 4))
    res = c.tf_to_WCS(out=out)
    assert res is out
    np.testing.assert_allclose(out, world_of(c), atol=1e-12)
    res = c.tf_from_WCS(out=out)
    assert res is out
    np.testing.assert_allclose(out, np.linalg.inv(world_of(c)), atol=1e-12)


@pytest.mark.parametrize(
    "out, exc, match",
    [
        (np.empty((3, 3)), ValueError, r"shape \(4, 4\)"),
        (np.empty((4, 4), dtype=np.float32), ValueError, "float64"),
        (np.empty((4, 4)).T, ValueError, "C-contiguous"),
        ([[0.0] * 4] * 4, TypeError, "numpy.ndarray"),
    ],
)
def test_tf_to_wcs_bad_out(tree, out, exc, match):
    with pytest.raises(exc, match=match):
        tree[2].tf_to_WCS(out=out)


def test_tf_to_wcs_read_only_out(tree):
    out = np.zeros((4, 4))
    out.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        tree[2].tf_to_WCS(out=out)
    np.testing.assert_array_equal(out, 0.0)


def test_hop_limit_counts_one_per_node(tree):
    a, b, c, d = tree
    c.tf_to_WCS(hop_limit=3)
    with pytest.raises(HopLimitExceededError, match="hop_limit=2"):
        c.tf_to_WCS(hop_limit=2)
    np.testing.assert_array_equal(Coordsys().tf_to_WCS(hop_limit=0), np.eye(4))
    with pytest.raises(HopLimitExceededError, match="hop_limit=0"):
        a.tf_to_WCS(hop_limit=0)


def test_locked_node_ends_the_walk(tree, rng):
    a, b, c, d = tree
    b.lock()
    c.tf_to_WCS(hop_limit=1)  # c itself, then b's cache
    with pytest.raises(HopLimitExceededError):
        c.tf_to_WCS(hop_limit=0)
    cached = b.tf_to_WCS()
    a.tf = rigid(rng)
    np.testing.assert_allclose(c.tf_to_WCS(), cached @ c.tf, atol=1e-12)


@pytest.mark.parametrize(
    "limit, exc, match",
    [
        (-1, ValueError, "hop_limit must be >= 0, got -1"),
        (1.5, TypeError, "hop_limit must be an integer, got float"),
        ("3", TypeError, "hop_limit must be an integer, got str"),
        (None, TypeError, "hop_limit must be an integer, got NoneType"),
        (True, TypeError, "hop_limit must be an integer, got bool"),
        (2**70, OverflowError, "too large|too big"),
    ],
)
def test_bad_hop_limit(tree, limit, exc, match):
    for call in (tree[2].tf_to_WCS, tree[2].tf_from_WCS, tree[2].lock):
        with pytest.raises(exc, match=match):
            call(hop_limit=limit)
    assert not tree[2].locked
    with pytest.raises(exc, match=match):
        mapCS(tree[2], tree[3], hop_limit=limit)


# -- origin -------------------------------------------------------------------------


def test_origin_and_origin_to(tree):
    a, b, c, d = tree
    o = c.origin()
    assert isinstance(o, CoordValue) and o.cs == c
    ref = np.linalg.inv(world_of(d)) @ world_of(c)
    np.testing.assert_allclose(c.origin_to(d), ref[:3, 3], atol=1e-12)
    with pytest.raises(TypeError, match="in_cs must be a Coordsys or WCS"):
        c.origin_to("d")


# -- lock ---------------------------------------------------------------------------


def test_lock_twice_keeps_first_cache(tree, rng):
    a, b, c, d = tree
    c.lock()
    first = c.tf_to_WCS()
    a.tf = rigid(rng)
    c.lock()
    np.testing.assert_array_equal(c.tf_to_WCS(), first)
    c.unlock()
    c.unlock()  # unlocking an unlocked coordinate system does nothing
    assert not c.locked


def test_lock_with_too_small_hop_limit_changes_nothing(tree):
    c = tree[2]
    with pytest.raises(HopLimitExceededError, match="hop_limit=1"):
        c.lock(hop_limit=1)
    assert not c.locked


def test_locked_node_keeps_cache_when_moved_or_reparented(tree, rng):
    a, b, c, d = tree
    c.lock()
    cached = c.tf_to_WCS()
    c.tf = rigid(rng)
    c.set_parent(d)
    np.testing.assert_array_equal(c.tf_to_WCS(), cached)
    c.unlock()
    np.testing.assert_allclose(c.tf_to_WCS(), world_of(c), atol=1e-12)


def test_with_restores_the_state_it_found(tree, rng):
    c = tree[2]
    with c:
        assert c.locked
        with c:
            assert c.locked
        assert c.locked  # inner block found it locked
    assert not c.locked
    c.lock()
    with c:
        pass
    assert c.locked  # entered locked, left locked


def test_with_on_linked_handles(tree):
    c = tree[2]
    other = c.linked_copy()
    with c:
        assert other.locked
        with other:
            pass
        assert c.locked
    assert not other.locked


def test_wcs_lock_is_a_no_op():
    w = Coordsys()
    w.lock()
    assert w.try_lock() is True
    assert not w.locked
    with w:
        np.testing.assert_array_equal(w.tf_to_WCS(hop_limit=0), np.eye(4))
    w.unlock()


# -- tf -----------------------------------------------------------------------------


def test_tf_get_set(tree, rng):
    c = tree[2]
    new = rigid(rng)
    c.linked_copy().tf = new
    np.testing.assert_array_equal(c.tf, new)
    np.testing.assert_allclose(c.tf_to_WCS(), world_of(c.parent) @ new, atol=1e-12)


def test_tf_getter_returns_a_read_only_array(tree):
    c = tree[2]
    before = c.tf
    got = c.tf
    with pytest.raises(ValueError, match="read-only"):
        got[0, 3] += 100.0
    np.testing.assert_array_equal(c.tf, before)
    assert got is not before and not got.flags.writeable


@pytest.mark.parametrize(
    "bad, exc, match",
    [
        (np.eye(3), ValueError, "shape"),
        (np.full((4, 4), np.inf), ValueError, "NaN or inf"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), ValueError, "determinant -1"),
        (None, TypeError, "real numeric array"),
        ("x", TypeError, "real numeric array"),
        (np.eye(4, dtype=np.float16), TypeError, "got dtype float16"),
        (np.eye(4, dtype=np.longdouble), TypeError, "got dtype float128"),
        (np.eye(4, dtype=object), TypeError, "got dtype object"),
    ],
)
def test_rejected_tf_set_changes_nothing(tree, bad, exc, match):
    a, b, c, d = tree
    before = snapshot(*tree)
    with pytest.raises(exc, match=match):
        c.tf = bad
    assert snapshot(*tree) == before


def test_integer_tf_is_accepted_as_float64():
    cs = Coordsys(WCS, np.eye(4, dtype=np.int64))
    assert cs.tf.dtype == np.float64


def test_wcs_tf():
    w = Coordsys()
    np.testing.assert_array_equal(w.tf, np.eye(4))
    with pytest.raises(ValueError, match="WCS handle"):
        w.tf = np.eye(4)


# -- parent / set_parent ------------------------------------------------------------


def test_set_parent_keeps_local_by_default(tree):
    a, b, c, d = tree
    local = c.tf
    c.set_parent(d)
    assert c.parent == d and c.depth == 3
    np.testing.assert_array_equal(c.tf, local)
    np.testing.assert_allclose(c.tf_to_WCS(), world_of(d) @ local, atol=1e-12)


def test_set_parent_keep_world(tree):
    a, b, c, d = tree
    world = c.tf_to_WCS()
    c.set_parent(d, keep_world=True)
    assert c.parent == d
    np.testing.assert_allclose(c.tf_to_WCS(), world, atol=1e-12)
    c.set_parent(WCS, keep_world=True)
    assert c.parent == WCS and c.depth == 1
    np.testing.assert_allclose(c.tf, world, atol=1e-12)


def test_set_parent_cycles_refused(tree):
    a, b, c, d = tree
    before = snapshot(*tree)
    for child, new_parent in [(a, c), (a, a), (b, c), (c, c.linked_copy())]:
        with pytest.raises(ValueError, match="cycle"):
            child.set_parent(new_parent)
        with pytest.raises(ValueError, match="cycle"):
            child.set_parent(new_parent, keep_world=True)
    assert snapshot(*tree) == before


def test_set_parent_bad_input_changes_nothing(tree, rng):
    a, b, c, d = tree
    before = snapshot(*tree)
    with pytest.raises(TypeError, match="parent must be a Coordsys or WCS"):
        c.set_parent(5)
    planar_root = Coordsys(WCS, planar(rng), traits=Rigid2)
    with pytest.raises(TypeError, match="re-parent"):
        c.set_parent(planar_root)
    with pytest.raises(ValueError, match="WCS handle has no parent"):
        Coordsys().set_parent(a)
    assert snapshot(*tree) == before


def test_set_parent_keep_world_singular_parent_changes_nothing():
    root = Coordsys(WCS, np.diag([1.0, 1.0, 1.0, 1.0]), traits=Affine3)
    child = Coordsys(root, np.eye(4))
    other = Coordsys(WCS, np.diag([1.0, 1.0, 1.0, 1.0]), traits=Affine3)
    other.tf = np.diag([1e-9, 1e-9, 1e-9, 1.0])  # invertible alone
    tiny = Coordsys(other, np.diag([1e-9, 1e-9, 1e-9, 1.0]))  # product ~1e-54 det
    before = (child.tf.tobytes(), child.parent)
    try:
        child.set_parent(tiny, keep_world=True)
    except ValueError as exc:
        assert "invertible" in str(exc)
        assert (child.tf.tobytes(), child.parent) == before
    else:  # the composed pose was still invertible: then the world pose is kept
        np.testing.assert_allclose(child.tf_to_WCS(), np.eye(4), atol=1e-6)


def test_parent_keeps_node_alive(rng):
    root = Coordsys(WCS, rigid(rng), name="root")
    leaf = Coordsys(Coordsys(root, rigid(rng), name="mid"), rigid(rng))
    expected = leaf.tf_to_WCS()
    del root
    gc.collect()
    assert leaf.parent.name == "mid" and leaf.parent.parent.name == "root"
    np.testing.assert_array_equal(leaf.tf_to_WCS(), expected)


# -- name, traits, is_wcs, depth, repr ----------------------------------------------


def test_name_is_in_the_backend(tree):
    a = tree[0]
    a.linked_copy().name = "renamed"
    assert a.name == "renamed"
    a.name = None
    assert a.name is None
    with pytest.raises(TypeError, match="name must be a str"):
        a.name = 3
    assert a.name is None
    with pytest.raises(ValueError, match="WCS handle"):
        Coordsys().name = "w"
    assert Coordsys().name is None


def test_depth_follows_reparenting(tree):
    a, b, c, d = tree
    assert [x.depth for x in tree] == [1, 2, 3, 2]
    b.set_parent(d)
    assert [x.depth for x in tree] == [1, 3, 4, 2]
    b.set_parent(WCS)
    assert [x.depth for x in tree] == [1, 1, 2, 2]


def test_repr_says_name_parent_traits_lock(tree):
    a, b, c, d = tree
    c.lock()
    assert repr(c) == "<Coordsys 'c' parent='b' Rigid3 locked>"
    assert repr(a) == "<Coordsys 'a' parent=WCS Rigid3 unlocked>"
    assert repr(Coordsys(traits=Rigid2)) == "<Coordsys WCS Rigid2>"
    assert "<unnamed>" in repr(Coordsys(c, np.eye(4)))


# -- pickling -----------------------------------------------------------------------


def test_pickle_round_trip_keeps_links_and_locks(tree):
    a, b, c, d = tree
    b.lock()
    c2, d2, c3, w = pickle.loads(pickle.dumps([c, d, c.linked_copy(), Coordsys(traits=Rigid2)]))
    assert c2 == c3 and c2 != c
    assert c2.parent.parent == d2.parent  # the shared ancestor is shared again
    assert c2.parent.locked and not c2.locked
    np.testing.assert_array_equal(c2.tf_to_WCS(), c.tf_to_WCS())
    np.testing.assert_array_equal(d2.tf_to_WCS(), d.tf_to_WCS())
    assert [x.name for x in (c2, c2.parent, d2)] == ["c", "b", "d"]
    assert w.is_wcs and w.traits is Rigid2


def test_pickle_of_other_traits(rng):
    root = Coordsys(WCS, planar(rng), traits=Rigid2, name="r")
    leaf = Coordsys(root, planar(rng))
    leaf2 = pickle.loads(pickle.dumps(leaf))
    assert leaf2.traits is Rigid2
    np.testing.assert_array_equal(leaf2.tf_to_WCS(), leaf.tf_to_WCS())


def test_deep_chain_builds_walks_and_frees():
    leaf = chain(150_000)[-1]
    assert leaf.depth == 150_000
    with pytest.raises(HopLimitExceededError):
        leaf.tf_to_WCS()
    np.testing.assert_array_equal(leaf.tf_to_WCS(hop_limit=150_000), np.eye(4))
    root = leaf
    while not root.parent.is_wcs:
        root = root.parent
    with pytest.raises(ValueError, match="cycle"):
        root.set_parent(leaf)
    del leaf, root  # freed iteratively: no C-stack recursion
    gc.collect()
