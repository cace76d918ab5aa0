# cython: language_level=3
"""Node storage, the walks to the world and to a common ancestor, re-parenting.

Status codes (``POS_OK``, ``POS_ERR_HOP_LIMIT``, ...) come from ``_kernels``;
functions that can fail with a Python exception are ``except -1``.

Two counters order all mutations:

* the *epoch* counts every mutation of every node (move, re-parent, lock,
  unlock); a node's ``version`` is the epoch of its last mutation;
* the *topology epoch* counts re-parentings only; a node's cached ``depth``
  is valid while its ``depth_stamp`` equals it.
"""

cimport cython
from cpython.mem cimport PyMem_RawFree, PyMem_RawMalloc
from cpython.ref cimport Py_REFCNT
from libc.stdint cimport uint64_t
from libc.string cimport memcpy

from ninpos._kernels cimport (
    POS_ERR_HOP_LIMIT,
    POS_ERR_NOMEM,
    POS_ERR_SINGULAR,
    POS_OK,
    pos_acc,
    pos_acc_lmul,
    pos_acc_load,
    pos_acc_store,
    tf_compose,
    tf_copy,
    tf_identity,
    tf_invert,
)

cdef uint64_t _epoch = 0
cdef uint64_t _topology = 1     # node depth_stamps start at 0: never valid


cdef uint64_t pos_epoch() noexcept nogil:
    return _epoch


cdef void node_touch(pos_node* n) noexcept nogil:
    global _epoch
    _epoch += 1
    n.version = _epoch


@cython.final
@cython.no_gc
cdef class Node:
    # ``no_gc``: a node refers only to its parent node (the tree is acyclic,
    # enforced by node_set_parent) and to a str name, so it cannot be part of
    # a reference cycle and needs no GC header (16 bytes a node).

    def __cinit__(self):
        tf_identity(self.c.local)
        self.c.cache = NULL
        self.c.parent = NULL
        self.c.depth_stamp = 0
        self.c.depth = 0
        self.c.locked = 0
        self.c.kind = 0
        node_touch(&self.c)

    def __reduce__(self):
        # A node pickles without its parent: Coordsys.__reduce__ sends the
        # whole chain as a flat list and links it again (no recursion).  The
        # lock and its cache are kept: the unpickled tree answers the same.
        cache = _tf_bytes(self.c.cache) if self.c.locked else None
        return (_restore_node, (self.c.kind, _tf_bytes(self.c.local), self.name, cache))

    def __dealloc__(self):
        PyMem_RawFree(self.c.cache)
        self.c.cache = NULL
        # Freeing a long chain whose nodes own their parents would recurse once
        # per node (C stack overflow at ~1e5 nodes).  Instead, while this node
        # holds the last reference to its parent, detach the grandparent first,
        # so each parent is freed with no parent of its own: a loop, not a
        # recursion.
        cdef Node p = self.parent
        self.parent = None
        cdef Node up
        while p is not None and Py_REFCNT(p) == 1:
            up = p.parent
            p.parent = None
            p.c.parent = NULL
            p = up          # frees the old p, which now has no parent
            up = None       # ``up`` must not hold a second reference to ``p``


cdef Py_ssize_t node_depth(pos_node* n) noexcept nogil:
    """Number of nodes from ``n`` up to the world (0 for the world).

    Cached per node until the next re-parenting anywhere: the first call after
    one climbs to the nearest node with a valid cache and fills the path.
    """
    cdef pos_node* p = n
    cdef Py_ssize_t count = 0, d
    while p != NULL and p.depth_stamp != _topology:
        count += 1
        p = p.parent
    if count == 0:
        return n.depth if n != NULL else 0
    d = count + (p.depth if p != NULL else 0)
    p = n
    while count > 0:
        p.depth = d
        p.depth_stamp = _topology
        d -= 1
        count -= 1
        p = p.parent
    return n.depth


