"""Bridge: a live mapping between two coordinate systems."""

import copy
import gc
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ninpos import (
    WCS,
    Bridge,
    Coordsys,
    CoordTf,
    HopLimitExceededError,
    Rigid2,
    Rigid3,
    mapCS,
    pos_offset_default_hop_limit,
)

from helpers import rigid, world_of


def shift(x, y=0.0, z=0.0):
    m = np.eye(4)
    m[:3, 3] = [x, y, z]
    return m


def assert_tf(br, a, b):
    np.testing.assert_allclose(br.tf, mapCS(a, b).tf, rtol=0, atol=1e-9)


def test_bridge_follows_moves_and_matches_numpy():
    rng = np.random.default_rng(0)
    base = Coordsys(WCS, rigid(rng))
    arm = Coordsys(base, rigid(rng))
    tool = Coordsys(arm, rigid(rng))
    cam = Coordsys(base, rigid(rng))
    br = Bridge(tool, cam)
    for _ in range(5):
        np.testing.assert_allclose(br.tf, np.linalg.inv(world_of(cam)) @ world_of(tool), atol=1e-12)
        arm.linked_copy().tf = rigid(rng)       # through another handle
        cam.tf = rigid(rng)
    tool.set_parent(cam)
    np.testing.assert_allclose(br.tf, np.linalg.inv(world_of(cam)) @ world_of(tool), atol=1e-12)


def test_bridge_maps_everything_coordtf_maps():
    rng = np.random.default_rng(1)
    a = Coordsys(WCS, rigid(rng))
    b = Coordsys(a, rigid(rng))
    br = Bridge(b, WCS)
    t = mapCS(b, WCS)
    q = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(br(q), t(q), atol=1e-12)
    np.testing.assert_allclose(br(q, vector=True), t(q, vector=True), atol=1e-12)
    pts = rng.normal(size=(10, 3)).astype(np.float32)
    r = br(pts)
    assert r.dtype == np.float32
    np.testing.assert_allclose(r, t(pts), atol=1e-5)
    out = np.empty_like(pts)
    assert br(pts, out=out) is out
    v = br(b.point(q))
    assert v.cs == WCS
    np.testing.assert_allclose(v.q, t(q), atol=1e-12)
    c = br(b.cloud(pts, vector=True))
    assert c.is_vector and c.cs == WCS
    np.testing.assert_allclose(c.array, t(pts, vector=True), atol=1e-5)
    with pytest.raises(ValueError, match="not in the source"):
        br(a.point(q))
    with pytest.raises(ValueError, match="not in the source"):
        br(a.cloud(pts))
    np.testing.assert_allclose(np.asarray(br), t.tf, atol=1e-12)


def test_bridge_ends_inverse_snapshot_repr():
    rng = np.random.default_rng(2)
    a = Coordsys(WCS, rigid(rng), name="a")
    b = Coordsys(a, rigid(rng), name="b")
    br = Bridge(b, a)
    assert br.src == b and br.dst == a and br.src is not b
    assert br.hop_limit == pos_offset_default_hop_limit and br.traits is Rigid3
    inv = br.inverse()
    assert isinstance(inv, Bridge) and inv.src == a and inv.dst == b
    np.testing.assert_allclose(inv.tf @ br.tf, np.eye(4), atol=1e-12)
    snap = br.snapshot()
    assert isinstance(snap, CoordTf) and snap.src == b and snap.dst == a
    before = snap.tf
    b.tf = rigid(rng)
    np.testing.assert_array_equal(snap.tf, before)       # a snapshot does not follow
    np.testing.assert_allclose(br.tf, b.tf, atol=1e-12)  # the bridge does
    np.testing.assert_allclose(inv.tf, np.linalg.inv(b.tf), atol=1e-12)
    assert "Bridge" in repr(br) and "'b'" in repr(br) and "'a'" in repr(br)
    w = Bridge(WCS, b)
    assert w.src == WCS
    np.testing.assert_allclose(w.tf, np.linalg.inv(world_of(b)), atol=1e-12)
    np.testing.assert_allclose(Bridge(WCS, WCS).tf, np.eye(4))


