"""An independent, pure-NumPy model of a tree of coordinate systems.

Used by the stateful, thread and deep tests as the oracle: it knows nothing of
ninpos beyond the semantics of docs/design.md, "The convention" (local
transform = pose of the node in its parent, ``world(child) = world(parent) @
local(child)``, a locked node answers its cached world transform until
unlocked, ``map(a, b) = world(b)^-1 @ world(a)``).  Transforms are 4x4 float64
arrays; the traits' raw forms are embedded here with plain NumPy, not with
ninpos.
"""

import numpy as np

KINDS = ("Rigid3", "Affine3", "Offset3", "Rigid2")


def embed(kind, tf):
    """A traits' tf_data_type as a 4x4 homogeneous matrix."""
    tf = np.asarray(tf, dtype=float)
    m = np.eye(4)
    if kind == "Offset3":
        m[:3, 3] = tf
    elif kind == "Rigid2":
        m[:2, :2] = tf[:2, :2]
        m[:2, 3] = tf[:2, 2]
    else:
        m[:] = tf
    return m


def embed_q(kind, q):
    q = np.asarray(q, dtype=float)
    return np.array([q[0], q[1], 0.0]) if kind == "Rigid2" else q.copy()


class Model:
    """Nodes by integer id: kind, local 4x4, parent id (None: the world), lock cache."""

    def __init__(self):
        self.kind = {}
        self.local = {}
        self.parent = {}
        self.cache = {}     # id -> 4x4 while locked
        self._next = 0

    def new(self, kind, local, parent):
        nid = self._next
        self._next += 1
        self.kind[nid] = kind
        self.local[nid] = np.array(local, dtype=float)
        self.parent[nid] = parent
        return nid

    def world(self, nid):
        """Lock-aware transform from ``nid`` (None: the world) to the world."""
        acc = np.eye(4)
        while nid is not None:
            if nid in self.cache:
                return self.cache[nid] @ acc
            acc = self.local[nid] @ acc
            nid = self.parent[nid]
        return acc

    def map(self, a, b):
        return np.linalg.inv(self.world(b)) @ self.world(a)

    def depth(self, nid):
        d = 0
        while nid is not None:
            d += 1
            nid = self.parent[nid]
        return d

    def ancestors(self, nid):
        """``nid`` and every node above it."""
        out = []
        while nid is not None:
            out.append(nid)
            nid = self.parent[nid]
        return out

    def lock(self, nid):
        if nid is not None and nid not in self.cache:
            self.cache[nid] = self.world(nid)

    def unlock(self, nid):
        self.cache.pop(nid, None)

    def set_parent(self, nid, parent, keep_world):
        if keep_world:
            self.local[nid] = np.linalg.inv(self.world(parent)) @ self.world(nid)
        self.parent[nid] = parent

    def clone(self, nid):
        """Coordsys(cs) / copy.copy: same parent, local; unlocked."""
        return self.new(self.kind[nid], self.local[nid], self.parent[nid])

    def deep_clone(self, nid):
        """copy.deepcopy: the whole chain up to the world, unlocked."""
        chain = self.ancestors(nid)[::-1]
        parent = None
        for n in chain:
            parent = self.new(self.kind[n], self.local[n], parent)
        return parent

    def pickle_clone(self, nid):
        """pickle round trip: the whole chain, locks and caches kept."""
        chain = self.ancestors(nid)[::-1]
        parent = None
        for n in chain:
            parent = self.new(self.kind[n], self.local[n], parent)
            if n in self.cache:
                self.cache[parent] = self.cache[n].copy()
        return parent


def close(a, b, tol=1e-8):
    """Entry-wise closeness scaled to the magnitudes involved."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b))) if b.size else 1.0)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * scale))
