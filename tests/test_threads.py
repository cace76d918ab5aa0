"""Concurrent use from several threads (the contract is docs/threading.md).

Workers start together on a ``threading.Barrier`` (SciPy's
``_run_concurrent_barrier`` pattern).  A writer alternates the tree between
two known states; every concurrent read must equal the answer of one of them
(never a torn or stale mixture), and nothing may crash or raise.  Each test
runs for a bounded wall time (well under a second).
"""

import threading
import time

import numpy as np
import pytest

import ninpos
from ninpos import WCS, Coordsys, CoordValue, mapCS, traits

from frame_model import embed
from helpers import random_tf

DURATION = 0.4   # seconds each test runs its workers
N_READERS = 3


def run_concurrent(workers, duration=DURATION):
    """Start ``workers`` (callables taking a stop Event) together; re-raise the
    first exception any of them met."""
    barrier = threading.Barrier(len(workers))
    stop = threading.Event()
    errors = []

    def wrap(fn):
        def run():
            barrier.wait()
            try:
                fn(stop)
            except BaseException as exc:   # noqa: BLE001 - reported below
                errors.append(exc)
                stop.set()
        return run

    threads = [threading.Thread(target=wrap(w)) for w in workers]
    for t in threads:
        t.start()
    time.sleep(duration)
    stop.set()
    for t in threads:
        t.join(timeout=30)
        assert not t.is_alive(), "a worker hung"
    if errors:
        raise errors[0]


def matches_one(got, answers):
    return any(np.allclose(got, a, rtol=0, atol=1e-9) for a in answers)


@pytest.mark.parametrize("tr", [traits.Rigid3, traits.Affine3, traits.Offset3,
                                traits.Rigid2], ids=lambda t: t.name)
def test_readers_see_one_of_two_moves(tr):
    rng = np.random.default_rng(0)
    root = Coordsys(WCS, random_tf(tr.name, rng), traits=tr)
    mid = Coordsys(root, random_tf(tr.name, rng))
    leaf = Coordsys(mid, random_tf(tr.name, rng))
    other = Coordsys(root, random_tf(tr.name, rng))
    states = [random_tf(tr.name, rng), random_tf(tr.name, rng)]
    answers_world, answers_map = [], []
    for s in states:
        mid.tf = s
        answers_world.append(leaf.tf_to_WCS())
        answers_map.append(mapCS(leaf, other).tf)
    reads = [0] * N_READERS

    def writer(stop):
        i = 0
        while not stop.is_set():
            mid.tf = states[i & 1]
            i += 1

    def reader(k):
        def read(stop):
            out = np.empty(tr.tf_shape)
            while not stop.is_set():
                assert matches_one(leaf.tf_to_WCS(), answers_world)
                leaf.tf_to_WCS(out=out)
                assert matches_one(out, answers_world)
                assert matches_one(mapCS(leaf, other).tf, answers_map)
                assert matches_one(np.linalg.inv(embed(tr.name, leaf.tf_from_WCS())),
                                   [embed(tr.name, a) for a in answers_world])
                reads[k] += 1
        return read

    run_concurrent([writer] + [reader(k) for k in range(N_READERS)])
    assert all(r > 0 for r in reads)


def test_reparent_lock_unlock_under_readers():
    """A writer re-parents a subtree between two parents, locks and unlocks;
    readers see one of the possible answers."""
    rng = np.random.default_rng(1)
    a = Coordsys(WCS, random_tf("Rigid3", rng))
    b = Coordsys(WCS, random_tf("Rigid3", rng))
    node = Coordsys(a, random_tf("Rigid3", rng))
    leaf = Coordsys(node, random_tf("Rigid3", rng))
    value = CoordValue(leaf, [1.0, 2.0, 3.0])
    # The answers: under a, under b; locks do not change them because nothing
    # moves while a lock is held (a lock caches the current value).
    answers, value_answers = [], []
    for p in (a, b):
        node.set_parent(p)
        answers.append(leaf.tf_to_WCS())
        value_answers.append(value.q_in(WCS))
    node.set_parent(a)

    def writer(stop):
        i = 0
        while not stop.is_set():
            node.set_parent(b if i & 1 else a)
            if i % 3 == 0:
                node.lock()
                node.unlock()
            if i % 5 == 0:
                leaf.lock()
                leaf.unlock()
            i += 1

    def reader(stop):
        while not stop.is_set():
            assert matches_one(leaf.tf_to_WCS(), answers)
            assert matches_one(mapCS(leaf, WCS).tf, answers)
            assert matches_one(value.q_in(WCS), value_answers)
            assert leaf.depth == 3
            # A copy made concurrently is one of the two states too.
            assert matches_one(Coordsys(leaf).tf_to_WCS(), answers)

    run_concurrent([writer] + [reader] * N_READERS)


