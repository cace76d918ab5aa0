"""Model-based stateful test of histories and stamped walks.

A hypothesis ``RuleBasedStateMachine`` drives ``set_tf`` (in and out of
order, replacing, too old), ``cache_time``, ``clear_history``,
``set_parent``, ``lock``/``unlock`` and present-time moves on a small Rigid3
tree, and checks after every step each node's ``history()`` and ``tf``, and
stamped look-ups (``tf_at``, ``mapCS(stamp=)``, ``"latest"``) against a
plain model: a dict of samples per node, pruned as tf2 does, interpolated
with SciPy's ``Slerp`` and a linear translation, and composed with NumPy.
Locks must change no stamped answer.
"""

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule
from scipy.spatial.transform import Rotation, Slerp

import ninpos
from ninpos import WCS, Coordsys, mapCS

N_NODES = 5
stamps = st.integers(min_value=0, max_value=8).map(lambda k: k * 0.5)
seeds = st.integers(min_value=0, max_value=2**32 - 1)
nodes = st.integers(min_value=0, max_value=N_NODES - 1)


def rigid(seed):
    rng = np.random.default_rng(seed)
    m = np.eye(4)
    m[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    m[:3, 3] = rng.normal(size=3)
    return m


class ModelNode:
    def __init__(self, tf):
        self.tf = tf
        self.samples = {}           # stamp -> tf
        self.cache_time = 10.0
        self.parent = None          # index, None: the world

    def record(self, t, tf):
        if self.samples:
            newest = max(self.samples)
            if newest - t > self.cache_time:
                return False
        self.samples[t] = tf
        newest = max(self.samples)
        if t == newest:
            self.tf = tf
        for s in list(self.samples):
            if newest - s > self.cache_time:
                del self.samples[s]
        return True

    def at(self, t):
        """The local transform at t, or None (no data)."""
        if not self.samples:
            return self.tf
        ks = sorted(self.samples)
        if t < ks[0] or t > ks[-1]:
            return None
        if t in self.samples:
            return self.samples[t]
        k = np.searchsorted(ks, t) - 1
        a, b = self.samples[ks[k]], self.samples[ks[k + 1]]
        u = (t - ks[k]) / (ks[k + 1] - ks[k])
        out = np.eye(4)
        out[:3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix(
            [a[:3, :3], b[:3, :3]]))([u]).as_matrix()[0]
        out[:3, 3] = (1 - u) * a[:3, 3] + u * b[:3, 3]
        return out


class TimeTree(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.model = [ModelNode(rigid(k)) for k in range(N_NODES)]
        self.cs = [Coordsys(WCS, m.tf, name=f"n{k}") for k, m in enumerate(self.model)]

    # -- helpers -------------------------------------------------------------------------

    def chain(self, k):
        out = []
        while k is not None:
            out.append(k)
            k = self.model[k].parent
        return out

    def world_at(self, k, t):
        m = np.eye(4)
        for j in self.chain(k):
            local = self.model[j].at(t)
            if local is None:
                return None
            m = local @ m
        return m

    def path(self, a, b):
        ca, cb = self.chain(a), self.chain(b)
        common = set(ca) & set(cb)
        return [j for j in ca if j not in common] + [j for j in cb if j not in common]

    # -- rules ---------------------------------------------------------------------------

    @rule(k=nodes, t=stamps, seed=seeds)
    def set_tf(self, k, t, seed):
        tf = rigid(seed)
        assert self.cs[k].set_tf(tf, stamp=t) == self.model[k].record(t, tf)

    @rule(k=nodes, ts=st.lists(stamps, min_size=2, max_size=5), seed=seeds)
    def set_tf_burst(self, k, ts, seed):
        for j, t in enumerate(ts):
            self.set_tf(k, t, seed + j)

    @rule(k=nodes, t=st.sampled_from([0.0, 0.5, 2.0, 10.0, float("inf")]))
    def cache_time(self, k, t):
        self.cs[k].cache_time = t
        m = self.model[k]
        m.cache_time = t
        if m.samples:
            newest = max(m.samples)
            for s in list(m.samples):
                if newest - s > t:
                    del m.samples[s]

    @rule(k=nodes)
    def clear_history(self, k):
        self.cs[k].clear_history()
        self.model[k].samples.clear()

    @rule(k=nodes, seed=seeds)
    def move(self, k, seed):
        tf = rigid(seed)
        self.cs[k].tf = tf
        self.model[k].tf = tf

    @rule(k=nodes, p=st.one_of(st.none(), nodes))
    def set_parent(self, k, p):
        if p is not None and k in self.chain(p):
            return      # a cycle: refused (tested elsewhere)
        self.cs[k].set_parent(WCS if p is None else self.cs[p])
        self.model[k].parent = p

    @rule(k=nodes)
    def lock(self, k):
        self.cs[k].lock()

    @rule(k=nodes)
    def unlock(self, k):
        self.cs[k].unlock()

    # -- checks --------------------------------------------------------------------------

    @invariant()
    def histories_match(self):
        for cs, m in zip(self.cs, self.model, strict=True):
            got_s, got_tf = cs.history()
            want_s = sorted(m.samples)
            np.testing.assert_array_equal(got_s, want_s)
            for s, tf in zip(want_s, got_tf, strict=True):
                np.testing.assert_array_equal(tf, m.samples[s])
            np.testing.assert_array_equal(cs.tf, m.tf)
            assert cs.cache_time == m.cache_time

    @rule(a=nodes, b=st.one_of(st.none(), nodes), t=stamps.map(lambda s: s + 0.2))
    def stamped_lookup(self, a, b, t):
        for k in (a,) if b is None else (a, b):
            want = self.model[k].at(t)
            if want is None:
                try:
                    self.cs[k].tf_at(t)
                except ninpos.ExtrapolationError:
                    pass
                else:
                    raise AssertionError("tf_at should have raised")
            else:
                np.testing.assert_allclose(self.cs[k].tf_at(t), want, atol=1e-9)
        dst = WCS if b is None else self.cs[b]
        path = self.path(a, b) if b is not None else self.chain(a)
        missing = any(self.model[j].at(t) is None for j in path)
        try:
            got = mapCS(self.cs[a], dst, stamp=t).tf
        except ninpos.ExtrapolationError:
            assert missing
            return
        assert not missing
        wa = self.world_at(a, t)
        wb = np.eye(4) if b is None else self.world_at(b, t)
        if wa is not None and wb is not None:
            np.testing.assert_allclose(got, np.linalg.inv(wb) @ wa, atol=1e-7)

    @rule(a=nodes, b=nodes)
    def latest(self, a, b):
        path = self.path(a, b)
        held = [self.model[j] for j in path if self.model[j].samples]
        try:
            t = mapCS(self.cs[a], self.cs[b], stamp="latest")
        except ninpos.ExtrapolationError:
            assert held and min(max(m.samples) for m in held) < max(min(m.samples)
                                                                   for m in held)
            return
        if not held:
            assert t.stamp is None
        else:
            assert t.stamp == min(max(m.samples) for m in held)


TimeTree.TestCase.settings = settings(max_examples=60, stateful_step_count=40,
                                      deadline=None,
                                      suppress_health_check=[HealthCheck.too_slow])
test_time_tree = TimeTree.TestCase
