"""Model-based stateful testing of coordinate-system trees.

A hypothesis ``RuleBasedStateMachine`` drives every mutating call of the
public API (create under every traits, move, re-parent with and without
``keep_world``, attempted cycles, copies, deep copies, linked copies, lock,
unlock, ``with``, values, deleting handles, pickling) and after every step
compares every handle's world transform, ``tf_from_WCS``, local ``tf``,
``depth``, lock flag, values and ``mapCS`` between handles with the pure-NumPy
model in ``frame_model``.

Rules for ``CoordCloud`` and ``Bridge`` follow docs/design.md ("The model",
"Bridges: when they recompute").

The default suite runs a few hundred steps; ``python -m pytest -m slow`` runs
the long job.
"""

import copy
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    invariant,
    precondition,
    rule,
)

import ninpos
from ninpos import WCS, Coordsys, CoordValue, mapCS, traits

from frame_model import KINDS, Model, close, embed, embed_q
from helpers import random_tf

MAX_HANDLES = 24

#: Steps taken by every machine run in this process (reported by the slow job).
STEPS = {"steps": 0, "checks": 0}

seeds = st.integers(min_value=0, max_value=2**32 - 1)
picks = st.integers(min_value=0, max_value=10**6)


class FrameTree(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.model = Model()
        self.handles = []   # [(Coordsys, node id)]
        self.values = []    # [(CoordValue, node id, q3, vector)]
        self.clouds = []    # [(CoordCloud, node id, (N, 3) array)]
        self.bridges = []   # [(Bridge, src id, dst id)]

    # -- helpers ---------------------------------------------------------------------

    def pick(self, i):
        return self.handles[i % len(self.handles)]

    def snapshot(self):
        """Everything observable, to prove a rejected call changed nothing."""
        return [(cs.tf.copy(), cs.tf_to_WCS().copy(), cs.locked, cs.depth,
                 cs.parent.tf_to_WCS().copy()) for cs, _ in self.handles]

    def assert_unchanged(self, before):
        after = self.snapshot()
        for (a, b) in zip(before, after, strict=True):
            for x, y in zip(a, b, strict=True):
                assert np.array_equal(x, y)

    def kind_of(self, cs):
        return cs.traits.name

    # -- rules -----------------------------------------------------------------------

    @precondition(lambda self: len(self.handles) < MAX_HANDLES)
    @rule(kind=st.sampled_from(KINDS), parent=picks, under_world=st.booleans(), seed=seeds,
          named=st.booleans())
    def create(self, kind, parent, under_world, seed, named):
        rng = np.random.default_rng(seed)
        tf = random_tf(kind, rng)
        tr = getattr(traits, kind)
        name = f"n{seed}" if named else None
        same = [h for h in self.handles if self.kind_of(h[0]) == kind]
        if under_world or not same:
            cs = Coordsys(WCS, tf, traits=tr, name=name)
            pid = None
        else:
            pcs, pid = same[parent % len(same)]
            cs = Coordsys(pcs, tf, name=name)
        nid = self.model.new(kind, embed(kind, tf), pid)
        self.handles.append((cs, nid))
        assert cs.name == name

    @precondition(lambda self: self.handles)
    @rule(i=picks, seed=seeds)
    def move(self, i, seed):
        cs, nid = self.pick(i)
        tf = random_tf(self.kind_of(cs), np.random.default_rng(seed))
        cs.tf = tf
        self.model.local[nid] = embed(self.kind_of(cs), tf)

    @precondition(lambda self: self.handles)
    @rule(i=picks, j=picks, to_world=st.booleans(), keep_world=st.booleans())
    def set_parent(self, i, j, to_world, keep_world):
        cs, nid = self.pick(i)
        pcs, pid = (WCS, None) if to_world else self.pick(j)
        if pcs is not WCS and self.kind_of(pcs) != self.kind_of(cs):
            before = self.snapshot()
            with pytest.raises(TypeError, match="cannot re-parent: mismatched traits"):
                cs.set_parent(pcs, keep_world=keep_world)
            self.assert_unchanged(before)
            return
        if pid is not None and nid in self.model.ancestors(pid):
            before = self.snapshot()
            with pytest.raises(ValueError, match="cycle"):
                cs.set_parent(pcs, keep_world=keep_world)
            self.assert_unchanged(before)
            return
        cs.set_parent(pcs, keep_world=keep_world)
        self.model.set_parent(nid, pid, keep_world)

    @precondition(lambda self: self.handles)
    @rule(i=picks, j=picks, keep_world=st.booleans())
    def try_cycle(self, i, j, keep_world):
        """Re-parent a node under itself or one of its descendants: refused."""
        cs, nid = self.pick(i)
        below = [h for h in self.handles if nid in self.model.ancestors(h[1])]
        pcs, _ = below[j % len(below)]     # never empty: cs itself is there
        before = self.snapshot()
        with pytest.raises(ValueError, match="cycle"):
            cs.set_parent(pcs, keep_world=keep_world)
        self.assert_unchanged(before)

    @precondition(lambda self: self.handles and len(self.handles) < MAX_HANDLES)
    @rule(i=picks, how=st.sampled_from(["ctor", "copy", "deepcopy", "linked"]))
    def duplicate(self, i, how):
        cs, nid = self.pick(i)
        if how == "linked":
            other = cs.linked_copy()
            assert other == cs and hash(other) == hash(cs)
            self.handles.append((other, nid))
            return
        if how == "deepcopy":
            other = copy.deepcopy(cs)
            new = self.model.deep_clone(nid)
        else:
            other = Coordsys(cs) if how == "ctor" else copy.copy(cs)
            new = self.model.clone(nid)
            assert other.parent == cs.parent
        assert other != cs
        assert not other.locked
        assert other.name == cs.name
        self.handles.append((other, new))

    @precondition(lambda self: self.handles and len(self.handles) < MAX_HANDLES)
    @rule(i=picks, with_linked=st.booleans())
    def pickle_roundtrip(self, i, with_linked):
        cs, nid = self.pick(i)
        if with_linked:
            a, b = pickle.loads(pickle.dumps([cs, cs.linked_copy()]))
            assert a == b
        else:
            a = pickle.loads(pickle.dumps(cs))
        assert a != cs
        assert a.locked == cs.locked
        self.handles.append((a, self.model.pickle_clone(nid)))

    @precondition(lambda self: self.handles)
    @rule(i=picks)
    def lock(self, i):
        cs, nid = self.pick(i)
        cs.lock()
        self.model.lock(nid)
        assert cs.locked

    @precondition(lambda self: self.handles)
    @rule(i=picks)
    def unlock(self, i):
        cs, nid = self.pick(i)
        cs.unlock()
        self.model.unlock(nid)
        assert not cs.locked

    @precondition(lambda self: self.handles)
    @rule(i=picks, j=picks, seed=seeds, nested=st.booleans())
    def with_block(self, i, j, seed, nested):
        """``with cs:`` locks, a move inside does not change what cs answers,
        exit restores the lock state found."""
        cs, nid = self.pick(i)
        was = nid in self.model.cache
        with cs:
            self.model.lock(nid)
            assert cs.locked
            other, oid = self.pick(j)
            tf = random_tf(self.kind_of(other), np.random.default_rng(seed))
            other.tf = tf
            self.model.local[oid] = embed(self.kind_of(other), tf)
            if nested:
                with cs:
                    self.check_all()
                assert cs.locked
            self.check_all()
        if not was:
            self.model.unlock(nid)
        assert cs.locked == was

    @precondition(lambda self: self.handles)
    @rule(i=picks)
    def delete_handle(self, i):
        """Dropping a handle frees nothing still reachable (children, values)."""
        del self.handles[i % len(self.handles)]

    @precondition(lambda self: self.handles and len(self.values) < 12)
    @rule(i=picks, seed=seeds, vector=st.booleans(), zero=st.booleans())
    def value(self, i, seed, vector, zero):
        cs, nid = self.pick(i)
        kind = self.kind_of(cs)
        d = cs.traits.quantity_shape[0]
        q = None if zero else np.random.default_rng(seed).uniform(-5, 5, d)
        v = CoordValue(cs, q, vector=vector)
        assert v.cs == cs
        self.values.append((v, nid, embed_q(kind, q if q is not None else np.zeros(d)),
                            vector))

    @precondition(lambda self: self.handles and len(self.clouds) < 6)
    @rule(i=picks, seed=seeds, n=st.integers(0, 20), f32=st.booleans())
    def cloud(self, i, seed, n, f32):
        cs, nid = self.pick(i)
        d = cs.traits.quantity_shape[0]
        arr = np.random.default_rng(seed).uniform(-5, 5, (n, d))
        if f32:
            arr = arr.astype(np.float32)
        c = ninpos.CoordCloud(cs, arr)
        pts = np.array([embed_q(self.kind_of(cs), p) for p in arr.astype(float)]).reshape(n, 3)
        self.clouds.append((c, nid, pts))

    @precondition(lambda self: self.handles and len(self.bridges) < 8)
    @rule(i=picks, j=picks)
    def bridge(self, i, j):
        a, aid = self.pick(i)
        same = [h for h in self.handles if self.kind_of(h[0]) == self.kind_of(a)]
        b, bid = same[j % len(same)]
        self.bridges.append((ninpos.Bridge(a, b), aid, bid))

    # -- the oracle ------------------------------------------------------------------

    def check_all(self):
        m = self.model
        for cs, nid in self.handles:
            kind = self.kind_of(cs)
            w = m.world(nid)
            got = embed(kind, cs.tf_to_WCS())
            assert close(got, w), (kind, got, w)
            assert close(embed(kind, cs.tf_from_WCS()), np.linalg.inv(w))
            assert close(embed(kind, cs.tf), m.local[nid])
            assert cs.locked == (nid in m.cache)
            assert cs.depth == m.depth(nid)
            p = cs.parent
            assert p.is_wcs == (m.parent[nid] is None)
            assert close(embed(kind, p.tf_to_WCS()), m.world(m.parent[nid]))
        # mapCS between handles of one traits (and to the world).
        for k, (a, aid) in enumerate(self.handles):
            for b, bid in self.handles[k:k + 4]:
                if self.kind_of(a) != self.kind_of(b):
                    with pytest.raises(TypeError, match="traits"):
                        mapCS(a, b)
                    continue
                t = mapCS(a, b)
                assert t.src == a and t.dst == b
                assert close(embed(self.kind_of(a), t.tf), m.map(aid, bid)), (
                    t.tf, m.map(aid, bid))
            assert close(embed(self.kind_of(a), mapCS(a, WCS).tf), m.world(aid))
        for v, nid, q, vector in self.values:
            w = m.world(nid)
            want = w[:3, :3] @ q + (0.0 if vector else w[:3, 3])
            got = embed_q(self.kind_of(v.cs), v.q_in(WCS))
            assert close(got, want), (got, want)
        for c, nid, pts in self.clouds:
            w = m.world(nid)
            got = np.asarray(c.array_in(WCS), dtype=float)
            want = pts @ w[:3, :3].T + w[:3, 3]
            if self.kind_of(c.cs) == "Rigid2":
                want = want[:, :2]
            tol = 1e-5 if c.array.dtype == np.float32 else 1e-8
            assert close(got, want, tol), (got, want)
        for br, aid, bid in self.bridges:
            # A live mapping: never stale after moves, re-parents, locks.
            assert close(embed(self.kind_of(br.src), br.tf), m.map(aid, bid))
        STEPS["checks"] += 1

    @invariant()
    def everything_matches_the_model(self):
        STEPS["steps"] += 1
        self.check_all()


def run_machine(max_examples, steps):
    s = settings(max_examples=max_examples, stateful_step_count=steps, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    FrameTree.TestCase.settings = s
    FrameTree.TestCase("runTest").runTest()


def test_frame_tree_matches_model():
    """A few hundred steps in the default suite."""
    run_machine(max_examples=30, steps=25)


@pytest.mark.slow
def test_frame_tree_matches_model_long():
    """The long job: ``python -m pytest -m slow``."""
    STEPS["steps"] = 0
    run_machine(max_examples=3000, steps=80)
    print(f"\nstateful: {STEPS['steps']} states checked against the model")
