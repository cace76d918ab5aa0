"""One test (or more) for every sentence of the C++ reference page of coordsys.

The sentence each test checks is quoted in its docstring.  C++ move
construction and move assignment have no Python counterpart (a Python name
binds the same handle object); they are documented in the README.
"""

import copy
import inspect
import os

import numpy as np
import pytest

import ninpos
from ninpos import WCS, Coordsys, CoordValue, HopLimitExceededError, mapCS

from helpers import chain, rigid, world_of


@pytest.fixture
def arm(rng):
    """world <- base <- link <- tool, and base <- cam."""
    base = Coordsys(WCS, rigid(rng), name="base")
    link = Coordsys(base, rigid(rng), name="link")
    tool = Coordsys(link, rigid(rng), name="tool")
    cam = Coordsys(base, rigid(rng), name="cam")
    return base, link, tool, cam


# -- Identity -----------------------------------------------------------------------


def test_equal_only_if_same_backend(rng):
    """Two coordinate systems are equal only if they share the same backend object."""
    tf = rigid(rng)
    a = Coordsys(WCS, tf)
    b = Coordsys(WCS, tf)
    assert a != b
    assert not (a == b)
    assert a == a.linked_copy()
    assert hash(a) == hash(a.linked_copy())


def test_independent_identical_parameters_not_equal(rng):
    """Two independently constructed coordinate systems with identical parameters
    are not equal."""
    parent = Coordsys(WCS, rigid(rng))
    tf = rigid(rng)
    a, b = Coordsys(parent, tf, name="x"), Coordsys(parent, tf, name="x")
    np.testing.assert_array_equal(a.tf_to_WCS(), b.tf_to_WCS())
    assert a != b


def test_linked_copy_compares_equal(arm):
    """Use linked_copy() to obtain a copy that compares equal."""
    for cs in arm:
        assert cs.linked_copy() == cs
        assert cs == cs.linked_copy()


# -- Tree traversal -----------------------------------------------------------------


def test_tf_to_wcs_walks_the_tree(arm):
    """tf_to_WCS() walks the kinematic tree to compute raw transformation data
    relative to WCS."""
    base, link, tool, cam = arm
    np.testing.assert_allclose(tool.tf_to_WCS(), base.tf @ link.tf @ tool.tf, atol=1e-14)
    np.testing.assert_allclose(cam.tf_to_WCS(), base.tf @ cam.tf, atol=1e-14)


def test_tf_from_wcs_walks_the_tree(arm):
    """tf_from_WCS() walks the kinematic tree to compute raw transformation data
    relative to WCS (from WCS to *this)."""
    base, link, tool, cam = arm
    expected = np.linalg.inv(base.tf @ link.tf @ tool.tf)
    np.testing.assert_allclose(tool.tf_from_WCS(), expected, atol=1e-12)


def test_tf_to_wcs_returns_tf_data_type(arm):
    """tf_data_type tf_to_WCS(...): the traits' tf_data_type (Rigid3: float64 4x4)."""
    t = arm[2].tf_to_WCS()
    assert isinstance(t, np.ndarray) and t.dtype == np.float64 and t.shape == (4, 4)


def test_hop_limit_exceeded_raises(rng):
    """Throws hop_limit_exceeded_error (a std::runtime_error) if the tree
    traversal exceeds hop_limit hops."""
    leaf = chain(10, rigid(rng))[-1]
    leaf.tf_to_WCS(hop_limit=10)  # depth 10 needs 10 hops
    with pytest.raises(HopLimitExceededError, match="hop_limit=9") as info:
        leaf.tf_to_WCS(hop_limit=9)
    assert isinstance(info.value, RuntimeError)
    assert info.value.hop_limit == 9
    with pytest.raises(HopLimitExceededError, match="hop_limit=9"):
        leaf.tf_from_WCS(hop_limit=9)


def test_hop_limit_guards_against_long_or_cyclic_graphs():
    """This typically indicates a cyclic coordinate system graph.  Cycles are
    refused when they would be made, so only over-long chains reach the limit."""
    nodes = chain(5)
    with pytest.raises(ValueError, match="cycle"):
        nodes[0].set_parent(nodes[-1])
    assert nodes[0].parent == WCS
    deep = chain(ninpos.pos_offset_default_hop_limit + 1)[-1]
    with pytest.raises(HopLimitExceededError, match="hop_limit=1024"):
        deep.tf_to_WCS()


