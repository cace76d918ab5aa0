# cython: language_level=3
"""World poses of many nodes in one pass, and joint values as local transforms.

A ``Tree`` is the order of the nodes of a registry (``Frames``), parents before
children, with the position of each node's parent in that order.  A pass
copies, under the GIL, what it needs from the nodes into the output (each
node's local transform, or its lock cache, or for a node whose parent is not
in the registry its whole walk to the world), then composes every node once
with its parent's pose, in order, without the GIL, reading only that copy and
arrays owned by the ``Tree``.  Nothing recurses: chains of any depth work.

A ``JointTable`` holds, in C arrays, what turns joint values into local
transforms: for each moving joint its type, origin, unit axis, the index of
the value it reads in ``q`` and the mimic multiplier and offset.  ``apply``
writes ``origin @ motion(value)`` into each child node; ``poses`` computes
world poses for one or many configurations without touching the nodes.
"""

cimport cython
cimport numpy as cnp
from cpython.mem cimport PyMem_Free, PyMem_Malloc
from libc.limits cimport LONG_MAX
from libc.math cimport isfinite

from ninpos._coordsys cimport Coordsys, coordsys_from_node, coordsys_map_at
from ninpos._kernels cimport POS_OK, tf_compose, tf_copy, tf_identity
from ninpos._node cimport Node, node_attach, node_touch, node_tf_at, node_walk, pos_node

import numpy as np

cnp.import_array()

cdef extern from "ninpos/src/pos_rotations.h":
    void pos_about_axis(double* out16, const double* unit_axis3, double angle) noexcept nogil
    void pos_translation(double* out16, const double* t3) noexcept nogil

cdef extern from *:
    """
    /* Nodes live wherever Python allocated them: the pass over the registry
       asks for a node's lines a few nodes ahead, so the misses overlap. */
    #if defined(__GNUC__) || defined(__clang__)
    #define POS_PREFETCH_NODE(p) do { const char* q_ = (const char*)(p); \
        __builtin_prefetch(q_); __builtin_prefetch(q_ + 64); \
        __builtin_prefetch(q_ + 128); } while (0)
    #else
    #define POS_PREFETCH_NODE(p) ((void)0)
    #endif
    """
    void POS_PREFETCH_NODE(const void* p) noexcept nogil

# The kernels here are SSE2 (the x86-64 baseline).  After AVX code (the
# library's AVX walks, libm's FMA sincos, NumPy's kernels) leaves the upper
# halves of the ymm registers dirty, every legacy SSE instruction waits on
# them: measured, the pass over Talos's 60 links took 2.3 us instead of 0.7.
# ``vzeroupper`` (on CPUs with AVX) at the entry of each pass and after each
# sincos clears that state for one cycle.
cdef extern from *:
    """
    #if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__))
    #include <immintrin.h>
    static inline __attribute__((target("avx"))) void pos_poses_zeroupper_avx(void) {
        _mm256_zeroupper();
    }
    static int pos_poses_has_avx = -1;
    static inline void pos_poses_zeroupper(void) {
        if (pos_poses_has_avx < 0) {
            __builtin_cpu_init();
            pos_poses_has_avx = __builtin_cpu_supports("avx") ? 1 : 0;
        }
        if (pos_poses_has_avx) pos_poses_zeroupper_avx();
    }
    #else
    static inline void pos_poses_zeroupper(void) {}
    #endif
    """
    void pos_poses_zeroupper() noexcept nogil

cdef enum:
    _AHEAD = 8      # nodes prefetched ahead of the pass

# Joint motion types of a JointTable row.
cdef enum:
    J_REVOLUTE = 0     # revolute and continuous: rotation about the axis
    J_PRISMATIC = 1    # translation along the axis

cdef long _NO_LIMIT = LONG_MAX   # poses have no hop limit: the tree is acyclic


cdef inline double* _f64(cnp.ndarray a) noexcept:
    return <double*>cnp.PyArray_DATA(a)