cdef int node_walk_to(const pos_node* n, const pos_node* stop, long hop_limit,
                      double* out, bint* in_world) noexcept nogil:
    """``out`` = transform from ``n`` to its ancestor ``stop`` (NULL: the world).

    Each node whose local transform is multiplied in is one hop; a walk that
    would need more than ``hop_limit`` hops returns ``POS_ERR_HOP_LIMIT``.  A
    locked node ends the walk at its cached world transform; ``in_world`` then
    says that ``out`` maps to the world rather than to ``stop``.  ``out`` is
    unchanged after an error.
    """
    cdef long hops
    # The accumulator lives in registers (``pos_acc``), never in memory that
    # might alias a node: each hop costs the latency of one 3x4 product.
    cdef pos_acc acc
    in_world[0] = stop == NULL
    if n == stop:
        tf_identity(out)
        return POS_OK
    # The first step copies instead of composing with the identity.
    if n.locked:
        tf_copy(out, n.cache)
        in_world[0] = True
        return POS_OK
    if hop_limit < 1:
        return POS_ERR_HOP_LIMIT
    pos_acc_load(&acc, n.local)
    hops = 1
    n = n.parent
    while n != stop:
        if n.locked:
            pos_acc_lmul(&acc, n.cache)
            in_world[0] = True
            break
        if hops >= hop_limit:
            return POS_ERR_HOP_LIMIT
        hops += 1
        pos_acc_lmul(&acc, n.local)
        n = n.parent
    pos_acc_store(out, &acc)
    return POS_OK


cdef int node_walk(const pos_node* n, long hop_limit, double* out) noexcept nogil:
    """``out`` = transform from ``n`` to the world (NULL ``n``: identity)."""
    cdef bint in_world
    return node_walk_to(n, NULL, hop_limit, out, &in_world)


cdef struct _side:
    # One side of node_map's walk: ``acc`` maps the start node to ``at`` (or,
    # once ``in_world``, to the world: a locked node ended it).
    pos_acc acc
    long hops
    bint in_world


cdef inline int _climb(_side* s, const pos_node* n, long hop_limit) noexcept nogil:
    """Multiply ``n``'s local transform (or its cache, if locked) into ``s``."""
    if s.in_world:
        return POS_OK
    if n.locked:
        pos_acc_lmul(&s.acc, n.cache)
        s.in_world = True
        return POS_OK
    if s.hops >= hop_limit:
        return POS_ERR_HOP_LIMIT
    s.hops += 1
    pos_acc_lmul(&s.acc, n.local)
    return POS_OK


cdef int node_map(pos_node* src, pos_node* dst, int kind, long hop_limit,
                  double* out) noexcept nogil:
    """``out`` = transform from ``src`` to ``dst``, through their lowest common
    ancestor only (less work and less rounding than through the world).

    One pass: the deeper side climbs to the other's depth, then both climb
    together until they meet at the ancestor, each multiplying in what it
    passes (two independent chains of products, which the CPU overlaps).
    Each side counts its own hops up to the ancestor, or to a locked node
    below it, which ends that side at its cached world transform; when only
    one side ended in the world, the ancestor's own walk to the world (with
    the same limit) joins them.  ``out`` is unchanged after an error.
    """
    cdef _side a, b
    cdef double up[16]
    cdef double ma[16]
    cdef double mb[16]
    cdef bint up_world
    cdef int rc = POS_OK
    cdef Py_ssize_t da = node_depth(src), db = node_depth(dst)
    tf_identity(up)
    pos_acc_load(&a.acc, up)
    pos_acc_load(&b.acc, up)
    a.hops = b.hops = 0
    a.in_world = b.in_world = False
    while da > db:
        rc = _climb(&a, src, hop_limit)
        if rc != POS_OK:
            return rc
        src = src.parent
        da -= 1
    while db > da:
        rc = _climb(&b, dst, hop_limit)
        if rc != POS_OK:
            return rc
        dst = dst.parent
        db -= 1
    while src != dst:
        rc = _climb(&a, src, hop_limit)
        if rc == POS_OK:
            rc = _climb(&b, dst, hop_limit)
        if rc != POS_OK:
            return rc
        src = src.parent
        dst = dst.parent
    if src == NULL:  # the common ancestor is the world
        a.in_world = b.in_world = True
    if a.in_world != b.in_world:
        rc = node_walk_to(src, NULL, hop_limit, up, &up_world)
        if rc != POS_OK:
            return rc
        if a.in_world:
            pos_acc_lmul(&b.acc, up)
        else:
            pos_acc_lmul(&a.acc, up)
    pos_acc_store(ma, &a.acc)
    pos_acc_store(mb, &b.acc)
    # src -> dst = (dst -> common)^-1 @ (src -> common)
    rc = tf_invert(mb, mb, kind)
    if rc != POS_OK:
        return rc
    tf_compose(out, mb, ma)
    return POS_OK