def test_default_hop_limit_is_the_project_constant():
    """The shown default 1024 is the value of the project-wide constant
    pos_offset_default_hop_limit, which can be overridden by defining the
    POS_OFFSET_DEFAULT_HOP_LIMIT macro before the module is built."""
    expected = int(os.environ.get("POS_OFFSET_DEFAULT_HOP_LIMIT", "1024"))
    assert ninpos.pos_offset_default_hop_limit == expected
    for method in (Coordsys.tf_to_WCS, Coordsys.tf_from_WCS, Coordsys.lock):
        default = inspect.signature(method).parameters["hop_limit"].default
        assert default == ninpos.pos_offset_default_hop_limit
    assert inspect.signature(mapCS).parameters["hop_limit"].default == expected


def test_tf_from_wcs_is_invert_of_tf_to_wcs(arm):
    """tf_from_WCS: Equivalent to CT::invert_tf(tf_to_WCS(hop_limit))."""
    tool = arm[2]
    expected = tool.traits.invert_tf(tool.tf_to_WCS(hop_limit=3))
    np.testing.assert_allclose(tool.tf_from_WCS(hop_limit=3), expected, atol=1e-15)
    with pytest.raises(HopLimitExceededError):
        tool.tf_from_WCS(hop_limit=2)


# -- Linked copies ------------------------------------------------------------------


def test_linked_copy_shares_backend_and_mutations(arm, rng):
    """linked_copy() returns a new coordsys that shares the same backend pointer.
    The returned object compares equal to *this.  Mutations through one handle
    (e.g. moving the coordinate system) are visible through the other."""
    link = arm[1]
    other = link.linked_copy()
    assert other is not link and other == link
    new = rigid(rng)
    other.tf = new
    np.testing.assert_array_equal(link.tf, new)
    link.name = "renamed"
    assert other.name == "renamed"
    link.lock()
    assert other.locked
    other.unlock()
    assert not link.locked


def test_values_hold_linked_copies_that_track(arm, rng):
    """linked_copy() exists so that coord_value can hold a reference to a
    coordinate system that tracks the original."""
    tool = arm[2]
    p = CoordValue(tool, [1.0, 2.0, 3.0])
    assert p.cs == tool
    before = p.q_in(WCS)
    tool.tf = rigid(rng)
    after = p.q_in(WCS)
    np.testing.assert_allclose(after, (world_of(tool) @ [1.0, 2.0, 3.0, 1.0])[:3], atol=1e-12)
    assert not np.allclose(before, after)


# -- Origin queries -----------------------------------------------------------------


def test_origin_is_zero_value_in_self(arm):
    """origin() returns the origin of this coordinate system as a coord_value in
    *this.  The quantity is default-constructed (zero for numeric types)."""
    tool = arm[2]
    o = tool.origin()
    assert isinstance(o, CoordValue)
    assert o.cs == tool
    assert not o.is_vector
    np.testing.assert_array_equal(o.q, tool.traits.zero())
    np.testing.assert_array_equal(o.q, [0.0, 0.0, 0.0])


def test_origin_to_is_mapcs_of_zero(arm):
    """origin_to(inCS): shortcut for mapCS(*this, inCS)(quantity_type{}); returns
    the origin of *this expressed in inCS as a raw quantity."""
    base, link, tool, cam = arm
    for src, dst in [(tool, cam), (cam, tool), (tool, WCS), (base, link)]:
        q = src.origin_to(dst)
        assert isinstance(q, np.ndarray) and q.shape == (3,)
        np.testing.assert_allclose(q, mapCS(src, dst)(src.traits.zero()), atol=1e-15)
        ref = np.linalg.inv(world_of(dst) if dst != WCS else np.eye(4)) @ world_of(src)
        np.testing.assert_allclose(q, ref[:3, 3], atol=1e-12)


# -- Copying ------------------------------------------------------------------------


@pytest.mark.parametrize("make_copy", [Coordsys, copy.copy], ids=["Coordsys(other)", "copy"])
def test_copy_clones_backend(arm, rng, make_copy):
    """Copying a coordsys clones its backend, producing an independent coordinate
    system.  The copy is not equal to the original: it is a new object with the
    same initial state."""
    link = arm[1]
    dup = make_copy(link)
    assert dup != link
    assert dup.parent == link.parent
    assert dup.name == link.name
    np.testing.assert_array_equal(dup.tf, link.tf)
    np.testing.assert_array_equal(dup.tf_to_WCS(), link.tf_to_WCS())
    original = link.tf
    dup.tf = rigid(rng)  # independent: moving the copy leaves the original
    np.testing.assert_array_equal(link.tf, original)