cdef inline Py_ssize_t* _idx(cnp.ndarray a) noexcept:
    return <Py_ssize_t*>cnp.PyArray_DATA(a)


cdef inline pos_node** _ptrs(cnp.ndarray a) noexcept:
    return <pos_node**>cnp.PyArray_DATA(a)


cdef list _earliest_topological(list parent, Py_ssize_t n):
    """Topological order of a forest given by ``parent`` (-1: a root), taking
    at each step the smallest index whose parent is already placed."""
    import heapq
    cdef list children = [None] * n
    cdef list ready = []
    cdef Py_ssize_t i, p
    for i in range(n):
        p = parent[i]
        if p < 0:
            ready.append(i)
        elif children[p] is None:
            children[p] = [i]
        else:
            children[p].append(i)
    heapq.heapify(ready)
    cdef list order = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        if children[i] is not None:
            for c in children[i]:
                heapq.heappush(ready, c)
    return order


@cython.final
@cython.auto_pickle(False)
cdef class Tree:
    """The nodes of a registry in an order with parents before children.

    Built by ``build_tree``; read-only afterwards (a change of structure makes
    a new ``Tree``), so a pass that holds a reference may release the GIL.
    """
    # (attributes in _poses.pxd)

    def is_current(self):
        """False when a node was re-parented since the tree was built."""
        cdef pos_node** ptr = _ptrs(self.ptr)
        cdef pos_node** up = _ptrs(self.up)
        cdef Py_ssize_t k
        for k in range(self.n):
            if ptr[k] != NULL and ptr[k].parent != up[k]:
                return False
        return True


def build_tree(list handles):
    """The ``Tree`` of ``handles`` (``Coordsys``, in registry order).

    A handle's registry parent is the registered handle on its node's parent
    (a WCS handle stands for the world); a node whose parent is not
    registered is a root of the order.  The order is the registry order
    wherever that puts parents first (always, unless frames were re-parented
    under frames registered after them), else the topological order that
    keeps registry order as far as possible (each step takes the earliest
    registered frame whose parent is placed).  No recursion.
    """
    cdef Py_ssize_t n = len(handles), i, k, p
    cdef Tree t = Tree.__new__(Tree)
    cdef Node node
    index = {}
    for i in range(n):
        index[(<Coordsys>handles[i]).node] = i   # None: the world, if registered
    cdef list parent = [-1] * n
    cdef bint in_order = True
    for i in range(n):
        node = (<Coordsys>handles[i]).node
        if node is not None:
            p = index.get(node.parent, -1)
            parent[i] = p
            if p > i:
                in_order = False
    cdef list order
    if in_order:
        order = list(range(n))
    else:
        order = _earliest_topological(parent, n)
    t.order = order
    t.parent = parent
    t.n = n
    t.nodes = [(<Coordsys>handles[i]).node for i in order]
    t.ptr = np.zeros(n, dtype=np.uintp)
    t.up = np.zeros(n, dtype=np.uintp)
    t.pidx = np.full(n, -1, dtype=np.intp)
    cdef pos_node** ptr = _ptrs(t.ptr)
    cdef pos_node** up = _ptrs(t.up)
    cdef Py_ssize_t* pidx = _idx(t.pidx)
    cdef list position = order if in_order else [0] * n
    if not in_order:
        for k in range(n):
            position[order[k]] = k
    for k in range(n):
        node = t.nodes[k]
        if node is None:
            continue
        ptr[k] = &node.c
        up[k] = node.c.parent
        p = parent[order[k]]
        # A parent that is a WCS handle adds nothing: the node's walk is its
        # local transform, so it is treated as a root of the pass.
        if p >= 0 and (<Coordsys>handles[p]).node is not None:
            pidx[k] = position[p]
    return t


# What a pass's fill returns (and ``tree_poses``): the pass ran, the tree is
# stale (a node was re-parented since it was built), or a node the pass
# needs holds no data at the stamp.
cdef enum:
    _DONE = 0
    _STALE = 1
    _NO_DATA = 2

