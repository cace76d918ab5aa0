"""tf_series: its run in pieces without the GIL, and Ctrl-C during it
(docs/guide/time.md, "Many stamps: tf_series")."""

import _thread
import threading

import numpy as np
import pytest

from ninpos import WCS, Affine3, Coordsys, mapCS, tf_series

from helpers import affine, rigid


def _deep_chain(rng, depth, traits=None):
    """A chain of ``depth`` nodes, each with samples at 0 and 1 (every stamp
    inside (0, 1) interpolates at every node)."""
    parent, nodes = WCS, []
    make = affine if traits is Affine3 else rigid
    for _ in range(depth):
        cs = Coordsys(parent, make(rng), traits=traits)
        cs.set_tf(make(rng), stamp=0.0)
        cs.set_tf(make(rng), stamp=1.0)
        nodes.append(cs)
        parent = cs
    return nodes


def _state(nodes):
    return [(cs.tf.tobytes(), cs.history()[0].tobytes(), cs.history()[1].tobytes(),
             cs.cache_time) for cs in nodes]


def test_ctrl_c_stops_a_long_series_and_leaves_the_tree_unchanged(sigint):
    rng = np.random.default_rng(21)
    nodes = _deep_chain(rng, 400)
    leaf = nodes[-1]
    before = _state(nodes)
    # 2e5 stamps x 400 interpolated hops: seconds of work, 26 MB of output
    stamps = np.linspace(0.0, 1.0, 200_000)
    out = np.full((len(stamps), 4, 4), np.nan)
    timer = threading.Timer(0.2, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            tf_series(leaf, WCS, stamps, out=out)
    finally:
        timer.cancel()
        timer.join()
    # it stopped between pieces: out is partly written, not whole
    assert np.isnan(out[-1]).all()
    assert _state(nodes) == before
    # and the tree answers as before
    few = stamps[[1, 5000, -2]]
    got = tf_series(leaf, WCS, few)
    for k, t in enumerate(few):
        np.testing.assert_array_equal(got[k], mapCS(leaf, WCS, stamp=t).tf)


@pytest.mark.parametrize("T", [0, 1, 63, 64, 65, 129, 1000])
def test_series_in_blocks_equals_stamped_mapcs(T):
    # the run takes 64 stamps at a time: every length around the blocks
    rng = np.random.default_rng(22 + T)
    nodes = _deep_chain(rng, 5)
    side = Coordsys(nodes[1], rigid(rng))
    side.set_tf(rigid(rng), stamp=0.0)
    side.set_tf(rigid(rng), stamp=1.0)
    side.set_tf(rigid(rng), stamp=0.5)
    stamps = rng.uniform(0.0, 1.0, T)
    stamps[::3] = np.sort(stamps[::3])
    if T > 10:
        stamps[4] = 0.5        # exactly a sample
        stamps[7] = 1.0
    got = tf_series(nodes[-1], side, stamps)
    assert got.shape == (T, 4, 4)
    for k, t in enumerate(stamps):
        np.testing.assert_array_equal(got[k], mapCS(nodes[-1], side, stamp=t).tf)


def test_affine_series_with_out_equals_stamped_mapcs():
    rng = np.random.default_rng(23)
    nodes = _deep_chain(rng, 3, Affine3)
    side = Coordsys(nodes[0], affine(rng), traits=Affine3)
    stamps = np.sort(rng.uniform(0, 1, 100))
    out = np.empty((100, 4, 4))
    assert tf_series(nodes[-1], side, stamps, out=out) is out
    for k, t in enumerate(stamps):
        np.testing.assert_array_equal(out[k], mapCS(nodes[-1], side, stamp=t).tf)