@pytest.mark.parametrize("make_copy", [Coordsys, copy.copy], ids=["Coordsys(other)", "copy"])
def test_copy_does_not_preserve_lock(arm, make_copy):
    """(3) Copy constructor ... The lock state is not preserved: a copy of a
    locked coordsys starts unlocked.  (Copy assignment: the same.)"""
    link = arm[1]
    link.lock()
    dup = make_copy(link)
    assert link.locked
    assert not dup.locked


# -- Constructors -------------------------------------------------------------------


def test_default_and_wcs_constructors():
    """(1)-(2) Default and WCS constructors create a coordinate system at the world
    origin with no backend.  coordsys(WCS_t) is a named alias for the default
    constructor: both produce a WCS-rooted coordinate system."""
    for cs in (Coordsys(), Coordsys(WCS), Coordsys(ninpos.WCS_t())):
        assert cs.is_wcs
        assert cs == WCS and cs == Coordsys()
        np.testing.assert_array_equal(cs.tf_to_WCS(), np.eye(4))
        np.testing.assert_array_equal(cs.origin_to(WCS), [0.0, 0.0, 0.0])
        assert cs.parent is None
        assert cs.depth == 0
    assert hash(Coordsys()) == hash(WCS) == hash(Coordsys(WCS))


# -- operator == --------------------------------------------------------------------


def test_equality_is_pointer_equality(arm):
    """operator==: returns true if *this and rhs share the same backend object
    (pointer equality)."""
    base, link, tool, cam = arm
    handles = [base, link, tool, cam]
    for i, a in enumerate(handles):
        for j, b in enumerate(handles):
            assert (a == b) == (i == j)
    assert tool.parent == link  # a new handle on the same backend
    assert tool.parent is not link
    assert (tool == "tool") is False


# -- lock / unlock ------------------------------------------------------------------


def test_lock_caches_and_skips_traversal(arm, rng):
    """lock() computes tf_to_WCS() once and stores the result.  While locked,
    every subsequent call to tf_to_WCS() returns the cached value without
    traversing the parent chain."""
    base, link, tool, cam = arm
    cached = tool.tf_to_WCS()
    tool.lock()
    assert tool.locked
    base.tf = rigid(rng)
    link.tf = rigid(rng)
    np.testing.assert_array_equal(tool.tf_to_WCS(), cached)
    # No traversal: zero hops suffice for a locked node.
    np.testing.assert_array_equal(tool.tf_to_WCS(hop_limit=0), cached)
    np.testing.assert_allclose(tool.tf_from_WCS(hop_limit=0), np.linalg.inv(cached), atol=1e-12)


def test_lock_state_not_preserved_by_copy_assignment(arm):
    """The lock state is not preserved by copy or copy-assignment: a copy of a
    locked coordsys starts unlocked."""
    tool = arm[2]
    tool.lock()
    assert not copy.copy(tool).locked
    assert not Coordsys(tool).locked
    assert not copy.deepcopy(tool).locked


def test_with_block_is_lockable(arm, rng):
    """coordsys satisfies the Lockable named requirement, so std::unique_lock can
    be used for exception-safe locking (Python: ``with cs:``, and ``try_lock``)."""
    base, link, tool, cam = arm
    cached = link.tf_to_WCS()
    with pytest.raises(KeyError):
        with link as entered:
            assert entered is link
            assert link.locked
            base.tf = rigid(rng)
            np.testing.assert_array_equal(link.tf_to_WCS(), cached)
            raise KeyError("leaves the block")
    assert not link.locked
    assert link.try_lock() is True
    assert link.locked


def test_with_block_traversal_stops_at_locked(arm, rng):
    """{ std::unique_lock lock {cs}; coord_tf tf = mapCS(cs_a, cs_b); //
    traversal stops at cs }  // cs unlocked here"""
    base, link, tool, cam = arm
    link_world = link.tf_to_WCS()
    with link:
        base.tf = rigid(rng)
        t = mapCS(tool, cam)
        expected = np.linalg.inv(world_of(cam)) @ link_world @ tool.tf
        np.testing.assert_allclose(t.tf, expected, atol=1e-12)
    assert not link.locked
    np.testing.assert_allclose(
        mapCS(tool, cam).tf, np.linalg.inv(world_of(cam)) @ world_of(tool), atol=1e-12
    )


def test_unlock_resumes_traversal(arm, rng):
    """unlock() clears the cache set by lock().  Subsequent calls to tf_to_WCS()
    resume full tree traversal."""
    base, link, tool, cam = arm
    tool.lock()
    base.tf = rigid(rng)
    tool.unlock()
    assert not tool.locked
    np.testing.assert_allclose(tool.tf_to_WCS(), world_of(tool), atol=1e-12)
    with pytest.raises(HopLimitExceededError):
        tool.tf_to_WCS(hop_limit=0)
