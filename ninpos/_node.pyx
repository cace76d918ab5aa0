# cython: language_level=3
"""Node storage, the walks to the world and to a common ancestor, re-parenting.

Status codes (``POS_OK``, ``POS_ERR_HOP_LIMIT``, ...) come from ``_kernels``;
functions that can fail with a Python exception are ``except -1``.

Two counters order all mutations:

* the *epoch* counts every mutation of every node (move, re-parent, lock,
  unlock); a node's ``version`` is the epoch of its last mutation;
* the *topology epoch* counts re-parentings only; a node's cached ``depth``
  is valid while its ``depth_stamp`` equals it.

SIMD dispatch: the walk loops exist twice, once portable (SSE2 pairs on
x86-64, scalars elsewhere) and once compiled for AVX (one 256-bit register a
row); which one runs is chosen once per walk from the level picked at import
(``pos_cpu_simd()``: the best the CPU supports, with GCC or Clang on x86; else
portable).  Both give the same bits.  The environment variable
``NINPOS_SIMD`` (``portable``, ``avx`` or ``auto``), read when the
module is imported, caps the level; a level above what the CPU has means the
best it has.  ``_set_simd(level)`` (private: tests, benchmarks) switches it at
run time and ``_get_simd()`` reports it.  The cloud kernels (``_cloud``)
follow the same level.
"""

cimport cython
from cpython.mem cimport PyMem_RawFree, PyMem_RawMalloc
from cpython.ref cimport Py_REFCNT
from libc.stdint cimport uint64_t
from libc.string cimport memcpy

from ninpos._kernels cimport (
    POS_AFFINE3,
    POS_ERR_EXTRAPOLATION,
    POS_ERR_HOP_LIMIT,
    POS_ERR_NOMEM,
    POS_ERR_SINGULAR,
    POS_OK,
    pos_cpu_simd,
    tf_check,
    tf_compose,
    tf_copy,
    tf_identity,
    tf_invert,
)
from ninpos.traits cimport check_same_traits

import os
import warnings

# The walk loops, in C (ninpos/src/pos_walk.h: one copy per SIMD level,
# returning POS_OK or POS_ERR_HOP_LIMIT); node_walk_to and node_map below
# dispatch to them.
cdef extern from "ninpos/src/pos_defaults.h":
    const long POS_NO_HOP_LIMIT

cdef extern from "ninpos/src/pos_walk.h":
    int pos_walk_to_base(const pos_node* n, const pos_node* stop, long hop_limit,
                         double* out, bint* in_world) noexcept nogil
    int pos_walk_to_avx(const pos_node* n, const pos_node* stop, long hop_limit,
                        double* out, bint* in_world) noexcept nogil
    int pos_map_climb_base(const pos_node* src, const pos_node* dst, Py_ssize_t da,
                           Py_ssize_t db, long hop_limit, double* ma, double* mb) noexcept nogil
    int pos_map_climb_avx(const pos_node* src, const pos_node* dst, Py_ssize_t da,
                          Py_ssize_t db, long hop_limit, double* ma, double* mb) noexcept nogil

_SIMD_NAMES = ("portable", "avx")
cdef int _cpu_simd = pos_cpu_simd()
cdef int _simd = _cpu_simd


cdef int pos_simd_level() noexcept nogil:
    return _simd


def _set_simd(level):
    """Choose the SIMD code path of the walks and clouds; return the previous one.

    ``level`` is ``"portable"`` (SSE2 or scalar: runs anywhere), ``"avx"``
    (256-bit walks and clouds) or ``"auto"`` (the best this CPU has).  A
    level above what the CPU (or this build) supports raises
    ``ValueError``.  For tests and measurements: every level gives the same
    walk results, bit for bit.
    """
    global _simd
    previous = _SIMD_NAMES[_simd]
    if level == "auto":
        _simd = _cpu_simd
        return previous
    if level not in _SIMD_NAMES:
        raise ValueError(f"SIMD level must be one of {_SIMD_NAMES + ('auto',)}, got {level!r}")
    cdef int want = _SIMD_NAMES.index(level)
    if want > _cpu_simd:
        raise ValueError(f"SIMD level {level!r} is not available: this CPU or build supports "
                         f"up to {_SIMD_NAMES[_cpu_simd]!r}")
    _simd = want
    return previous


def _get_simd():
    """The SIMD code path in use and the best one available, as names."""
    return _SIMD_NAMES[_simd], _SIMD_NAMES[_cpu_simd]


_env_simd = os.environ.get("NINPOS_SIMD", "")
if _env_simd:
    if _env_simd in _SIMD_NAMES and _SIMD_NAMES.index(_env_simd) > _cpu_simd:
        # An environment set for another machine: the best this one has.
        _simd = _cpu_simd
    else:
        try:
            _set_simd(_env_simd)
        except ValueError as exc:
            warnings.warn(f"NINPOS_SIMD ignored: {exc}", RuntimeWarning, stacklevel=1)

cdef uint64_t _epoch = 0
cdef uint64_t _topology = 1     # node depth_stamps start at 0: never valid
cdef uint64_t _reparents = 0    # every node_attach: a registry's cue to read parents again


