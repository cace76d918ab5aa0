"""Memory stays flat over create / link / copy / map / drop cycles.

Measured two ways: ``tracemalloc`` (every Python, raw and NumPy allocation,
so node lock caches too) and the process RSS.  The default suite runs 20,000
cycles, ``python -m pytest -m slow`` a million.  Reference cycles through
values and handle subclasses are collected by ``gc``.
"""

import copy
import gc
import pickle
import tracemalloc
import weakref

import numpy as np
import pytest

import ninpos
from ninpos import WCS, Coordsys, CoordValue, mapCS, traits

from helpers import random_tf

TRAITS = [traits.Rigid3, traits.Affine3, traits.Offset3, traits.Rigid2]
RNG = np.random.default_rng(0)
TFS = {tr: [random_tf(tr.name, RNG) for _ in range(4)] for tr in TRAITS}


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def one_cycle(i):
    """Every kind of object made, linked, copied, mapped and dropped."""
    tr = TRAITS[i & 3]
    tfs = TFS[tr]
    root = Coordsys(WCS, tfs[0], traits=tr, name="root")
    a = Coordsys(root, tfs[1], name="a")
    b = Coordsys(a, tfs[2])
    c = Coordsys(root, tfs[3])
    b.lock()                          # allocates the node's cache
    link = b.linked_copy()
    cp = Coordsys(b)
    cp2 = copy.copy(c)
    dc = copy.deepcopy(b)
    b.tf_to_WCS()
    b.tf_from_WCS()
    t = mapCS(b, c)
    t2 = t.inverse() @ t
    v = CoordValue(b, None)
    w = t(v)
    u = v.to(WCS) if tr is not traits.Rigid2 else v
    q = t(tr.zero())
    with c:
        c.tf_to_WCS()
    c.set_parent(b, keep_world=True)
    c.set_parent(root)
    try:
        c.set_parent(c)
    except ValueError:
        pass
    try:
        a.tf = np.full(tr.tf_shape, np.nan)
    except ValueError:
        pass
    if i % 16 == 0:
        pickle.loads(pickle.dumps([b, link, v, t]))
    cl = ninpos.CoordCloud(b, np.zeros((4, tr.quantity_shape[0])))
    cl.array_in(WCS)
    br = ninpos.Bridge(b, c)
    br.tf  # noqa: B018
    b.unlock()
    del root, a, b, c, link, cp, cp2, dc, t, t2, v, w, u, q


def measure(cycles):
    """(tracemalloc growth, peak, RSS growth) over ``cycles`` after a warm-up."""
    for i in range(2000):
        one_cycle(i)
    gc.collect()
    rss0 = rss_bytes()
    tracemalloc.start()
    try:
        for i in range(200):
            one_cycle(i)
        gc.collect()
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for i in range(cycles):
            one_cycle(i)
        gc.collect()
        now, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return now - base, peak - base, rss_bytes() - rss0


def test_cycles_keep_memory_flat():
    grown, peak, rss = measure(20_000)
    print(f"\nleaks: 20000 cycles, traced growth {grown} B, peak {peak} B over the "
          f"loop, RSS growth {rss} B")
    # A leak of one 16-byte object a cycle would be 320 kB.
    assert grown < 64 * 1024, grown
    assert rss < 8 * 2**20, rss


@pytest.mark.slow
def test_a_million_cycles_keep_memory_flat():
    grown, peak, rss = measure(1_000_000)
    print(f"\nleaks: 1000000 cycles, traced growth {grown} B, peak {peak} B over the "
          f"loop, RSS growth {rss} B")
    assert grown < 64 * 1024, grown
    assert rss < 8 * 2**20, rss


class Box:
    """A plain GC-tracked object to close reference cycles with."""


class MyCS(Coordsys):
    """A Python subclass: has a __dict__, so it can be part of a cycle."""


def test_cycles_through_values_are_collected():
    gc.collect()
    refs = []
    for i in range(200):
        cs = Coordsys(WCS, TFS[traits.Rigid3][i & 3])
        box = Box()
        box.value = CoordValue(cs, [1.0, 2.0, 3.0])
        box.tf = mapCS(cs, WCS)
        box.self = box
        box.values = [box.value, box]
        sub = MyCS(cs, np.eye(4))
        sub.me = sub
        sub.value = CoordValue(sub)
        sub.box = box
        box.bridge = ninpos.Bridge(sub, cs)
        refs += [weakref.ref(box), weakref.ref(sub)]
        del cs, box, sub
    gc.collect()
    assert all(r() is None for r in refs)


def test_subclass_cycles_do_not_leak():
    def make():
        sub = MyCS(WCS, np.eye(4))
        sub.me = sub
        sub.child = MyCS(sub, np.eye(4))
        sub.child.up = sub

    for _ in range(500):
        make()
    gc.collect()
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        for _ in range(5000):
            make()
        gc.collect()
        now, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert now - base < 32 * 1024, now - base
