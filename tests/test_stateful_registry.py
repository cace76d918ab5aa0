"""Model-based stateful testing of a ``Frames`` registry, its calls made
from a second thread as well as the main one.

A hypothesis ``RuleBasedStateMachine`` adds, sets (new parents made
unconnected), re-parents through ``Frames.set`` and behind the registry's
back (``Coordsys.set_parent``), moves, removes, pickles and selects; each
call runs in the main thread or in a worker thread (joined before the next
step, so the serial model stays exact).  After every step ``len``,
``names`` (parents first), ``parent_of``, ``children_of``,
``is_connected``, ``poses()`` (all and selected), ``str()`` and each frame's
walk are compared with a pure-Python model of names, parents and local
transforms (docs/design.md, "Named frames and robot models").
"""

import os
import pickle
import queue
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from ninpos import Frames, transforms

picks = st.integers(min_value=0, max_value=10**6)
seeds = st.integers(min_value=0, max_value=2**32 - 1)
threads = st.booleans()


class Worker:
    """One thread that runs calls handed to it, one at a time."""

    def __init__(self):
        self.jobs = queue.Queue()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while True:
            fn, box = self.jobs.get()
            try:
                box.append(("ok", fn()))
            except BaseException as exc:   # noqa: BLE001 - handed back
                box.append(("err", exc))
            box.append(None)

    def call(self, fn):
        box = []
        self.jobs.put((fn, box))
        while len(box) < 2:
            self.thread.join(0.001)
        kind, value = box[0]
        if kind == "err":
            raise value
        return value


WORKER = Worker()


def world(model, name):
    m = np.eye(4)
    while name is not None:
        parent, tf = model[name]
        m = tf @ m
        name = parent
    return m


class Registry(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.fr = Frames()
        self.model = {"world": (None, np.eye(4))}   # name -> (parent, local)
        self.unconnected = set()
        self.count = 0

    def run(self, in_thread, fn):
        return WORKER.call(fn) if in_thread else fn()

    def name(self, i):
        names = sorted(self.model)
        return names[i % len(names)]

    def new_name(self):
        self.count += 1
        return f"n{self.count}"

    def below(self, a, b):
        """True when ``b`` is ``a`` or one of its descendants."""
        while b is not None:
            if b == a:
                return True
            b = self.model[b][0]
        return False

    @rule(p=picks, seed=seeds, t=threads)
    def add(self, p, seed, t):
        parent, name = self.name(p), self.new_name()
        rng = np.random.default_rng(seed)
        tf = transforms.from_rotvec(rng.normal(size=3), rng.normal(size=3))
        self.run(t, lambda: self.fr.add(name, parent, tf))
        self.model[name] = (parent, tf)

    @rule(c=picks, p=picks, seed=seeds, new_parent=st.booleans(), t=threads)
    def set(self, c, p, seed, new_parent, t):
        child = self.name(c)
        parent = self.new_name() if new_parent else self.name(p)
        tf = transforms.from_rotvec(np.random.default_rng(seed).normal(size=3), [0.0, 1.0, 2.0])
        if child == "world" or child == parent or (not new_parent and self.below(child, parent)):
            with pytest.raises(ValueError):
                self.run(t, lambda: self.fr.set(child, parent, tf))
            return
        self.run(t, lambda: self.fr.set(child, parent, tf))
        if new_parent:
            self.model[parent] = ("world", np.eye(4))
            self.unconnected.add(parent)
        self.model[child] = (parent, tf)
        self.unconnected.discard(child)

    @rule(c=picks, p=picks, t=threads)
    def set_parent_directly(self, c, p, t):
        child, parent = self.name(c), self.name(p)
        if child == "world" or self.below(child, parent):
            return
        cs, pcs = self.fr[child], self.fr[parent]
        self.run(t, lambda: cs.set_parent(pcs))
        self.model[child] = (parent, self.model[child][1])

    @rule(c=picks, seed=seeds, t=threads)
    def move(self, c, seed, t):
        name = self.name(c)
        if name == "world":
            return
        tf = transforms.from_rotvec(np.random.default_rng(seed).normal(size=3), [1.0, 0.0, 0.0])
        cs = self.fr[name]
        self.run(t, lambda: setattr(cs, "tf", tf))
        self.model[name] = (self.model[name][0], tf)

    @rule(c=picks, t=threads)
    def remove(self, c, t):
        name = self.name(c)
        kids = [n for n, (p, _) in self.model.items() if p == name]
        if name == "world" or kids:
            with pytest.raises(ValueError):
                self.run(t, lambda: self.fr.remove(name))
            return
        self.run(t, lambda: self.fr.remove(name))
        del self.model[name]
        self.unconnected.discard(name)

    @precondition(lambda self: len(self.model) < 60)
    @rule()
    def pickle_round_trip(self):
        self.fr = pickle.loads(pickle.dumps(self.fr))

    @rule(picked=st.lists(picks, max_size=4), t=threads)
    def selected_poses(self, picked, t):
        names = [self.name(i) for i in picked]
        got = self.run(t, lambda: self.fr.poses(names=names))
        for k, name in enumerate(names):
            np.testing.assert_allclose(got[k], world(self.model, name), atol=1e-9)

    @invariant()
    def registry_matches_model(self):
        fr, model = self.fr, self.model
        names = fr.names
        assert len(fr) == len(names) == len(model)
        assert set(names) == set(model)
        where = {n: k for k, n in enumerate(names)}
        poses = fr.poses()
        assert str(fr).count("\n") == len(names) - 1
        for name in names:
            parent = model[name][0]
            assert fr.parent_of(name) == parent
            if parent is not None:
                assert where[parent] < where[name]          # parents first
            assert fr.is_connected(name) == (name not in self.unconnected)
            kids = [n for n in names if model[n][0] == name]
            assert fr.children_of(name) == kids
            np.testing.assert_allclose(poses[where[name]], world(model, name), atol=1e-9)


def test_registry_matches_model():
    # NINPOS_STATEFUL_EXAMPLES: fewer examples under valgrind.
    Registry.TestCase.settings = settings(
        max_examples=int(os.environ.get("NINPOS_STATEFUL_EXAMPLES", "25")),
        stateful_step_count=30, deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    Registry.TestCase("runTest").runTest()