cdef uint64_t node_reparents() noexcept nogil:
    return _reparents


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
        self.c.history = NULL
        node_touch(&self.c)

    def __reduce__(self):
        # A node pickles without its parent: Coordsys.__reduce__ sends the
        # whole chain as a flat list and links it again (no recursion).  The
        # lock and its cache are kept: the unpickled tree answers the same.
        # The history travels as (cache_time, stamps bytes, transforms bytes).
        cache = _tf_bytes(self.c.cache) if self.c.locked else None
        cdef pos_history* h = self.c.history
        hist = None
        if h != NULL:
            hist = (h.cache_time,
                    (<const char*>(h.stamps + h.start))[:h.n * sizeof(double)],
                    (<const char*>(h.tfs + 16 * h.start))[:h.n * 16 * sizeof(double)])
        return (_restore_node, (self.c.kind, _tf_bytes(self.c.local), self.name, cache, hist))

    def __dealloc__(self):
        PyMem_RawFree(self.c.cache)
        self.c.cache = NULL
        pos_history_free(self.c.history)
        self.c.history = NULL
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
    unchanged after an error.  (The loop is C in ``ninpos/src/pos_walk.h``, one
    copy per SIMD level; each hop costs the latency of one 3x4 product.)
    """
    if _simd >= 1:
        return pos_walk_to_avx(n, stop, hop_limit, out, in_world)
    return pos_walk_to_base(n, stop, hop_limit, out, in_world)


cdef int node_walk(const pos_node* n, long hop_limit, double* out) noexcept nogil:
    """``out`` = transform from ``n`` to the world (NULL ``n``: identity)."""
    cdef bint in_world
    return node_walk_to(n, NULL, hop_limit, out, &in_world)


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
    cdef double ma[16]
    cdef double mb[16]
    cdef int rc
    cdef Py_ssize_t da = node_depth(src), db = node_depth(dst)
    if kind != POS_AFFINE3:
        # Rigid kinds: the walk inverts and composes too, straight into out
        # (the same bits as the two steps below).
        if _simd >= 1:
            return pos_map_climb_avx(src, dst, da, db, hop_limit, out, NULL)
        return pos_map_climb_base(src, dst, da, db, hop_limit, out, NULL)
    if _simd >= 1:
        rc = pos_map_climb_avx(src, dst, da, db, hop_limit, ma, mb)
    else:
        rc = pos_map_climb_base(src, dst, da, db, hop_limit, ma, mb)
    if rc != POS_OK:
        return rc
    # src -> dst = (dst -> common)^-1 @ (src -> common)
    rc = tf_invert(mb, mb, kind)
    if rc != POS_OK:
        return rc
    tf_compose(out, mb, ma)
    return POS_OK


cdef void node_attach(Node n, Node parent) noexcept:
    """Set the parent of ``n`` with no cycle check (the caller guarantees the
    tree stays acyclic: ``n`` is new, or the check was made)."""
    global _topology, _reparents
    _reparents += 1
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
    """A new, unlocked node with the parent, local transform, name and
    history of ``src``."""
    cdef Node n = node_new(src.parent, src.c.kind, src.c.local, src.name)
    node_copy_history(n, src)
    return n


# -- histories ---------------------------------------------------------------------------

cdef pos_history* node_history(Node n) except NULL:
    """The history of ``n``, made (empty, default cache_time) on first use."""
    if n.c.history == NULL:
        n.c.history = pos_history_new(POS_HISTORY_DEFAULT_CACHE_TIME)
        if n.c.history == NULL:
            raise MemoryError()
    return n.c.history


cdef int node_copy_history(Node dst, Node src) except -1:
    """Give ``dst`` (a new node) a copy of the history of ``src``."""
    if src.c.history == NULL:
        return 0
    cdef pos_history* h = pos_history_copy(src.c.history)
    if h == NULL:
        raise MemoryError()
    pos_history_free(dst.c.history)
    dst.c.history = h
    return 0


cdef inline void _hop_of(pos_hop* hp, const pos_node* n) noexcept nogil:
    cdef const pos_history* h = n.history
    hp.local = <const double*>n.local
    hp.cursor = -1
    hp.span_k = -1
    if h == NULL or h.n == 0:
        hp.n = 0
        hp.stamps = NULL
        hp.tfs = NULL
        hp.keys = NULL
        return
    hp.n = h.n
    hp.stamps = h.stamps + h.start
    hp.tfs = h.tfs + 16 * h.start
    hp.keys = h.keys + POS_KEY_WIDTH * h.start
    hp.oldest = hp.stamps[0]
    hp.newest = hp.stamps[h.n - 1]


cdef int node_path(const pos_node* src, const pos_node* dst, long hop_limit, pos_hop* buf,
                   Py_ssize_t bufn, pos_hop** hops, Py_ssize_t* na,
                   Py_ssize_t* nb) noexcept nogil:
    """The path of a stamped walk from ``src`` to ``dst`` (NULL: the world):
    the nodes from each end up to their lowest common ancestor, as views of
    their samples (pos_history.h).  Written into ``buf`` when ``bufn`` hops
    fit, else into a new array (``*hops != buf``: PyMem_RawFree it).  Locks
    play no part.  POS_ERR_HOP_LIMIT when a side has more than ``hop_limit``
    nodes, POS_ERR_NOMEM.
    """
    cdef Py_ssize_t da = node_depth(<pos_node*>src) if src != NULL else 0
    cdef Py_ssize_t db = node_depth(<pos_node*>dst) if dst != NULL else 0
    cdef const pos_node* lca = pos_common_ancestor(src, da, dst, db)
    cdef Py_ssize_t dl = node_depth(<pos_node*>lca) if lca != NULL else 0
    cdef Py_ssize_t i
    cdef const pos_node* p
    na[0] = da - dl
    nb[0] = db - dl
    if na[0] > hop_limit or nb[0] > hop_limit:
        return POS_ERR_HOP_LIMIT
    hops[0] = buf
    if na[0] + nb[0] > bufn:
        hops[0] = <pos_hop*>PyMem_RawMalloc((na[0] + nb[0]) * sizeof(pos_hop))
        if hops[0] == NULL:
            return POS_ERR_NOMEM
    p = src
    for i in range(na[0]):
        _hop_of(hops[0] + i, p)
        p = p.parent
    p = dst
    for i in range(nb[0]):
        _hop_of(hops[0] + na[0] + i, p)
        p = p.parent
    return POS_OK


cdef int node_tf_at(const pos_node* n, double t, double* out) noexcept nogil:
    """``out`` = the local transform of ``n`` at ``t``: its ``local`` when it
    has no samples, else a sample or the interpolation between two;
    POS_ERR_EXTRAPOLATION outside the samples held (``out`` unchanged)."""
    cdef pos_hop hop
    cdef double scratch[16]
    _hop_of(&hop, n)
    cdef const double* m = pos_hop_at(&hop, t, n.kind, scratch)
    if m == NULL:
        return POS_ERR_EXTRAPOLATION
    tf_copy(out, m)
    return POS_OK


cdef int node_map_at(pos_hop* hops, Py_ssize_t na, Py_ssize_t nb, double t, int kind,
                     double* out, Py_ssize_t* failed) noexcept nogil:
    """``out`` = the transform along the path at ``t`` (source -> destination):
    each hop contributes its transform at ``t`` (pos_path_climb), then
    ``(dst -> ancestor)^-1 @ (src -> ancestor)``.  POS_ERR_EXTRAPOLATION
    (``*failed``: the hop), POS_ERR_SINGULAR; ``out`` is unchanged on error.
    """
    cdef double ma[16]
    cdef double mb[16]
    cdef int rc = pos_path_climb(hops, na, nb, t, kind, ma, mb, failed)
    if rc != POS_OK:
        return rc
    if nb == 0:
        tf_copy(out, ma)
        return POS_OK
    rc = tf_invert(mb, mb, kind)
    if rc != POS_OK:
        return rc
    tf_compose(out, mb, ma)
    return POS_OK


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
        check_same_traits(n.c.kind, parent.c.kind, "cannot re-parent")
        p = &parent.c
        while p != NULL:
            if p == &n.c:
                raise ValueError(
                    "set_parent would make a cycle: the new parent is the node itself "
                    "or one of its descendants")
            p = p.parent
    if keep_world:
        # No hop limit: the tree is acyclic, so these walks end.
        rc = node_walk(&n.c, POS_NO_HOP_LIMIT, w_self)
        if rc == POS_OK and parent is not None:
            rc = node_walk(&parent.c, POS_NO_HOP_LIMIT, w_parent)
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


def _restore_node(int kind, bytes local, name, cache, hist):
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
    if hist is not None:
        _restore_history(n, hist)
    return n


cdef int _restore_history(Node n, object hist) except -1:
    cdef double cache_time
    cdef bytes stamps, tfs
    cdef Py_ssize_t k, count
    cdef const double* s
    cdef const double* m
    cdef int where
    cdef pos_history* h
    if not isinstance(hist, tuple) or len(hist) != 3:
        raise ValueError("corrupt pickled ninpos node: bad history")
    cache_time, stamps, tfs = hist
    count = len(stamps) // sizeof(double)
    if (cache_time != cache_time or cache_time < 0 or len(stamps) % sizeof(double)
            or len(tfs) != 16 * len(stamps)):
        raise ValueError("corrupt pickled ninpos node: bad history")
    s = <const double*><const char*>stamps
    m = <const double*><const char*>tfs
    for k in range(count):
        if not (s[k] - s[k] == 0.0) or (k > 0 and s[k] <= s[k - 1]):
            raise ValueError("corrupt pickled ninpos node: history stamps not finite "
                             "and ascending")
        if tf_check(m + 16 * k, n.c.kind) != POS_OK:
            raise ValueError("corrupt pickled ninpos node: bad history transform")
    h = node_history(n)
    h.cache_time = cache_time
    for k in range(count):
        if pos_history_insert(h, s[k], m + 16 * k, n.c.kind, &where) != POS_OK:
            raise MemoryError()
    return 0