# What a node's start returns: compose it with its parent's pose, or it is
# already its world pose (or _NO_DATA).
cdef enum:
    _COMPOSE = 0
    _WORLD = 1


cdef inline int _start_now(pos_node* nd, bint root, double* o) noexcept:
    """``o`` = what node ``nd``'s present pose starts from: a locked node's
    cache, a root's walk to the world, else its local transform."""
    if nd.locked:
        tf_copy(o, nd.cache)
        return _WORLD
    if root and nd.parent != NULL:
        node_walk(nd, _NO_LIMIT, o)
    else:
        tf_copy(o, nd.local)
    return _WORLD if root else _COMPOSE


cdef int _start_at(Node node, bint root, double stamp, double* o) except -1:
    """``_start_now`` at ``stamp``, where locks play no part: the node's
    transform at that time, or a root's stamped walk to the world."""
    cdef pos_node* nd = &node.c
    if root and nd.parent != NULL:
        try:
            coordsys_map_at(coordsys_from_node(node, nd.kind), coordsys_from_node(None, nd.kind),
                            _NO_LIMIT, stamp, "poses", o)
        except LookupError:    # ExtrapolationError: the caller's walks name it
            return _NO_DATA
        return _WORLD
    if node_tf_at(nd, stamp, o) != POS_OK:
        return _NO_DATA
    return _WORLD if root else _COMPOSE


cdef int _fill(Tree t, double* out, Py_ssize_t* eff, const unsigned char* need,
               const double* stamp) except -1:
    """Under the GIL: ``out[k]`` = what position k starts from, ``eff[k]`` the
    position to compose it with (-1: ``out[k]`` is already its world pose, or
    is not needed), for the positions ``need`` marks (NULL: all), at
    ``*stamp`` (NULL: the present).  Returns _DONE, _STALE or _NO_DATA."""
    cdef pos_node** ptr = _ptrs(t.ptr)
    cdef pos_node** up = _ptrs(t.up)
    cdef Py_ssize_t* pidx = _idx(t.pidx)
    cdef pos_node* nd
    cdef Py_ssize_t k
    cdef int start
    for k in range(t.n):
        if k + _AHEAD < t.n and ptr[k + _AHEAD] != NULL:
            POS_PREFETCH_NODE(ptr[k + _AHEAD])
        nd = ptr[k]
        eff[k] = -1
        if need != NULL and not need[k]:
            continue
        if nd == NULL:
            tf_identity(out + 16 * k)
            continue
        if nd.parent != up[k]:
            return _STALE
        if stamp == NULL:
            start = _start_now(nd, pidx[k] < 0, out + 16 * k)
        else:
            start = _start_at(t.nodes[k], pidx[k] < 0, stamp[0], out + 16 * k)
        if start == _NO_DATA:
            return _NO_DATA
        if start == _COMPOSE:
            eff[k] = pidx[k]
    return _DONE


cdef void _pass(double* out, const Py_ssize_t* eff, Py_ssize_t n) noexcept nogil:
    cdef Py_ssize_t k, p
    for k in range(n):
        p = eff[k]
        if p >= 0:
            tf_compose(out + 16 * k, out + 16 * p, out + 16 * k)


cdef int _poses_into(Tree t, double* o, const unsigned char* need,
                     const double* stamp) except -1:
    """The fill and then the pass into ``o`` (``t.n * 16`` doubles); returns
    what the fill returned (the pass runs only on _DONE)."""
    cdef Py_ssize_t* eff = <Py_ssize_t*>PyMem_Malloc(max(t.n, 1) * sizeof(Py_ssize_t))
    if eff == NULL:
        raise MemoryError()
    cdef Py_ssize_t n = t.n
    cdef int rc
    pos_poses_zeroupper()
    try:
        rc = _fill(t, o, eff, need, stamp)
        if rc == _DONE:
            with nogil:
                _pass(o, eff, n)
    finally:
        PyMem_Free(eff)
    return rc