def test_numpy_does_not_mix_into_bridge_algebra():
    a = Coordsys(WCS, shift(1.0))
    br = Bridge(a, WCS)
    np.testing.assert_array_equal(np.asarray(br), shift(1.0))
    for op in (lambda: np.eye(4) @ br, lambda: br @ np.eye(4), lambda: np.eye(4) + br):
        with pytest.raises(TypeError):
            op()


def test_bridge_rigid2():
    th = 0.5
    tf = np.array([[np.cos(th), -np.sin(th), 1.0], [np.sin(th), np.cos(th), 2.0], [0, 0, 1]])
    a = Coordsys(WCS, tf, traits=Rigid2)
    br = Bridge(a, WCS)
    assert br.tf.shape == (3, 3) and br.traits is Rigid2
    np.testing.assert_allclose(br([1.0, 0.0]), tf[:2, :2] @ [1.0, 0.0] + tf[:2, 2], atol=1e-12)


def test_bridge_bad_input():
    a = Coordsys(WCS, np.eye(4))
    p = Coordsys(WCS, np.eye(3), traits=Rigid2)
    with pytest.raises(TypeError, match="cannot bridge: mismatched traits"):
        Bridge(a, p)
    with pytest.raises(TypeError, match="must be a Coordsys or WCS"):
        Bridge(a, "world")
    with pytest.raises(ValueError, match="hop_limit must be >= 0"):
        Bridge(a, WCS, hop_limit=-1)
    with pytest.raises(TypeError):
        Bridge(a, WCS, hop_limit="many")


def test_bridge_hop_limit():
    n = WCS
    for _ in range(5):
        n = Coordsys(n, shift(1.0))
    br = Bridge(n, WCS, hop_limit=4)
    assert br.hop_limit == 4
    with pytest.raises(HopLimitExceededError, match="hop_limit=4"):
        _ = br.tf
    n.parent.lock()                   # now 1 hop, then the cache
    np.testing.assert_allclose(br.tf, shift(5.0), atol=1e-12)
    n.parent.unlock()
    with pytest.raises(HopLimitExceededError):
        br([0.0, 0.0, 0.0])
    np.testing.assert_allclose(Bridge(n, WCS, hop_limit=5).tf, shift(5.0), atol=1e-12)
    zero = Bridge(n, WCS, hop_limit=0)
    with pytest.raises(HopLimitExceededError):
        _ = zero.tf
    n.lock()
    np.testing.assert_allclose(zero.tf, shift(5.0), atol=1e-12)


def test_no_recompute_when_path_unchanged():
    rng = np.random.default_rng(3)
    root = Coordsys(WCS, rigid(rng))
    common = Coordsys(root, rigid(rng))
    left = Coordsys(common, rigid(rng))
    right = Coordsys(common, rigid(rng))
    elsewhere = Coordsys(root, rigid(rng))
    br = Bridge(left, right)
    _ = br.tf
    assert br._recomputes == 1
    for _ in range(3):
        _ = br.tf
        br([0.0, 0.0, 0.0])
    assert br._recomputes == 1                       # nothing changed at all
    elsewhere.tf = rigid(rng)                        # off the path
    common.tf = rigid(rng)                           # the common ancestor: not read
    root.tf = rigid(rng)                             # above it
    Coordsys(WCS, np.eye(4)).lock()
    assert_tf(br, left, right)
    assert br._recomputes == 1
    left.linked_copy().tf = rigid(rng)               # on the path, through another handle
    assert_tf(br, left, right)
    assert br._recomputes == 2
    right.lock()
    assert_tf(br, left, right)
    assert br._recomputes == 3
    right.unlock()
    assert_tf(br, left, right)
    assert br._recomputes == 4


