"""Algebraic laws on random trees (hypothesis), and a cross-check against
pytransform3d's TransformManager, an independent implementation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ninpos import WCS, Coordsys, mapCS

from helpers import rigid, world_of

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _transform_manager():
    """A new pytransform3d TransformManager, the reference tree."""
    mod = pytest.importorskip("pytransform3d.transform_manager",
                              reason="needs pytransform3d (pip install 'ninpos[test-peers]')")
    return mod.TransformManager()


def random_tree(seed, size):
    """``size`` nodes, each under a random earlier node or the world."""
    rng = np.random.default_rng(seed)
    nodes = []
    for i in range(size):
        parent = WCS if i == 0 or rng.random() < 0.2 else nodes[rng.integers(len(nodes))]
        nodes.append(Coordsys(parent, rigid(rng), name=f"n{i}"))
    return rng, nodes


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(1, 25))
def test_tf_from_wcs_inverts_tf_to_wcs(seed, size):
    _, nodes = random_tree(seed, size)
    for cs in nodes:
        np.testing.assert_allclose(cs.tf_from_WCS() @ cs.tf_to_WCS(), np.eye(4), atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(1, 25))
def test_world_is_composition_along_the_path(seed, size):
    _, nodes = random_tree(seed, size)
    for cs in nodes:
        np.testing.assert_allclose(cs.tf_to_WCS(), world_of(cs), atol=1e-10)
        np.testing.assert_allclose(
            cs.tf_to_WCS(), cs.parent.tf_to_WCS() @ cs.tf, atol=1e-10
        )


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(2, 20))
def test_mapcs_composes_and_inverts(seed, size):
    rng, nodes = random_tree(seed, size)
    a, b, c = (nodes[i] for i in rng.integers(size, size=3))
    ab, bc = mapCS(a, b), mapCS(b, c)
    np.testing.assert_allclose((bc @ ab).tf, mapCS(a, c).tf, atol=1e-9)
    np.testing.assert_allclose(ab.inverse().tf, mapCS(b, a).tf, atol=1e-9)
    np.testing.assert_allclose(
        ab.tf, np.linalg.inv(b.tf_to_WCS()) @ a.tf_to_WCS(), atol=1e-9
    )


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(2, 20), st.data())
def test_lock_changes_nothing_until_an_ancestor_moves(seed, size, data):
    rng, nodes = random_tree(seed, size)
    cs = nodes[data.draw(st.integers(0, size - 1))]
    others = [n for n in nodes if n != cs]
    before = {n: n.tf_to_WCS() for n in nodes}
    maps = {n: mapCS(cs, n).tf for n in others}
    cs.lock()
    np.testing.assert_array_equal(cs.tf_to_WCS(), before[cs])
    for n in nodes:  # descendants: the same up to the order of rounding
        np.testing.assert_allclose(n.tf_to_WCS(), before[n], atol=1e-12)
    for n in others:
        np.testing.assert_allclose(mapCS(cs, n).tf, maps[n], atol=1e-12)
    # Move an ancestor: cs and its descendants keep the cached pose.
    if not cs.parent.is_wcs:
        cs.parent.tf = rigid(rng)
        np.testing.assert_array_equal(cs.tf_to_WCS(), before[cs])
        cs.unlock()
        np.testing.assert_allclose(cs.tf_to_WCS(), world_of(cs), atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(seeds, st.integers(2, 30))
def test_against_pytransform3d(seed, size):
    tm = _transform_manager()
    rng, nodes = random_tree(seed, size)
    for cs in nodes:
        # pytransform3d's A2B maps coordinates in A to coordinates in B, the
        # same convention as a local transform (child -> parent).
        parent = "world" if cs.parent.is_wcs else cs.parent.name
        tm.add_transform(cs.name, parent, cs.tf)
    for _ in range(10):
        a, b = (nodes[i] for i in rng.integers(size, size=2))
        np.testing.assert_allclose(
            mapCS(a, b).tf, tm.get_transform(a.name, b.name), atol=1e-9
        )
        np.testing.assert_allclose(a.tf_to_WCS(), tm.get_transform(a.name, "world"), atol=1e-9)
        q = rng.normal(size=3)
        expected = tm.get_transform(a.name, b.name) @ np.append(q, 1.0)
        np.testing.assert_allclose(a.point(q).q_in(b), expected[:3], atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(seeds, st.integers(3, 20), st.data())
def test_reparent_keep_world_against_pytransform3d(seed, size, data):
    rng, nodes = random_tree(seed, size)
    cs = nodes[data.draw(st.integers(0, size - 1))]
    target = nodes[data.draw(st.integers(0, size - 1))]
    world = cs.tf_to_WCS()
    try:
        cs.set_parent(target, keep_world=True)
    except ValueError as exc:  # target is cs or one of its descendants
        assert "cycle" in str(exc)
        p = target
        while not p.is_wcs and p != cs:
            p = p.parent
        assert p == cs
        return
    np.testing.assert_allclose(cs.tf_to_WCS(), world, atol=1e-9)
    tm = _transform_manager()
    tm.add_transform("target", "world", target.tf_to_WCS())
    tm.add_transform("cs", "target", cs.tf)
    np.testing.assert_allclose(tm.get_transform("cs", "world"), world, atol=1e-9)


@pytest.mark.parametrize("depth", [1, 2, 50])
def test_long_chain_against_numpy_product(depth):
    rng = np.random.default_rng(depth)
    cs, expected = WCS, np.eye(4)
    for _ in range(depth):
        tf = rigid(rng, scale=0.1)
        cs = Coordsys(cs, tf)
        expected = expected @ tf
    np.testing.assert_allclose(cs.tf_to_WCS(), expected, atol=1e-10)
