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
     and does not recompute; only their parent pointer, which decides where
     the common ancestor is, is compared.  Once the lock is released its
     ``version`` changes, so the next use recomputes and sees the moves.

   If nothing on the path changed the stamp is refreshed, else the transform
   is recomputed and the path recorded again.

The bridge keeps references to the ``Node`` objects of its recorded path
(and to the common ancestor), so no pointer in the path can dangle or be
reused by a new node, even after the tree is re-parented and the endpoints'
chains no longer pass through them.
"""

cimport cython
from cpython.mem cimport PyMem_Free, PyMem_Realloc
from libc.stdint cimport uint64_t

from ninpos._coordsys cimport (
    Coordsys,
    as_coordsys,
    as_hop_limit,
    coordsys_map,
    coordsys_traits,
)
from ninpos._kernels cimport POS_RIGID3
from ninpos._node cimport Node, node_depth, pos_epoch, pos_node
from ninpos._transform cimport coordtf_new, map_through

__all__ = ["Bridge"]

cdef extern from *:
    const long POS_OFFSET_DEFAULT_HOP_LIMIT

cdef enum:
    _VALUE = 0    # the node's state was read: compare its version
    _LINK = 1     # only its parent pointer was followed: compare that


cdef struct _watch:
    const pos_node* n
    const pos_node* parent    # _LINK: the parent pointer when recorded
    int what


@cython.final
cdef class Bridge:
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

    cdef Coordsys _src
    cdef Coordsys _dst
    cdef long _hop_limit
    cdef double m[16]          # src -> dst as of ``_stamp``
    cdef uint64_t _stamp       # epoch at which ``m`` was last known current
    cdef bint _valid
    cdef _watch* _path
    cdef Py_ssize_t _n
    cdef Py_ssize_t _cap
    cdef list _keep            # the Node objects of the path: keeps them alive
    cdef Py_ssize_t _count     # recomputations so far (for tests)

    def __cinit__(self):
        self._path = NULL
        self._n = 0
        self._cap = 0
        self._valid = False
        self._count = 0
        self._keep = []

    def __dealloc__(self):
        PyMem_Free(self._path)
        self._path = NULL

    def __init__(self, a, b, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT):
        cdef int kind = POS_RIGID3
        if isinstance(a, Coordsys):
            kind = (<Coordsys>a)._kind
        elif isinstance(b, Coordsys):
            kind = (<Coordsys>b)._kind
        cdef Coordsys src = as_coordsys(a, "a", kind)
        cdef Coordsys dst = as_coordsys(b, "b", kind)
        cdef long limit = as_hop_limit(hop_limit)
        if src._kind != dst._kind:
            raise TypeError(f"cannot bridge traits {coordsys_traits(src).name} and "
                            f"{coordsys_traits(dst).name}")
        self._src = src.linked_copy()
        self._dst = dst.linked_copy()
        self._hop_limit = limit
        self._valid = False

    # -- keeping the transform current ---------------------------------------------

    cdef bint _path_unchanged(self) noexcept nogil:
        cdef Py_ssize_t i
        cdef const _watch* w
        for i in range(self._n):
            w = &self._path[i]
            if w.what == _VALUE:
                if w.n.version > self._stamp:
                    return False
            elif w.n.parent != w.parent:
                return False
        return True

    cdef inline int _refresh(self) except -1:
        cdef uint64_t e = pos_epoch()
        if self._valid:
            if e == self._stamp:
                return 0
            if self._path_unchanged():
                self._stamp = e
                return 0
        self._recompute()
        return 0

    cdef int _push(self, Node n, int what) except -1:
        cdef _watch* p
        cdef Py_ssize_t cap
        if self._n == self._cap:
            cap = self._cap * 2 if self._cap else 16
            p = <_watch*>PyMem_Realloc(self._path, cap * sizeof(_watch))
            if p == NULL:
                raise MemoryError()
            self._path = p
            self._cap = cap
        self._path[self._n].n = &n.c
        self._path[self._n].parent = n.c.parent
        self._path[self._n].what = what
        self._n += 1
        self._keep.append(n)
        return 0

    cdef int _visit(self, Node n, bint* in_world) except -1:
        """One node climbed by one side (``node_map``'s ``_climb``)."""
        if in_world[0]:
            self._push(n, _LINK)
        else:
            self._push(n, _VALUE)
            if n.c.locked:
                in_world[0] = True
        return 0

    cdef int _recompute(self) except -1:
        self._valid = False
        coordsys_map(self._src, self._dst, self._hop_limit, self.m)
        # Record what that computation read: the same climb as node_map, on the
        # Node objects (to keep them alive), without the arithmetic.
        self._n = 0
        self._keep = []
        cdef Node a = self._src.node, b = self._dst.node
        cdef Py_ssize_t da = node_depth(&a.c) if a is not None else 0
        cdef Py_ssize_t db = node_depth(&b.c) if b is not None else 0
        cdef bint a_world = False, b_world = False
        while da > db:
            self._visit(a, &a_world)
            a = a.parent
            da -= 1
        while db > da:
            self._visit(b, &b_world)
            b = b.parent
            db -= 1
        while a is not b:
            self._visit(a, &a_world)
            self._visit(b, &b_world)
            a = a.parent
            b = b.parent
        if a is not None:
            # The common ancestor: the parent pointers recorded above point to
            # it, so it must stay alive as long as they are compared.
            self._keep.append(a)
            if a_world != b_world:
                # The ancestor's own walk to the world, to its first lock.
                while a is not None:
                    self._push(a, _VALUE)
                    if a.c.locked:
                        break
                    a = a.parent
        self._stamp = pos_epoch()
        self._valid = True
        self._count += 1
        return 0

    # -- the CoordTf interface, evaluated now ----------------------------------------

    @property
    def tf(self):
        """The transform from ``src`` to ``dst`` now, as the traits' tf_data_type."""
        self._refresh()
        return coordsys_traits(self._src).tf_from_c(self.m, None)

    @property
    def src(self):
        """The source coordinate system (a linked copy)."""
        return self._src

    @property
    def dst(self):
        """The destination coordinate system (a linked copy)."""
        return self._dst

    @property
    def traits(self):
        return coordsys_traits(self._src)

    @property
    def hop_limit(self):
        """The hop limit of each computation."""
        return self._hop_limit

    @property
    def _recomputes(self):
        # Number of times the transform was computed (tests check that an
        # unchanged path does not recompute).
        return self._count

    def __call__(self, x, *, vector=False, out=None):
        """Map ``x`` from ``src`` to ``dst`` in the current state of the trees;
        accepts everything ``CoordTf.__call__`` does (raw quantities and
        ``(N, d)`` arrays, ``CoordValue`` and ``CoordCloud`` in ``src``)."""
        self._refresh()
        return map_through(self.m, self._src, self._dst, x, vector, out)

    def snapshot(self):
        """The current transform as a ``CoordTf`` (which no longer follows the trees)."""
        self._refresh()
        return coordtf_new(self._src.linked_copy(), self._dst.linked_copy(), self.m)

    def inverse(self):
        """A ``Bridge`` from ``dst`` to ``src`` with the same hop limit."""
        return Bridge(self._dst, self._src, self._hop_limit)

    def __array__(self, dtype=None, copy=None):
        a = self.tf
        return a if dtype is None else a.astype(dtype, copy=False)

    def __reduce__(self):
        # The handles pickle their node chains through the pickle memo, so a
        # bridge pickled with its trees comes back linked to them.
        return (Bridge, (self._src, self._dst, self._hop_limit))

    def __repr__(self):
        return f"<Bridge {self._src!r} -> {self._dst!r} hop_limit={self._hop_limit}>"