def tree_poses(Tree t, cnp.ndarray out, object stamp=None, object sel=None):
    """Fill ``out`` (C-contiguous float64, ``t.n * 16`` values) with the world
    poses in ``t.order``, at ``stamp`` (float seconds; None: the present), of
    the positions ``sel`` (an intp array; None: every node) and of their
    ancestors, in one pass; the other entries are left as they were.

    Returns 0 when done, 1 if the tree is stale, 2 if a node that the pass
    needs holds no data at ``stamp`` (the caller's per-frame walks then raise
    the ``ExtrapolationError`` that names it); ``out`` is partly written
    unless 0.
    """
    assert out.flags.c_contiguous and out.dtype == np.float64 and out.size == 16 * t.n
    cdef double at = 0.0 if stamp is None else stamp
    cdef Py_ssize_t i, k
    cdef Py_ssize_t* pidx = _idx(t.pidx)
    cdef cnp.ndarray need
    cdef unsigned char* nd = NULL
    cdef Py_ssize_t[:] picked
    if sel is not None:
        need = np.zeros(max(t.n, 1), dtype=np.uint8)
        nd = <unsigned char*>cnp.PyArray_DATA(need)
        picked = sel
        for i in range(picked.shape[0]):
            k = picked[i]
            while k >= 0 and not nd[k]:   # a selected frame and its ancestors
                nd[k] = 1
                k = pidx[k]
    return _poses_into(t, _f64(out), nd, NULL if stamp is None else &at)


cdef Py_ssize_t frames_count(object frames) except -1:
    return len(frames)


cdef Py_ssize_t model_nq(object frames) noexcept:
    table = getattr(frames, "_table", None)
    return (<JointTable>table).nq if isinstance(table, JointTable) else -1


cdef int frames_poses_into(object frames, double* out) except -1:
    while _poses_into(frames._structure(), out, NULL, NULL) != _DONE:
        pass            # re-parented meanwhile: a new order
    return 0


cdef int model_set_q_from(object model, const double* q) except -1:
    cdef JointTable table = model._table
    cdef cnp.ndarray current = model._q
    cdef double* dst = _f64(current)
    cdef Py_ssize_t i
    for i in range(table.nq):
        dst[i] = q[i]
    table._apply(dst)
    return 0


def fresh_poses(Tree t):
    """A new ``(n, 4, 4)`` array of the world poses in ``t.order``, or None if
    ``t`` is stale (the fast path of ``Frames.poses()``)."""
    cdef cnp.npy_intp dims[3]
    dims[0] = t.n
    dims[1] = 4
    dims[2] = 4
    cdef cnp.ndarray out = cnp.PyArray_EMPTY(3, dims, cnp.NPY_FLOAT64, 0)
    return out if _poses_into(t, _f64(out), NULL, NULL) == _DONE else None


def relink(list nodes, list parents):
    """Link unpickled nodes: ``nodes[i]`` (None: a WCS handle, skipped) under
    ``parents[i]``: a position before ``i`` in ``nodes``, or a ``Coordsys``
    outside (a WCS handle: the world)."""
    cdef Py_ssize_t i
    cdef Node node, up
    for i in range(len(nodes)):
        if nodes[i] is None:
            continue
        node = nodes[i]
        p = parents[i]
        if isinstance(p, int) and not isinstance(p, bool):
            if not 0 <= p < i or nodes[p] is None:
                raise ValueError("corrupt pickled registry: bad parent position")
            up = nodes[p]
        elif isinstance(p, Coordsys):
            up = (<Coordsys>p).node
        else:
            raise ValueError("corrupt pickled registry: bad parent")
        if node.parent is up:
            continue        # linked already (it was on the chain of an outside parent)
        if node.parent is not None or node.c.parent != NULL:
            raise ValueError("corrupt pickled registry: node already linked")
        if up is not None and up.c.kind != node.c.kind:
            raise ValueError("corrupt pickled registry: mixed traits")
        node_attach(node, up)    # new nodes, parents first: no cycle


def node_of(Coordsys cs):
    """The backend node of a handle (picklable without its parent)."""
    return cs.node