@pytest.mark.parametrize("change", ["lock", "unlock", "reparent", "lock_above"])
def test_move_together_with_a_path_change(change):
    """A move on the path and, before the next use, a change of the path
    itself: the bridge must not reuse the recorded path."""
    rng = np.random.default_rng(8)
    root = Coordsys(WCS, rigid(rng))
    mid = Coordsys(root, rigid(rng))
    low = Coordsys(mid, rigid(rng))
    leaf = Coordsys(low, rigid(rng))
    other = Coordsys(root, rigid(rng))
    if change == "unlock":
        low.lock()
    br = Bridge(leaf, other)
    assert_tf(br, leaf, other)
    leaf.tf = rigid(rng)                 # a value on the path ...
    if change == "lock":                 # ... and where the walk ends
        low.lock()
    elif change == "unlock":
        low.unlock()
    elif change == "reparent":
        low.set_parent(other)
    else:
        mid.lock()
    mid.tf = rigid(rng)
    assert_tf(br, leaf, other)
    root.tf = rigid(rng)
    assert_tf(br, leaf, other)


def test_reparented_ancestor_above_the_common_one_is_seen():
    """One side ends at a lock, so the common ancestor's own walk to the world is
    on the path; re-parenting that ancestor and moving its new parent must show
    (found by the random-mutation test below)."""
    rng = np.random.default_rng(4)
    top = Coordsys(WCS, rigid(rng))
    child = Coordsys(top, rigid(rng))
    other = Coordsys(WCS, rigid(rng))
    child.lock()
    br = Bridge(child, top)
    assert_tf(br, child, top)
    top.set_parent(other)
    assert_tf(br, child, top)
    other.tf = rigid(rng)                # now on the path: must not be missed
    assert_tf(br, child, top)


def test_moves_above_a_lock_show_only_after_unlock():
    rng = np.random.default_rng(4)
    top = Coordsys(WCS, rigid(rng))
    mid = Coordsys(top, rigid(rng))
    leaf = Coordsys(mid, rigid(rng))
    other = Coordsys(WCS, rigid(rng))
    br = Bridge(leaf, other)
    mid.lock()
    locked_tf = br.tf
    n = br._recomputes
    top.tf = rigid(rng)                              # above the lock: hidden
    top.linked_copy().tf = rigid(rng)
    np.testing.assert_array_equal(br.tf, locked_tf)
    assert br._recomputes == n                       # and no recompute
    mid.unlock()
    np.testing.assert_allclose(br.tf, np.linalg.inv(world_of(other)) @ world_of(leaf), atol=1e-12)
    assert br._recomputes == n + 1


def test_reparent_above_lock_changes_ancestor():
    # leaf -> mid(locked) -> a ; other -> a.  Re-parenting mid's parent chain
    # (above the lock) changes where the common ancestor is: checked, not missed.
    rng = np.random.default_rng(5)
    a = Coordsys(WCS, rigid(rng))
    b = Coordsys(a, rigid(rng))
    mid = Coordsys(b, rigid(rng))
    leaf = Coordsys(mid, rigid(rng))
    other = Coordsys(b, rigid(rng))
    br = Bridge(leaf, other)
    mid.lock()
    assert_tf(br, leaf, other)
    b2 = Coordsys(WCS, rigid(rng))
    other.set_parent(b2)
    assert_tf(br, leaf, other)
    b.set_parent(b2)
    assert_tf(br, leaf, other)


def test_bridge_survives_freed_intermediate_nodes():
    rng = np.random.default_rng(6)
    chain = [Coordsys(WCS, rigid(rng))]
    for _ in range(20):
        chain.append(Coordsys(chain[-1], rigid(rng)))
    leaf = chain[-1]
    br = Bridge(leaf, WCS)
    _ = br.tf
    leaf.set_parent(WCS)
    del chain[:-1]
    gc.collect()
    for _ in range(50):                   # new nodes may reuse the old addresses
        Coordsys(WCS, rigid(rng))
    np.testing.assert_allclose(br.tf, leaf.tf, atol=1e-12)
    np.testing.assert_allclose(br.tf, leaf.tf, atol=1e-12)