def test_each_thread_with_its_own_handle_may_lock():
    """``with`` on separate linked handles of one node from several threads:
    the node ends unlocked, and reads inside each block are the locked value."""
    rng = np.random.default_rng(2)
    root = Coordsys(WCS, random_tf("Rigid3", rng))
    leaf = Coordsys(root, random_tf("Rigid3", rng))
    want = leaf.tf_to_WCS()

    def worker(stop):
        h = leaf.linked_copy()     # one handle per thread: its own with-stack
        while not stop.is_set():
            with h:
                assert np.array_equal(h.tf_to_WCS(), want)

    run_concurrent([worker] * 4)
    # Several handles share the node's one lock flag: a block exiting unlocks
    # it even if another thread's block is open (documented); at the end all
    # blocks are closed.
    assert not leaf.locked


def test_cloud_readers_see_one_of_two_moves():
    rng = np.random.default_rng(3)
    root = Coordsys(WCS, random_tf("Rigid3", rng))
    leaf = Coordsys(root, random_tf("Rigid3", rng))
    pts = rng.uniform(-1, 1, (2000, 3))
    cloud = ninpos.CoordCloud(leaf, pts)
    states = [random_tf("Rigid3", rng), random_tf("Rigid3", rng)]
    answers = []
    for s in states:
        root.tf = s
        answers.append(cloud.array_in(WCS).copy())

    def writer(stop):
        i = 0
        while not stop.is_set():
            root.tf = states[i & 1]
            i += 1

    def reader(stop):
        out = np.empty_like(pts)
        while not stop.is_set():
            cloud.array_in(WCS, out=out)
            assert matches_one(out, answers)

    run_concurrent([writer] + [reader] * N_READERS)


def test_bridge_readers_see_one_of_two_moves():
    rng = np.random.default_rng(4)
    root = Coordsys(WCS, random_tf("Rigid3", rng))
    a = Coordsys(root, random_tf("Rigid3", rng))
    b = Coordsys(WCS, random_tf("Rigid3", rng))
    br = ninpos.Bridge(a, b)
    states = [random_tf("Rigid3", rng), random_tf("Rigid3", rng)]
    answers = []
    for s in states:
        root.tf = s
        answers.append(mapCS(a, b).tf)

    def writer(stop):
        i = 0
        while not stop.is_set():
            root.tf = states[i & 1]
            if i % 4 == 0:
                a.lock()
                a.unlock()
            i += 1

    def reader(stop):
        while not stop.is_set():
            assert matches_one(br.tf, answers)

    run_concurrent([writer] + [reader] * N_READERS)


def _sample(t):
    """The sample a writer records at stamp t: a turn of t about z, (t, 2t, 0)."""
    m = np.eye(4)
    c, s = np.cos(t), np.sin(t)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = (t, 2 * t, 0.0)
    return m


def test_history_writer_under_stamped_readers():
    # One writer appends samples (pruning and compacting the history as it
    # goes: a short cache_time); readers copy the history, look up stamps in
    # it, and run tf_series over its range.  Every answer is a whole sample
    # or the interpolation of two (never a torn one), or an
    # ExtrapolationError when the stamp was pruned meanwhile.
    import sys

    base = Coordsys(WCS, np.eye(4), name="base")
    arm = Coordsys(base, np.eye(4), name="arm")
    arm.cache_time = 0.05
    arm.set_tf(_sample(0.0), stamp=0.0)
    step = 1e-3

    def writer(stop):
        k = 1
        while not stop.is_set():
            arm.set_tf(_sample(k * step), stamp=k * step)
            if k % 7 == 0:      # and an out-of-order one, inside the window
                arm.set_tf(_sample((k - 2.5) * step), stamp=(k - 2.5) * step)
            k += 1

    def reader(stop):
        rng = np.random.default_rng()
        while not stop.is_set():
            stamps, tfs = arm.history()
            assert np.all(np.diff(stamps) > 0)
            for t, tf in zip(stamps[::5], tfs[::5], strict=True):
                np.testing.assert_array_equal(tf, _sample(t))
            t = stamps[rng.integers(len(stamps))]
            try:
                got = mapCS(arm, WCS, stamp=t).tf
            except ninpos.ExtrapolationError:
                continue
            np.testing.assert_array_equal(got, _sample(t))
            ts = np.sort(rng.uniform(stamps[0], stamps[-1], size=64))
            try:
                series = ninpos.tf_series(arm, WCS, ts)
            except ninpos.ExtrapolationError:
                continue
            for t, m in zip(ts[::8], series[::8], strict=True):
                np.testing.assert_allclose(m, _sample(t), atol=1e-9)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    try:
        run_concurrent([writer] + [reader] * N_READERS)
    finally:
        sys.setswitchinterval(old)
    assert arm.history()[0][-1] > 0.05