def wrap(Node node):
    """A plain ``Coordsys`` handle on ``node``."""
    return coordsys_from_node(node, node.c.kind)


# -- joints ----------------------------------------------------------------------------


cdef inline void _joint_local(double* out, int jtype, const double* origin,
                              const double* axis, double v) noexcept nogil:
    """``out`` = origin @ motion(v)."""
    cdef double m[16]
    cdef double t[3]
    if jtype == J_REVOLUTE:
        pos_about_axis(m, axis, v)
        pos_poses_zeroupper()
    else:
        t[0] = v * axis[0]
        t[1] = v * axis[1]
        t[2] = v * axis[2]
        pos_translation(m, t)
    tf_compose(out, origin, m)


@cython.final
@cython.auto_pickle(False)
cdef class JointTable:
    """The moving joints of a model, in C arrays (fixed after construction).

    Row j moves the node ``children[j]`` by ``value_j = mult[j] * q[qi[j]] +
    offset[j]`` (an actuated joint has ``mult`` 1 and ``offset`` 0).
    """
    # (attributes in _poses.pxd)

    def __init__(self, list children, jtype, origin, axis, qi, mult, offset, Py_ssize_t nq):
        cdef Py_ssize_t j
        self.nj = len(children)
        self.nq = nq
        for c in children:
            if not isinstance(c, Coordsys) or (<Coordsys>c).node is None:
                raise TypeError("joint children must be Coordsys nodes")
        self.children = [(<Coordsys>c).node for c in children]
        self.jtype = np.ascontiguousarray(jtype, dtype=np.intc).reshape(self.nj)
        self.origin = np.ascontiguousarray(origin, dtype=np.float64).reshape(self.nj, 16)
        self.axis = np.ascontiguousarray(axis, dtype=np.float64).reshape(self.nj, 3)
        self.qi = np.ascontiguousarray(qi, dtype=np.intp).reshape(self.nj)
        self.mult = np.ascontiguousarray(mult, dtype=np.float64).reshape(self.nj)
        self.offset = np.ascontiguousarray(offset, dtype=np.float64).reshape(self.nj)
        for j in range(self.nj):
            if not 0 <= self.qi[j] < nq or self.jtype[j] not in (J_REVOLUTE, J_PRISMATIC):
                raise ValueError("bad joint table row")
        self.row_of = {self.children[j]: j for j in range(self.nj)}

    cdef void _apply(self, const double* q) noexcept:
        cdef Py_ssize_t j
        cdef int* jt = <int*>cnp.PyArray_DATA(self.jtype)
        cdef double* org = _f64(self.origin)
        cdef double* ax = _f64(self.axis)
        cdef Py_ssize_t* qi = _idx(self.qi)
        cdef double* mu = _f64(self.mult)
        cdef double* of = _f64(self.offset)
        cdef Node node
        pos_poses_zeroupper()
        for j in range(self.nj):
            node = <Node>self.children[j]
            _joint_local(node.c.local, jt[j], org + 16 * j, ax + 3 * j, mu[j] * q[qi[j]] + of[j])
            node_touch(&node.c)

    def apply(self, cnp.ndarray q):
        """Write every moving child's local transform for ``q`` (checked by
        the caller: float64, C-contiguous, ``(nq,)``, finite)."""
        assert q.dtype == np.float64 and q.flags.c_contiguous and q.size == self.nq
        self._apply(_f64(q))

    def set_q(self, object q, cnp.ndarray current):
        """Fast path of ``Model.set_q``: when ``q`` is a C-contiguous float64
        ndarray of ``nq`` finite values, copy it into ``current`` and apply
        it; return False (nothing changed) for anything else, which the
        caller converts and checks."""
        if type(q) is not cnp.ndarray:
            return False
        cdef cnp.ndarray a = <cnp.ndarray>q
        if (cnp.PyArray_TYPE(a) != cnp.NPY_FLOAT64 or cnp.PyArray_NDIM(a) != 1
                or cnp.PyArray_DIMS(a)[0] != self.nq or not cnp.PyArray_ISCARRAY_RO(a)):
            return False
        cdef double* src = _f64(a)
        cdef Py_ssize_t i
        for i in range(self.nq):
            if not isfinite(src[i]):
                return False
        cdef double* dst = _f64(current)
        for i in range(self.nq):
            dst[i] = src[i]
        self._apply(dst)
        return True

    def rows_for(self, Tree t):
        """Per position of ``t``: the row of the joint that moves it, or -1."""
        rows = np.full(t.n, -1, dtype=np.intp)
        cdef Py_ssize_t k
        for k in range(t.n):
            r = self.row_of.get(t.nodes[k])
            if r is not None:
                rows[k] = r
        return rows

    def poses(self, Tree t, cnp.ndarray rows, cnp.ndarray Q, cnp.ndarray out):
        """World poses of the nodes of ``t`` for each row of ``Q`` (``(B, nq)``
        float64, finite) into ``out`` (``(B, t.n, 16)``), locks ignored and the
        nodes untouched; ``rows`` is ``rows_for(t)``.  False if ``t`` is stale."""
        cdef Py_ssize_t n = t.n, B = Q.shape[0], b, k, j, p
        assert Q.dtype == np.float64 and Q.flags.c_contiguous and Q.shape[1] == self.nq
        assert out.dtype == np.float64 and out.flags.c_contiguous and out.size == B * n * 16
        cdef pos_node** ptr = _ptrs(t.ptr)
        cdef pos_node** up = _ptrs(t.up)
        cdef Py_ssize_t* pidx = _idx(t.pidx)
        # Copied under the GIL: each position's local transform (rows of
        # moving joints are recomputed per configuration), and for a root of
        # the pass the world pose of its parent, locks ignored.
        cdef cnp.ndarray base_a = np.empty((max(n, 1), 16))
        cdef cnp.ndarray pre_a = np.empty((max(n, 1), 16))
        assert rows.dtype == np.intp and rows.flags.c_contiguous and rows.size == n
        cdef double* base = _f64(base_a)
        cdef double* pre = _f64(pre_a)
        cdef Py_ssize_t* row = _idx(rows)
        cdef const pos_node* a
        for k in range(n):
            if ptr[k] == NULL:
                tf_identity(base + 16 * k)
                tf_identity(pre + 16 * k)
                continue
            if ptr[k].parent != up[k]:
                return False
            tf_copy(base + 16 * k, ptr[k].local)
            if pidx[k] < 0:
                tf_identity(pre + 16 * k)
                a = ptr[k].parent
                while a != NULL:
                    tf_compose(pre + 16 * k, a.local, pre + 16 * k)
                    a = a.parent
        cdef int* jt = <int*>cnp.PyArray_DATA(self.jtype)
        cdef double* org = _f64(self.origin)
        cdef double* ax = _f64(self.axis)
        cdef Py_ssize_t* qi = _idx(self.qi)
        cdef double* mu = _f64(self.mult)
        cdef double* of = _f64(self.offset)
        cdef double* qq = _f64(Q)
        cdef double* o = _f64(out)
        cdef double* ob
        cdef double loc[16]
        cdef const double* lk
        cdef Py_ssize_t nq = self.nq
        with nogil:
            for b in range(B):
                ob = o + 16 * n * b
                for k in range(n):
                    j = row[k]
                    if j >= 0:
                        _joint_local(loc, jt[j], org + 16 * j, ax + 3 * j,
                                     mu[j] * qq[nq * b + qi[j]] + of[j])
                        lk = loc
                    else:
                        lk = base + 16 * k
                    p = pidx[k]
                    tf_compose(ob + 16 * k, ob + 16 * p if p >= 0 else pre + 16 * k, lk)
        return True


def all_finite(cnp.ndarray a):
    """True when every value of the float64 C-contiguous array ``a`` is finite."""
    cdef double* d = _f64(a)
    cdef Py_ssize_t i
    for i in range(a.size):
        if not isfinite(d[i]):
            return False
    return True