cdef void node_attach(Node n, Node parent) noexcept:
    """Set the parent of ``n`` with no cycle check (the caller guarantees the
    tree stays acyclic: ``n`` is new, or the check was made)."""
    global _topology
    n.parent = parent
    n.c.parent = &parent.c if parent is not None else NULL
    # Valid depth caches are closed under "ancestor of": if n's is invalid, so
    # are its descendants', and nothing needs invalidating.
    if n.c.depth_stamp == _topology:
        _topology += 1
    n.c.depth_stamp = 0
    node_touch(&n.c)


cdef Node node_new(Node parent, int kind, const double* local, object name):
    cdef Node n = Node.__new__(Node)
    tf_copy(n.c.local, local)
    n.c.kind = kind
    n.name = name
    n.parent = parent
    n.c.parent = &parent.c if parent is not None else NULL
    return n


cdef Node node_clone(Node src):
    """A new, unlocked node with the parent, local transform and name of ``src``."""
    return node_new(src.parent, src.c.kind, src.c.local, src.name)


cdef int node_set_local(Node n, const double* local) except -1:
    tf_copy(n.c.local, local)
    node_touch(&n.c)
    return 0


cdef int node_set_parent(Node n, Node parent, bint keep_world) except -1:
    """Re-parent ``n`` under ``parent`` (None: the world).

    Raises ``TypeError`` across traits and ``ValueError`` for a cycle or, with
    ``keep_world``, a singular parent pose; ``n`` is unchanged on error.
    """
    cdef const pos_node* p
    cdef double w_self[16]
    cdef double w_parent[16]
    cdef int rc = POS_OK
    if parent is not None:
        if parent.c.kind != n.c.kind:
            raise TypeError("cannot re-parent across traits")
        p = &parent.c
        while p != NULL:
            if p == &n.c:
                raise ValueError(
                    "set_parent would make a cycle: the new parent is the node itself "
                    "or one of its descendants")
            p = p.parent
    if keep_world:
        # No hop limit: the tree is acyclic, so these walks end.
        rc = node_walk(&n.c, 1 << 62, w_self)
        if rc == POS_OK and parent is not None:
            rc = node_walk(&parent.c, 1 << 62, w_parent)
            if rc == POS_OK:
                rc = tf_invert(w_parent, w_parent, n.c.kind)
            if rc == POS_OK:
                tf_compose(w_self, w_parent, w_self)
        if rc == POS_ERR_SINGULAR:
            raise ValueError("keep_world=True needs an invertible world pose of the new parent")
        if rc != POS_OK:    # never leave ``w_self`` unset in the node
            raise RuntimeError(f"set_parent(keep_world=True): walk failed with status {rc}")
        tf_copy(n.c.local, w_self)
    node_attach(n, parent)
    return 0


cdef int node_lock(pos_node* n, long hop_limit) noexcept nogil:
    """Cache the walk to the world; a locked node keeps its cache."""
    cdef double w[16]
    cdef int rc
    if n.locked:
        return POS_OK
    rc = node_walk(n, hop_limit, w)
    if rc != POS_OK:
        return rc
    if n.cache == NULL:
        n.cache = <double*>PyMem_RawMalloc(16 * sizeof(double))
        if n.cache == NULL:
            return POS_ERR_NOMEM
    tf_copy(n.cache, w)
    n.locked = 1
    node_touch(n)
    return POS_OK


cdef void node_unlock(pos_node* n) noexcept nogil:
    if n.locked:
        n.locked = 0
        node_touch(n)


cdef bytes _tf_bytes(const double* m):
    return (<const char*>m)[:16 * sizeof(double)]


def _restore_node(int kind, bytes local, name, cache):
    if kind < 0 or kind > 3 or len(local) != 16 * sizeof(double):
        raise ValueError("corrupt pickled ninpos node")
    if name is not None and not isinstance(name, str):
        raise TypeError("corrupt pickled ninpos node: name is not a str")
    if cache is not None and (not isinstance(cache, bytes) or len(cache) != len(local)):
        raise ValueError("corrupt pickled ninpos node: bad lock cache")
    cdef Node n = node_new(None, kind, <const double*><const char*>local, name)
    if cache is not None:
        n.c.cache = <double*>PyMem_RawMalloc(16 * sizeof(double))
        if n.c.cache == NULL:
            raise MemoryError()
        memcpy(n.c.cache, <const char*><bytes>cache, 16 * sizeof(double))
        n.c.locked = 1
    return n
