# cython: language_level=3
"""Live mappings between two coordinate systems: ``Bridge``.

A ``Bridge(a, b)`` holds linked copies of ``a`` and ``b`` and, on each use,
the transform from ``a`` to ``b`` in the current state of both trees.  It
recomputes (through ``node_map``, exactly as ``mapCS`` does) only when
something its last result depended on has changed:

1. ``pos_epoch()`` is unchanged since the last computation: nothing changed
   anywhere (one integer compare).
2. Otherwise it checks the *recorded path*, the nodes the last computation
   read, against the epoch stamp of that computation:

   * *value* nodes, whose state was read: each node multiplied in on either
     side up to the lowest common ancestor (or to the first locked node,
     whose cache was read instead), and, when only one side ended at a lock,
     the ancestor's own walk to the world.  Any mutation of one of them (move,
     re-parent, lock, unlock: each bumps its ``version``) forces a recompute.
   * *link* nodes, which were only passed through: the nodes above a lock on
     one side, up to the common ancestor.  Their transforms and locks are not
     read (the lock's cache stands for them), so moving them changes nothing
     and does not recompute; only where the chain goes, which decides the
     common ancestor, is compared.  Once the lock is released its
     ``version`` changes, so the next use recomputes and sees the moves.

   If nothing on the path changed the stamp is refreshed, else the transform
   is recomputed and the path recorded again.

The check walks the *current* parent chains from the two endpoints (which
the bridge keeps alive) and compares them, node by node, with the recorded
pointers: it reads only nodes reachable now, so a node freed since the
recording (after a re-parenting) is never touched, and an address reused by
a new node is caught by the new node's version.  The bridge holds no
reference to the nodes of its path: recording it costs no Python object.
"""

cimport cython
from cpython.mem cimport PyMem_Free, PyMem_Realloc
from libc.stdint cimport uint64_t

from ninpos._coordsys cimport (
    Coordsys,
    as_end,
    coordsys_map,
)
from ninpos._node cimport node_depth, pos_common_ancestor, pos_epoch, pos_node
from ninpos._status cimport POS_OFFSET_DEFAULT_HOP_LIMIT, as_hop_limit
from ninpos._transform cimport Mapping, coordtf_new
from ninpos.traits cimport check_same_traits

from copy import deepcopy

__all__ = ["Bridge"]

cdef enum:
    _VALUE = 0    # the node's state was read: compare its version
    _LINK = 1     # only its parent pointer was followed: compare that


cdef struct _watch:
    const pos_node* n
    int what
    int locked        # _VALUE: its lock flag when recorded (decides where walks end)


# What a check of the recorded path found.
cdef enum:
    _SAME = 0         # nothing the result depends on changed
    _VALUES = 1       # a node on the path moved; the path itself is the same
    _PATH = 2         # the path changed (re-parenting, a lock or an unlock)