def test_bridge_deepcopy_keeps_links_copy_shares_trees():
    rng = np.random.default_rng(7)
    a = Coordsys(WCS, rigid(rng))
    b = Coordsys(a, rigid(rng))
    br = Bridge(b, a, hop_limit=7)
    a2, br2 = copy.deepcopy((a, br))
    assert isinstance(br2, Bridge)
    assert br2.hop_limit == 7 and br2.dst == a2 and not (br2.dst == a)
    np.testing.assert_allclose(br2.tf, br.tf, atol=1e-12)
    a2.tf = rigid(rng)                         # not on the path of b -> a
    br2.src.tf = shift(1.0)
    np.testing.assert_allclose(br2.tf, shift(1.0), atol=1e-12)
    assert not np.allclose(br.tf, shift(1.0))
    br3 = copy.copy(br)
    assert isinstance(br3, Bridge) and br3 is not br and br3.hop_limit == 7
    assert br3.src == b and br3.dst == a
    b.tf = shift(2.0)
    np.testing.assert_allclose(br3.tf, shift(2.0), atol=1e-12)


def test_bridge_pickles_as_its_snapshot():
    # A pickled bridge is its current matrix (a CoordTf with detached ends):
    # the unpickling process cannot see the trees move (docs/design.md,
    # "Chunked clouds and interop").
    rng = np.random.default_rng(8)
    a = Coordsys(WCS, rigid(rng), name="a")
    b = Coordsys(a, rigid(rng), name="b")
    br = Bridge(b, WCS)
    t = pickle.loads(pickle.dumps(br))
    assert isinstance(t, CoordTf) and not isinstance(t, Bridge)
    np.testing.assert_array_equal(t.tf, br.tf)
    assert t.src.name == "b" and t.dst == WCS
    a.tf = rigid(rng)
    assert not np.allclose(br.tf, t.tf)        # the bridge follows, the snapshot does not


# -- random trees, moves, re-parentings and locks, against a fresh mapCS ---------------

OPS = st.lists(st.tuples(st.sampled_from(["move", "move_linked", "reparent", "lock",
                                          "unlock", "use"]),
                         st.integers(0, 9), st.integers(0, 10), st.integers(0, 2**31)),
               min_size=1, max_size=40)


@settings(max_examples=80, deadline=None)
@given(ops=OPS, seed=st.integers(0, 2**31))
def test_bridges_track_random_mutations(ops, seed):
    rng = np.random.default_rng(seed)
    nodes = []
    for i in range(10):
        parent = WCS if i == 0 or rng.random() < 0.2 else nodes[rng.integers(i)]
        nodes.append(Coordsys(parent, rigid(rng)))
    ends = [WCS] + nodes
    pairs = [(ends[rng.integers(11)], ends[rng.integers(11)]) for _ in range(6)]
    bridges = [Bridge(a, b) for a, b in pairs]
    for br, (a, b) in zip(bridges, pairs, strict=True):
        assert_tf(br, a, b)
    for op, i, j, s in ops:
        r = np.random.default_rng(s)
        n = nodes[i]
        if op == "move":
            n.tf = rigid(r)
        elif op == "move_linked":
            n.linked_copy().tf = rigid(r)
        elif op == "reparent":
            target = WCS if j == 10 else nodes[j]
            try:
                n.set_parent(target, keep_world=bool(s & 1))
            except ValueError:
                pass                              # would make a cycle: refused
        elif op == "lock":
            n.linked_copy().lock()
        elif op == "unlock":
            n.unlock()
        for br, (a, b) in zip(bridges, pairs, strict=True):
            assert_tf(br, a, b)
            before = br._recomputes
            assert_tf(br, a, b)
            assert br._recomputes == before       # a second use never recomputes
