"""Deep structures: 150,000-node chains built, walked, copied, pickled, mapped
and freed, with no recursion anywhere (a C stack overflow would crash)."""

import copy
import gc
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ninpos
from ninpos import WCS, Coordsys, HopLimitExceededError, mapCS, pos_offset_default_hop_limit

DEPTH = 150_000


def local(k):
    """The local transform of the k-th node: a small turn about z and a step."""
    a = 1e-4 * ((k % 7) - 3)
    c, s = np.cos(a), np.sin(a)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = [1e-3, 2e-4 * (k % 3), 1e-5]
    return m


LOCALS = [local(k) for k in range(7 * 3)]   # local(k) depends on k mod 21


def build(parent, n, start=0):
    cs = parent
    for k in range(start, start + n):
        cs = Coordsys(cs, LOCALS[k % 21])
    return cs


def model_world(n, start=0, base=None):
    acc = np.eye(4) if base is None else base.copy()
    for k in range(start, start + n):
        acc = acc @ LOCALS[k % 21]
    return acc


@pytest.fixture(scope="module")
def chain():
    root = Coordsys(WCS, LOCALS[0])
    leaf = build(root, DEPTH - 1, start=1)
    return root, leaf, model_world(DEPTH)


def test_depth_and_walk(chain):
    root, leaf, want = chain
    assert leaf.depth == DEPTH
    with pytest.raises(HopLimitExceededError, match=f"hop_limit={pos_offset_default_hop_limit}"):
        leaf.tf_to_WCS()
    with pytest.raises(HopLimitExceededError, match=f"hop_limit={DEPTH - 1}"):
        leaf.tf_to_WCS(hop_limit=DEPTH - 1)
    np.testing.assert_allclose(leaf.tf_to_WCS(hop_limit=200_000), want, atol=1e-9)
    np.testing.assert_allclose(leaf.tf_to_WCS(hop_limit=DEPTH), want, atol=1e-9)
    np.testing.assert_allclose(leaf.tf_from_WCS(hop_limit=DEPTH), np.linalg.inv(want), atol=1e-9)
    with pytest.raises(HopLimitExceededError):
        leaf.lock()
    assert not leaf.locked


def test_cycle_refused(chain):
    root, leaf, want = chain
    for keep in (False, True):
        with pytest.raises(ValueError, match="cycle"):
            root.set_parent(leaf, keep_world=keep)
    assert root.parent == WCS and leaf.depth == DEPTH
    np.testing.assert_allclose(leaf.tf_to_WCS(hop_limit=200_000), want, atol=1e-9)


def test_copy_deepcopy_pickle(chain):
    root, leaf, want = chain
    c = Coordsys(leaf)
    assert c != leaf and c.depth == DEPTH
    np.testing.assert_array_equal(c.tf_to_WCS(hop_limit=200_000), leaf.tf_to_WCS(hop_limit=200_000))
    d = copy.deepcopy(leaf)
    assert d != leaf and d.depth == DEPTH
    np.testing.assert_array_equal(d.tf_to_WCS(hop_limit=200_000), leaf.tf_to_WCS(hop_limit=200_000))
    p = pickle.loads(pickle.dumps(leaf, protocol=pickle.HIGHEST_PROTOCOL))
    assert p != leaf and p.depth == DEPTH
    np.testing.assert_array_equal(p.tf_to_WCS(hop_limit=200_000), leaf.tf_to_WCS(hop_limit=200_000))
    # The copies are independent trees: moving the original's root moves
    # neither the deep copy nor the unpickled one.
    old = root.tf
    try:
        root.tf = np.eye(4)
        np.testing.assert_allclose(d.tf_to_WCS(hop_limit=200_000), want, atol=1e-9)
        np.testing.assert_allclose(p.tf_to_WCS(hop_limit=200_000), want, atol=1e-9)
        assert not np.allclose(leaf.tf_to_WCS(hop_limit=200_000), want, atol=1e-9)
    finally:
        root.tf = old


def test_map_between_deep_leaves():
    half = DEPTH // 2
    root = Coordsys(WCS, LOCALS[0])
    fork = build(root, half - 1, start=1)
    a = build(fork, half, start=half)
    b = build(fork, half, start=half + 5)
    w_fork = model_world(half)
    wa = model_world(half, half, w_fork)
    wb = model_world(half, half + 5, w_fork)
    with pytest.raises(HopLimitExceededError, match="hop_limit=1024"):
        mapCS(a, b)
    t = mapCS(a, b, hop_limit=half)          # each side counts its own hops to the fork
    np.testing.assert_allclose(t.tf, np.linalg.inv(wb) @ wa, atol=1e-9)
    with pytest.raises(HopLimitExceededError, match=f"hop_limit={half - 1}"):
        mapCS(a, b, hop_limit=half - 1)
    # keep_world on a deep node: recomputed through 75k nodes each way.
    w_before = a.tf_to_WCS(hop_limit=DEPTH)
    a.set_parent(b, keep_world=True)
    np.testing.assert_allclose(a.tf_to_WCS(hop_limit=DEPTH + 1), w_before, atol=1e-9)
    assert a.depth == DEPTH + 1


def test_dropping_parent_handles_keeps_parents_alive():
    parent = Coordsys(WCS, local(1), name="parent")
    child = Coordsys(parent, local(2))
    want = parent.tf_to_WCS()
    del parent
    gc.collect()
    junk = [Coordsys(WCS, local(3)) for _ in range(1000)]   # reuse freed memory
    assert child.parent.name == "parent"
    np.testing.assert_array_equal(child.parent.tf_to_WCS(), want)
    np.testing.assert_allclose(child.tf_to_WCS(), want @ local(2), atol=1e-15)
    del junk


FREE_SCRIPT = textwrap.dedent("""
    import copy, gc, pickle, sys
    import numpy as np
    from ninpos import WCS, Coordsys
    n = int(sys.argv[1])
    m = np.eye(4); m[0, 3] = 1.0
    def chain(n):
        cs = Coordsys(WCS, m)
        for _ in range(n - 1):
            cs = Coordsys(cs, m)
        return cs
    # 1. only the leaf handle holds the chain
    leaf = chain(n); del leaf
    # 2. copies, deep copies, unpickled chains, locks on the way
    leaf = chain(n)
    c = Coordsys(leaf); d = copy.deepcopy(leaf); p = pickle.loads(pickle.dumps(leaf))
    p.lock(hop_limit=n)
    del leaf, c, d, p
    # 3. a handle in the middle: its subtree is freed first, then the rest
    leaf = chain(n)
    mid = leaf
    for _ in range(n // 2):
        mid = mid.parent
    del leaf; gc.collect(); del mid
    # 4. freed at interpreter exit
    keep = chain(n)
    print("ok")
""")


def _small_stack():
    """A 1 MiB C stack for the child: a free that recursed once per node (even
    a few dozen bytes a level) would overflow it at this depth."""
    import resource

    hard = resource.getrlimit(resource.RLIMIT_STACK)[1]
    resource.setrlimit(resource.RLIMIT_STACK, (1 << 20, hard))


@pytest.mark.parametrize("n", [DEPTH])
def test_freeing_deep_chains_does_not_crash(n):
    # The child imports the same ninpos as this process (in-place or installed).
    here = os.path.dirname(os.path.dirname(os.path.abspath(ninpos.__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [here] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    r = subprocess.run([sys.executable, "-c", FREE_SCRIPT, str(n)], capture_output=True,
                       text=True, timeout=300, env=env, preexec_fn=_small_stack)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert r.stdout.strip() == "ok"