@cython.final
cdef class Bridge(Mapping):
    """A live transform from ``a`` to ``b``: each use reflects both trees now.

    Parameters
    ----------
    a, b : Coordsys or WCS
        Source and destination (same traits; ``WCS`` takes the other's).
        The bridge holds linked copies: moves, re-parentings, locks and
        unlocks through any handle of either tree are seen.
    hop_limit : int, optional
        Most hops allowed on each side of every computation (default
        ``pos_offset_default_hop_limit``).

    Notes
    -----
    The transform is computed at first use, and again only when a node the
    last result depended on has changed (see the module ``ninpos._bridge``):
    using a bridge when nothing on its path moved costs a few integer
    compares.  A computation that fails (``HopLimitExceededError``) raises at
    that use and is tried again at the next.

    A pickled bridge unpickles as its snapshot, a ``CoordTf`` of the matrix
    when pickled (with detached ends, as any unpickled ``CoordTf``): that is
    what a dask worker maps blocks with.  ``copy.copy`` gives a new bridge on
    the same trees, ``copy.deepcopy`` a bridge on cloned trees.

    Examples
    --------
    >>> from ninpos import Bridge, Coordsys, WCS, transforms
    >>> base = Coordsys(WCS, transforms.translation([1.0, 0.0, 0.0]))
    >>> tool = Coordsys(base, transforms.translation([0.0, 1.0, 0.0]))
    >>> br = Bridge(tool, WCS)
    >>> br([0.0, 0.0, 0.0])
    array([1., 1., 0.])
    >>> base.tf = transforms.translation([5.0, 0.0, 0.0])
    >>> br([0.0, 0.0, 0.0])
    array([5., 1., 0.])
    """

    cdef long _hop_limit
    cdef uint64_t _epoch       # epoch at which ``m`` was last known current
    cdef bint _valid
    cdef _watch* _path         # side a's entries, side b's, the ancestor's walk
    cdef Py_ssize_t _n
    cdef Py_ssize_t _cap
    cdef Py_ssize_t _na        # entries of side a
    cdef Py_ssize_t _nb        # entries of side b
    cdef const pos_node* _lca  # where both sides met (compared, never read)
    cdef Py_ssize_t _count     # recomputations so far (for tests)

    def __cinit__(self):
        self._path = NULL
        self._n = 0
        self._cap = 0
        self._valid = False
        self._count = 0
        self._na = self._nb = 0
        self._lca = NULL

    def __dealloc__(self):
        PyMem_Free(self._path)
        self._path = NULL

    def __init__(self, a, b, *, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT):
        cdef Coordsys src = as_end(a, b, "a")
        cdef Coordsys dst = as_end(b, a, "b")
        cdef long limit = as_hop_limit(hop_limit)
        check_same_traits(src._kind, dst._kind, "cannot bridge")
        self.set_ends(src, dst)
        self._hop_limit = limit
        self._valid = False

    # -- keeping the transform current ---------------------------------------------

    cdef int _check_chain(self, const pos_node* n, Py_ssize_t start, Py_ssize_t stop,
                          const pos_node* end, bint open_end) noexcept nogil:
        """Walk the *current* chain from ``n`` and compare it with the recorded
        entries ``start .. stop``; then it must reach ``end``, unless
        ``open_end`` (the recorded walk ended at its last entry's lock).

        Only nodes reached through current parent pointers from a live node are
        read (those are alive); recorded pointers are compared, never read, so
        a node freed since the recording cannot be touched.  An address reused
        by a new node is caught by its version (made after the stamp).  A
        value node that changed without changing its lock state only changes
        values (``_VALUES``); a lock or unlock changes where walks end
        (``_PATH``).
        """
        cdef Py_ssize_t i
        cdef const _watch* w
        cdef int found = _SAME
        for i in range(start, stop):
            w = &self._path[i]
            if n != w.n:
                return _PATH
            if w.what == _VALUE and n.version > self._epoch:
                if n.locked != w.locked:
                    return _PATH
                found = _VALUES
            n = n.parent
        return found if open_end or n == end else _PATH

    cdef int _check(self) noexcept nogil:
        """What changed on the recorded path: side a, side b (each up to the
        common ancestor), then the ancestor's own walk to the world, recorded
        when only one side ended at a lock (it ends at its last entry's lock,
        or at the world)."""
        cdef const pos_node* a = &self._src_node.c if self._src_node is not None else NULL
        cdef const pos_node* b = &self._dst_node.c if self._dst_node is not None else NULL
        cdef Py_ssize_t nab = self._na + self._nb
        cdef int found = self._check_chain(a, 0, self._na, self._lca, False)
        if found != _PATH:
            found = max(found, self._check_chain(b, self._na, nab, self._lca, False))
        if found != _PATH and self._n > nab:
            found = max(found, self._check_chain(self._lca, nab, self._n, NULL,
                                                 self._path[self._n - 1].locked))
        return found

    cdef inline int _refresh(self) except -1:
        cdef uint64_t e = pos_epoch()
        cdef int found
        if self._valid:
            if e == self._epoch:
                return 0
            found = self._check()
            if found == _SAME:
                self._epoch = e
                return 0
            if found == _VALUES:
                # Same path, new values: compute again, no need to record.
                self._valid = False
                coordsys_map(self.src_handle(), self.dst_handle(), self._hop_limit, self.m)
                self._epoch = e
                self._valid = True
                self._count += 1
                return 0
        self._recompute()
        return 0

    cdef int _reserve(self, Py_ssize_t need) except -1:
        cdef _watch* p
        if need <= self._cap:
            return 0
        p = <_watch*>PyMem_Realloc(self._path, need * sizeof(_watch))
        if p == NULL:
            raise MemoryError()
        self._path = p
        self._cap = need
        return 0

    cdef inline void _push(self, const pos_node* n, int what) noexcept nogil:
        # Capacity reserved by _recompute: at most depth(a) + depth(b) entries.
        self._path[self._n].n = n
        self._path[self._n].what = what
        self._path[self._n].locked = n.locked
        self._n += 1

    cdef bint _record_side(self, const pos_node* n, const pos_node* stop) noexcept nogil:
        """Record one side's climb from ``n`` to the ancestor ``stop`` (as
        node_map climbs): each node's state is read until the side reaches a
        lock, above which nodes are only passed through.  Returns whether the
        side ended at a lock."""
        cdef bint in_world = False
        while n != stop:
            if in_world:
                self._push(n, _LINK)
            else:
                self._push(n, _VALUE)
                in_world = n.locked != 0
            n = n.parent
        return in_world

    cdef int _recompute(self) except -1:
        self._valid = False
        coordsys_map(self.src_handle(), self.dst_handle(), self._hop_limit, self.m)
        # Record what that computation read, without the arithmetic: side a,
        # side b, then (when only one side ended at a lock) the ancestor's
        # walk to the world: at most depth(a) + depth(b) entries in all.
        cdef pos_node* a = &self._src_node.c if self._src_node is not None else NULL
        cdef pos_node* b = &self._dst_node.c if self._dst_node is not None else NULL
        cdef Py_ssize_t da = node_depth(a), db = node_depth(b)
        self._reserve(da + db + 1)
        cdef const pos_node* lca = pos_common_ancestor(a, da, b, db)
        self._n = 0
        cdef bint a_world = self._record_side(a, lca)
        self._na = self._n
        cdef bint b_world = self._record_side(b, lca)
        self._nb = self._n - self._na
        self._lca = lca
        if lca != NULL and a_world != b_world:
            while lca != NULL:
                self._push(lca, _VALUE)
                if lca.locked:
                    break
                lca = lca.parent
        self._epoch = pos_epoch()
        self._valid = True
        self._count += 1
        return 0

    # -- the CoordTf interface, evaluated now ----------------------------------------

    cdef const double* current(self) except NULL:
        # ``tf``, ``__call__`` and ``__array__`` (from Mapping) see the trees now.
        self._refresh()
        return self.m

    @property
    def hop_limit(self):
        """The hop limit of each computation."""
        return self._hop_limit

    @property
    def _recomputes(self):
        # Number of times the transform was computed (tests check that an
        # unchanged path does not recompute).
        return self._count

    def snapshot(self):
        """The current transform as a ``CoordTf`` (which no longer follows the trees)."""
        return coordtf_new(self.src_handle(), self.dst_handle(), self.current())

    def inverse(self):
        """A ``Bridge`` from ``dst`` to ``src`` with the same hop limit."""
        return Bridge(self.dst_handle(), self.src_handle(), hop_limit=self._hop_limit)

    def __reduce__(self):
        # A pickled bridge is its snapshot: a CoordTf of the current matrix,
        # with detached ends, never the trees (a process that unpickles it
        # cannot see the trees move anyway).
        return self.snapshot().__reduce__()

    def __copy__(self):
        return Bridge(self.src_handle(), self.dst_handle(), hop_limit=self._hop_limit)

    def __deepcopy__(self, memo):
        # A live bridge on the cloned trees (memo-aware: cloned with them).
        return Bridge(deepcopy(self.src_handle(), memo), deepcopy(self.dst_handle(), memo),
                      hop_limit=self._hop_limit)

    def __repr__(self):
        return (f"<Bridge {self.src_handle()!r} -> {self.dst_handle()!r} "
                f"hop_limit={self._hop_limit}>")
