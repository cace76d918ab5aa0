# cython: language_level=3
"""The coordinate-system handle: ``Coordsys`` and the world, ``WCS``.

A ``Coordsys`` is a handle onto a backend ``Node`` (see ``_node``); the world
coordinate system is a handle with no backend.  Handles are cheap; identity,
moves and locks live in the node, so every linked handle sees them.
"""

cimport cython
cimport numpy as cnp
from cpython.mem cimport PyMem_RawFree
from libc.math cimport isfinite
from libc.stdint cimport uintptr_t
from libc.string cimport memcpy

from ninpos._kernels cimport (
    POS_AFFINE3,
    POS_ERR_EXTRAPOLATION,
    POS_OK,
    POS_RIGID2,
    POS_RIGID3,
    tf_check,
    tf_identity,
    tf_invert,
)
from ninpos._node cimport (
    POS_HISTORY_DEFAULT_CACHE_TIME,
    POS_KEY_WIDTH,
    Node,
    node_attach,
    node_clone,
    node_copy_history,
    node_depth,
    node_history,
    node_lock,
    node_map,
    node_map_at,
    node_new,
    node_path,
    node_set_local,
    node_set_parent,
    node_tf_at,
    node_unlock,
    node_walk,
    pos_history,
    pos_history_append_reserved,
    pos_history_clear,
    pos_history_insert,
    pos_history_insert_series,
    pos_history_prune,
    pos_history_reserve_n,
    pos_hop,
    pos_node,
    pos_path_latest,
    pos_sample_key,
    pos_series_appends,
)
from ninpos._status cimport (
    POS_NO_HOP_LIMIT,
    POS_OFFSET_DEFAULT_HOP_LIMIT,
    as_cache_time,
    as_hop_limit,
    as_stamp,
    raise_extrapolation,
    raise_status,
)

import numpy as np

from ninpos.errors import ExtrapolationError
from ninpos.traits cimport Traits, as_real_f64, check_same_traits, traits_of_kind

from ninpos.traits import Rigid3

cnp.import_array()

__all__ = ["NO_HOP_LIMIT", "Coordsys", "WCS", "WCS_t", "pos_offset_default_hop_limit"]

#: Default ``hop_limit`` of every walk; set at build time from the environment
#: variable (and C macro) ``POS_OFFSET_DEFAULT_HOP_LIMIT``.
pos_offset_default_hop_limit = POS_OFFSET_DEFAULT_HOP_LIMIT

#: ``hop_limit=NO_HOP_LIMIT``: walks without a limit.  The one spelling of
#: "no limit": the C ``POS_NO_HOP_LIMIT`` (ninpos/src/pos_defaults.h), the
#: largest C long on every platform.
NO_HOP_LIMIT = POS_NO_HOP_LIMIT

cdef Py_hash_t _WCS_HASH = 0x5EED_0C5  # any constant: all WCS handles are equal
cdef unsigned int _WITH_EMPTY = 1      # sentinel bit at the bottom of the with-stack


# The value classes (CoordValue, CoordCloud) belong to the Python layer,
# ``ninpos.values``, which registers them here when it is imported (as
# ``import ninpos`` does): the core never imports the layer above it.
cdef tuple _value_classes = (None, None)


def _register_value_classes(value_cls, cloud_cls):
    """Called once by ``ninpos.values``: the classes behind ``cs.point``,
    ``cs.vector``, ``cs.origin`` and ``cs.cloud``."""
    global _value_classes
    _value_classes = (value_cls, cloud_cls)


cdef Traits coordsys_traits(Coordsys cs):
    # Invariant: cs._kind == cs.node.c.kind whenever there is a node.
    return traits_of_kind(cs._kind)


cdef Coordsys coordsys_from_node(Node node, int kind):
    cdef Coordsys cs = Coordsys.__new__(Coordsys)
    cs.node = node
    cs._kind = node.c.kind if node is not None else kind
    return cs


cdef Coordsys coordsys_linked(Coordsys cs):
    """``cs.linked_copy()``, without the method call for a plain Coordsys."""
    if type(cs) is Coordsys:
        return coordsys_from_node(cs.node, cs._kind)
    return cs.linked_copy()


cdef inline bint is_wcs_sentinel(object x):
    """True for ``WCS`` itself: a world that takes the other operand's traits."""
    return type(x) is WCS_t


cdef int ends_kind(object a, object b) noexcept:
    """Traits id of a pair of ends: ``WCS`` takes the other end's (Rigid3 if none)."""
    if isinstance(a, Coordsys) and not is_wcs_sentinel(a):
        return (<Coordsys>a)._kind
    if isinstance(b, Coordsys) and not is_wcs_sentinel(b):
        return (<Coordsys>b)._kind
    return POS_RIGID3


cdef Coordsys as_coordsys(object x, str what, int kind):
    """``x`` as a handle: a Coordsys as is; ``WCS`` or None as the world of ``kind``."""
    if type(x) is Coordsys:
        return <Coordsys>x
    if x is None or is_wcs_sentinel(x):
        return coordsys_from_node(None, kind)
    if isinstance(x, Coordsys):
        return <Coordsys>x
    raise TypeError(f"{what} must be a Coordsys or WCS, got {type(x).__name__}")


cdef Coordsys as_end(object x, object other, str what):
    """End ``x`` of a map between ``x`` and ``other``, as a handle: ``WCS`` is
    the world of ``other``'s traits (Rigid3 when both are worlds)."""
    if type(x) is Coordsys:   # the common case, without a traits look-up
        return <Coordsys>x
    return as_coordsys(x, what, ends_kind(x, other))


cdef int coordsys_walk(Coordsys cs, long hop_limit, double* out) except -1:
    """``out`` = transform from ``cs`` to the world (``hop_limit`` checked >= 0)."""
    if cs.node is None:
        tf_identity(out)
        return 0
    cdef int rc = node_walk(&cs.node.c, hop_limit, out)
    if rc != POS_OK:
        raise_status(rc, hop_limit, "tf_to_WCS")
    return 0


cdef int coordsys_check_kinds(Coordsys src, Coordsys dst) except -1:
    """``TypeError`` unless ``src`` and ``dst`` share traits (every map checks)."""
    return check_same_traits(src._kind, dst._kind, "cannot map")


cdef int coordsys_map(Coordsys src, Coordsys dst, long hop_limit, double* out) except -1:
    """``out`` = transform from ``src`` to ``dst`` (through their common ancestor;
    ``hop_limit`` checked >= 0)."""
    coordsys_check_kinds(src, dst)
    cdef pos_node* a = &src.node.c if src.node is not None else NULL
    cdef pos_node* b = &dst.node.c if dst.node is not None else NULL
    cdef int rc = node_map(a, b, src._kind, hop_limit, out)
    if rc != POS_OK:
        raise_status(rc, hop_limit, "mapCS")
    return 0


cdef Node hop_node(Coordsys src, Coordsys dst, Py_ssize_t na, Py_ssize_t i):
    """The node of hop ``i`` of the path from ``src`` to ``dst`` (node_path)."""
    cdef Node n = src.node
    if i >= na:
        n = dst.node
        i -= na
    while i > 0:
        n = n.parent
        i -= 1
    return n


cdef int hop_extrapolation(Coordsys src, Coordsys dst, Py_ssize_t na, Py_ssize_t i,
                           const pos_hop* hops, double stamp, str what) except -1:
    """``ExtrapolationError``: hop ``i`` of the path holds no data at ``stamp``."""
    raise_extrapolation(what, hop_node(src, dst, na, i).name, stamp, hops[i].oldest,
                        hops[i].newest)


cdef object hop_label(Node n):
    return repr(n.name) if n.name is not None else "<unnamed>"


cdef object coordsys_map_at(Coordsys src, Coordsys dst, long hop_limit, object stamp,
                            str what, double* out):
    """``out`` = transform from ``src`` to ``dst`` at ``stamp`` (a number or
    ``"latest"``): each node on the path contributes its transform at that
    time, locks play no part.  Returns the stamp used (a float), or None for
    ``"latest"`` on a path without samples (the present, which is then the
    walk of the nodes' static transforms).  ``out`` is unchanged on error.

    Runs with the GIL held: the path is read in place, with no copy (a
    single look-up is shorter than the copy would be).
    """
    coordsys_check_kinds(src, dst)
    cdef double t = 0.0
    cdef bint latest = False
    if isinstance(stamp, str):
        if stamp != "latest":
            raise ValueError(f"{what}: stamp must be a number of seconds or \"latest\", "
                             f"got {stamp!r}")
        latest = True
    else:
        t = as_stamp(stamp, "stamp")
    cdef pos_node* a = &src.node.c if src.node is not None else NULL
    cdef pos_node* b = &dst.node.c if dst.node is not None else NULL
    cdef pos_hop buf[32]
    cdef pos_hop* hops = buf
    cdef Py_ssize_t na = 0, nb = 0, failed = 0, i, lo_i = 0, hi_i = 0
    cdef int rc, have = 0
    rc = node_path(a, b, hop_limit, buf, 32, &hops, &na, &nb)
    if rc != POS_OK:
        raise_status(rc, hop_limit, what)
    try:
        if latest:
            rc = pos_path_latest(hops, na + nb, &t, &have)
            if rc == POS_ERR_EXTRAPOLATION:
                for i in range(na + nb):
                    if hops[i].n == 0:
                        continue
                    # The empty-hop guard first: an empty hop's range is not read.
                    if hops[hi_i].n == 0 or hops[i].newest < hops[hi_i].newest:
                        hi_i = i
                    if hops[lo_i].n == 0 or hops[i].oldest > hops[lo_i].oldest:
                        lo_i = i
                raise ExtrapolationError(
                    f"{what}: stamp=\"latest\": the histories on the path share no time: "
                    f"frame {hop_label(hop_node(src, dst, na, hi_i))} ends at "
                    f"{hops[hi_i].newest!r}, before frame "
                    f"{hop_label(hop_node(src, dst, na, lo_i))} starts at "
                    f"{hops[lo_i].oldest!r}")
        rc = node_map_at(hops, na, nb, t, src._kind, out, &failed)
        if rc == POS_ERR_EXTRAPOLATION:
            hop_extrapolation(src, dst, na, failed, hops, t, what)
        if rc != POS_OK:
            raise_status(rc, hop_limit, what)
    finally:
        if hops != buf:
            PyMem_RawFree(hops)
    if latest and not have:
        return None
    return t


cdef object tfs_from_c(int kind, const double* m, Py_ssize_t n, object out):
    """``n`` transforms (16 doubles each) as an ``(n,) + tf_shape`` array of
    ``kind`` (a new one, or written into ``out``, checked by the caller)."""
    cdef cnp.ndarray full = np.empty((n, 16), dtype=np.float64)
    if n:
        memcpy(cnp.PyArray_DATA(full), m, n * 16 * sizeof(double))
    if kind == POS_RIGID3 or kind == POS_AFFINE3:
        res = full.reshape(n, 4, 4)
    elif kind == POS_RIGID2:
        res = full[:, _RIGID2_ENTRIES].reshape(n, 3, 3)
    else:
        res = full[:, _OFFSET3_ENTRIES]
    if out is None:
        return res
    out[...] = res
    return out


cdef object _series_arrays(Traits tr, object stamps, object tfs):
    """``(stamps, tfs)`` of a series as C-contiguous float64 arrays, ``(T,)``
    and the 4x4 embeddings ``(T, 16)``; None for an empty series.  Shapes
    and dtypes checked, values not yet (``_series_check``)."""
    st = as_real_f64(stamps, "set_tf_series: stamps")
    if st.ndim != 1:
        raise ValueError(f"set_tf_series: stamps must be 1-D, got shape {st.shape}")
    cdef Py_ssize_t T = st.shape[0]
    cdef tuple shape = (T,) + tr.tf_shape
    m = as_real_f64(tfs, "set_tf_series: tfs")
    if m.shape != shape:
        if T == 0 and m.size == 0:
            return None
        raise ValueError(f"set_tf_series: tfs of {tr.name} must have shape {shape} "
                         f"(stamps has {T}), got {m.shape}")
    if T == 0:
        return None
    return st, _series_embed(m, tr.kind, T)


cdef extern from "ninpos/src/pos_rotations.h":
    # streaming stores of 4x4 stacks larger than the caches
    const Py_ssize_t POS_STREAM_MIN
    void pos_store16(double* dst, const double* src, int stream) noexcept nogil
    void pos_stream_end() noexcept nogil


cdef int _series_check(Traits tr, const double* t, const double* d, Py_ssize_t T,
                       double* stamps_to, double* tfs_to, double* keys_to) except -1:
    """``ValueError`` naming the first bad index (its stamp checked before its
    transform).  With the ``*_to`` pointers (room for ``T`` samples), each
    checked sample's stamp, transform and interpolation key are written
    there in the same pass, while the transform is in cache (a series larger
    than the caches with streaming stores, as the transform builders)."""
    cdef Py_ssize_t k
    cdef int rc
    cdef int stream = T >= POS_STREAM_MIN
    try:
        for k in range(T):
            if not isfinite(t[k]):
                raise ValueError(f"set_tf_series: stamps[{k}] is not finite ({t[k]!r})")
            rc = tf_check(d + 16 * k, tr.kind)
            if rc != POS_OK:
                raise_status(rc, 0, f"set_tf_series: tfs[{k}] of {tr.name}", d + 16 * k)
            if tfs_to != NULL:
                stamps_to[k] = t[k]
                pos_store16(tfs_to + 16 * k, d + 16 * k, stream)
                pos_sample_key(tr.kind, d + 16 * k, keys_to + POS_KEY_WIDTH * k)
    finally:
        if stream and tfs_to != NULL:
            pos_stream_end()
    return 0


def _check_tf_series(Traits traits, stamps, tfs):
    """What ``Coordsys.set_tf_series`` checks, without recording: raises as
    it would; returns the number of samples.  (``Frames.set_series`` checks
    a series before it creates or moves a frame.)"""
    arrays = _series_arrays(traits, stamps, tfs)
    if arrays is None:
        return 0
    st, full = arrays
    _series_check(traits, <const double*>cnp.PyArray_DATA(<cnp.ndarray>st),
                  <const double*>cnp.PyArray_DATA(<cnp.ndarray>full),
                  (<cnp.ndarray>st).shape[0], NULL, NULL, NULL)
    return (<cnp.ndarray>st).shape[0]


cdef cnp.ndarray _series_embed(object m, int kind, Py_ssize_t T):
    """The ``T`` transforms ``m`` of ``kind`` as their 4x4 embeddings, ``(T, 16)``
    (``m`` itself when it is 4x4), as ``Traits.tf_to_c`` embeds one."""
    if kind == POS_RIGID3 or kind == POS_AFFINE3:
        return <cnp.ndarray>m.reshape(T, 16)
    cdef cnp.ndarray full = np.zeros((T, 16), dtype=np.float64)
    full[:, 0] = 1.0
    full[:, 5] = 1.0
    full[:, 10] = 1.0
    full[:, 15] = 1.0
    if kind == POS_RIGID2:           # [[a b x] [c d y] [0 0 1]] -> rotation about z
        full[:, [0, 1, 3, 4, 5, 7, 12, 13, 15]] = m.reshape(T, 9)
    else:                            # Offset3: [I | t]
        full[:, [3, 7, 11]] = m
    return full


_RIGID2_ENTRIES = np.array([0, 1, 3, 4, 5, 7, 12, 13, 15])
_OFFSET3_ENTRIES = np.array([3, 7, 11])


@cython.no_gc
@cython.freelist(16)
cdef class Coordsys:
    """A coordinate system: a handle onto a backend node, or the world (WCS).

    Parameters
    ----------
    parent : Coordsys, WCS or None
        With ``tf``: the parent of the new coordinate system (None or ``WCS``:
        the world).  Without ``tf``: the coordinate system to copy (None or
        ``WCS``: a WCS handle).
    tf : array_like, optional
        Local transform, from the new coordinate system to ``parent`` (the
        pose of the child in the parent), in the traits' ``tf_data_type``;
        validated by the traits.
    name : str, optional
        Stored in the backend (seen through every linked handle).
    traits : Traits, optional
        Backend of a coordinate system made under the world (default
        ``Rigid3``); with a node or WCS-handle parent it must match the
        parent's.

    Raises
    ------
    TypeError
        ``parent``, ``name`` or ``traits`` of the wrong type; ``traits``
        other than a ``parent``'s given with ``tf``; ``name=`` or
        ``traits=`` given to the copy constructor (``Coordsys(other)``, other
        a node or a WCS handle, without ``tf``), whatever ``traits`` is: the
        message names the two ways out, ``Coordsys(parent, tf, name=...)``
        for a child and ``Coordsys(other)`` for a copy.
    ValueError
        A bad ``tf`` (see the traits), or ``name=`` for a WCS handle
        (``Coordsys(WCS, name=...)``: the world holds no name).

    Notes
    -----
    ``Coordsys(other)`` and ``copy.copy(other)`` clone the backend: same
    parent, local transform and name, unlocked, and *not* equal to ``other``.
    ``other.linked_copy()`` makes a second handle on the same backend, equal
    to ``other``.  ``copy.deepcopy`` clones the backends of the whole chain up
    to the world.

    The convention: a transform from A to B maps coordinates expressed in A to
    the same point expressed in B, ``p_B = T @ p_A``;
    ``tf_to_WCS(child) == tf_to_WCS(parent) @ child.tf``.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos import Coordsys, WCS, transforms
    >>> base = Coordsys(WCS, transforms.translation([1.0, 0.0, 0.0]), name="base")
    >>> tool = Coordsys(base, transforms.translation([0.0, 2.0, 0.0]), name="tool")
    >>> tool.tf_to_WCS()[:3, 3]
    array([1., 2., 0.])
    >>> tool.origin_to(base)
    array([0., 2., 0.])
    >>> tool.linked_copy() == tool, Coordsys(tool) == tool
    (True, False)
    """

    def __cinit__(self):
        self.node = None
        self._kind = POS_RIGID3
        self._with_stack = _WITH_EMPTY

    def __init__(self, parent=None, tf=None, *, name=None, traits=None):
        cdef Traits tr
        cdef Coordsys p
        cdef double m[16]
        if traits is not None and not isinstance(traits, Traits):
            raise TypeError(f"traits must be a ninpos.traits.Traits, got {type(traits).__name__}")
        if name is not None and not isinstance(name, str):
            raise TypeError(f"name must be a str or None, got {type(name).__name__}")
        if parent is not None and not isinstance(parent, Coordsys):
            raise TypeError(f"parent must be a Coordsys or WCS, got {type(parent).__name__}")

        if isinstance(parent, Coordsys) and not is_wcs_sentinel(parent):
            p = <Coordsys>parent
            if tf is None and (name is not None or traits is not None):
                # A copy constructor given options of a new child, whatever
                # ``traits`` is (a mismatch is not a child at the identity).
                raise TypeError(
                    "Coordsys(other, name=..., traits=...) without tf would copy other; "
                    "make a child with Coordsys(parent, tf, name=...), or a copy "
                    "with Coordsys(other)")
            if traits is not None and traits is not coordsys_traits(p):
                raise TypeError(f"traits={traits!r} does not match the parent's traits "
                                f"{coordsys_traits(p)!r}")
            tr = coordsys_traits(p)
        else:
            p = None
            tr = <Traits>(traits if traits is not None else Rigid3)

        if tf is None:
            # A copy of ``parent`` (or a WCS handle).
            if p is None or p.node is None:
                if name is not None:
                    raise ValueError("a WCS handle has no backend to hold a name")
                self._kind = tr.kind
                return
            self.node = node_clone(p.node)
            self._kind = tr.kind
            return

        tr.tf_to_c(tf, m, "tf")
        self.node = node_new(p.node if p is not None else None, tr.kind, m, name)
        self._kind = tr.kind

    # -- identity and copies -----------------------------------------------------------

    def __eq__(self, other):
        if isinstance(other, Coordsys):
            return self.node is (<Coordsys>other).node
        return NotImplemented

    def __hash__(self):
        if self.node is None:
            return _WCS_HASH
        return hash(<uintptr_t><void*>self.node)

    def linked_copy(self):
        """A new handle on the same backend: equal to ``self``; moves, renames and
        locks through either are seen through both."""
        cdef Coordsys cs = type(self).__new__(type(self))
        cs.node = self.node
        cs._kind = self._kind
        return cs

    def __copy__(self):
        return type(self)(self)

    def __deepcopy__(self, memo):
        """Clone the backends of ``self`` and all its ancestors (memo-aware).

        Iterative, so chains of any depth copy; copies start unlocked and keep
        their histories and ``cache_time``.
        """
        if id(self) in memo:
            return memo[id(self)]
        cdef list chain = []
        cdef Node n = self.node
        while n is not None and id(n) not in memo:
            chain.append(n)
            n = n.parent
        cdef Node parent = memo[id(n)] if n is not None else None
        cdef Node clone
        for n in reversed(chain):
            clone = node_new(parent, n.c.kind, n.c.local, n.name)
            node_copy_history(clone, n)
            memo[id(n)] = clone
            parent = clone
        cdef Coordsys cs = type(self).__new__(type(self))
        cs.node = memo[id(self.node)] if self.node is not None else None
        cs._kind = self._kind
        memo[id(self)] = cs
        return cs

    def __reduce__(self):
        # The whole chain as a flat list of nodes (root first): no recursion
        # in pickle for deep chains, and the pickle memo keeps nodes shared by
        # several handles shared, so linked handles come back linked.
        cdef list chain = []
        cdef Node n = self.node
        while n is not None:
            chain.append(n)
            n = n.parent
        chain.reverse()
        return (_restore_handle, (type(self), self._kind, chain))

    # -- traversal ---------------------------------------------------------------------

    def tf_to_WCS(self, *, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT, out=None, stamp=None):
        """Transform from this coordinate system to the world.

        Walks the tree up to the world, or to the first locked node (whose
        cached world transform ends the walk).  With a ``stamp``, each node
        contributes its transform at that time (``tf_at``) and locks are not
        used; ``stamp="latest"`` is the newest time at which every node with
        samples on the way has data (see ``ninpos.mapCS``).

        Parameters
        ----------
        hop_limit : int, optional
            Most hops allowed (one per node multiplied in; keyword only);
            default ``pos_offset_default_hop_limit``.
        out : ndarray, optional
            C-contiguous float64 array of ``tf_shape`` to write into.
        stamp : float or "latest", optional
            The time (float seconds) of a stamped walk; None: the present.

        Returns
        -------
        ndarray
            The traits' ``tf_data_type`` (``out`` if given).

        Raises
        ------
        HopLimitExceededError
            The walk needed more than ``hop_limit`` hops.
        ExtrapolationError
            A node on the way holds no data at ``stamp`` (``out`` untouched).
        """
        cdef double m[16]
        cdef long limit = as_hop_limit(hop_limit)
        if stamp is None:
            coordsys_walk(self, limit, m)
        else:
            coordsys_map_at(self, coordsys_from_node(None, self._kind), limit, stamp,
                            "tf_to_WCS", m)
        return coordsys_traits(self).tf_from_c(m, out)

    def tf_from_WCS(self, *, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT, out=None, stamp=None):
        """Transform from the world to this coordinate system:
        ``traits.invert_tf(self.tf_to_WCS(hop_limit=hop_limit, stamp=stamp))``.

        Parameters
        ----------
        hop_limit : int, optional
            Most hops allowed (keyword only); default
            ``pos_offset_default_hop_limit``.
        out : ndarray, optional
            C-contiguous float64 array of ``tf_shape`` to write into.
        stamp : float or "latest", optional
            The time of a stamped walk, as for ``tf_to_WCS``; None: the
            present.

        Returns
        -------
        ndarray
            The traits' ``tf_data_type`` (``out`` if given).

        Raises
        ------
        HopLimitExceededError
            The walk needed more than ``hop_limit`` hops.
        ExtrapolationError
            A node on the way holds no data at ``stamp`` (``out`` untouched).
        ValueError
            The world pose is singular (an Affine3 tree).
        """
        cdef double m[16]
        cdef long limit = as_hop_limit(hop_limit)
        if stamp is None:
            coordsys_walk(self, limit, m)
        else:
            coordsys_map_at(self, coordsys_from_node(None, self._kind), limit, stamp,
                            "tf_from_WCS", m)
        if tf_invert(m, m, self._kind) != POS_OK:
            raise ValueError("tf_from_WCS: the world pose is singular (not invertible)")
        return coordsys_traits(self).tf_from_c(m, out)

    def origin(self):
        """The origin of this coordinate system, as a ``CoordValue`` in it."""
        return _value_classes[0](self)

    def origin_to(self, in_cs, *, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT):
        """The origin of this coordinate system expressed in ``in_cs``, as a raw
        quantity: ``mapCS(self, in_cs)(traits.zero())``."""
        cdef double m[16]
        cdef double p[3]
        coordsys_map(self, as_coordsys(in_cs, "in_cs", self._kind), as_hop_limit(hop_limit), m)
        p[0] = m[3]
        p[1] = m[7]
        p[2] = m[11]
        return coordsys_traits(self).q_from_c(p)

    # -- locking -----------------------------------------------------------------------

    def lock(self, *, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT):
        """Cache ``tf_to_WCS()`` in the backend.

        While locked, every walk that reaches this node (its own, its
        descendants', ``mapCS``, bridges) uses the cached value, even if it or
        its ancestors move.  Locking a locked node keeps its cache.  A WCS
        handle has nothing to cache: locking it does nothing.
        """
        cdef long limit = as_hop_limit(hop_limit)
        if self.node is None:
            return
        cdef int rc = node_lock(&self.node.c, limit)
        if rc != POS_OK:
            raise_status(rc, limit, "lock")

    def try_lock(self):
        """``lock()``, returning True (the Lockable requirement)."""
        self.lock()
        return True

    def unlock(self):
        """Clear the cache set by ``lock()``; does nothing if not locked."""
        if self.node is not None:
            node_unlock(&self.node.c)

    @property
    def locked(self):
        """True while the backend holds a cached world transform."""
        return self.node is not None and self.node.c.locked != 0

    def __enter__(self):
        # Push the state found, so that __exit__ restores it: a block entered
        # on a locked node leaves it locked.
        if self._with_stack >> 31:
            raise RuntimeError("with-blocks on one Coordsys handle nest at most 31 deep")
        cdef bint was_locked = self.locked
        self.lock()
        self._with_stack = (self._with_stack << 1) | was_locked
        return self

    def __exit__(self, exc_type, exc, tb):
        if self._with_stack == _WITH_EMPTY:
            return False
        cdef bint was_locked = self._with_stack & 1
        self._with_stack >>= 1
        if not was_locked:
            self.unlock()
        return False

    # -- the backend's state -----------------------------------------------------------

    @property
    def tf(self):
        """Local transform (this coordinate system -> its parent), a new
        read-only array.

        Setting it moves the coordinate system, as seen through every linked
        handle; the value is validated by the traits, and a rejected value
        changes nothing.  A WCS handle's ``tf`` is the identity and cannot be
        set.
        """
        cdef double m[16]
        cdef cnp.ndarray a
        if self.node is None:
            tf_identity(m)
            a = coordsys_traits(self).tf_from_c(m, None)
        else:
            a = coordsys_traits(self).tf_from_c(self.node.c.local, None)
        # Read-only: ``cs.tf[0, 3] = 1.0`` raises instead of silently changing
        # a copy (set the whole transform to move the coordinate system).
        cnp.PyArray_CLEARFLAGS(a, cnp.NPY_ARRAY_WRITEABLE)
        return a

    @tf.setter
    def tf(self, value):
        cdef double m[16]
        if self.node is None:
            raise ValueError("cannot set tf of a WCS handle: the world does not move")
        coordsys_traits(self).tf_to_c(value, m, "tf")
        node_set_local(self.node, m)

    @property
    def parent(self):
        """A handle on the parent (equal to it), a WCS handle at the root, or
        None for a WCS handle."""
        if self.node is None:
            return None
        return coordsys_from_node(self.node.parent, self._kind)

    def set_parent(self, parent, *, keep_world=False):
        """Move this coordinate system under ``parent`` (a Coordsys or WCS).

        Parameters
        ----------
        parent : Coordsys or WCS
        keep_world : bool, optional
            Keep the world pose (``tf_to_WCS()``) by recomputing the local
            transform; by default the local transform is kept.

        Raises
        ------
        ValueError
            ``self`` is a WCS handle, or the change would make a cycle.
        TypeError
            ``parent`` has other traits or is not a coordinate system.
        """
        cdef Coordsys p = as_coordsys(parent, "parent", self._kind)
        if self.node is None:
            raise ValueError("a WCS handle has no parent to set")
        check_same_traits(self._kind, p._kind, "cannot re-parent")
        node_set_parent(self.node, p.node, keep_world)

    # -- time ------------------------------------------------------------------------

    def set_tf(self, tf, *, stamp):
        """Record the sample ``(stamp, tf)`` of the local transform.

        ``tf`` is validated like ``cs.tf = tf``; ``stamp`` (keyword only) is
        a finite number of seconds.  Samples may arrive in any order; a sample at a stamp held
        already replaces it.  When ``stamp`` is the newest so far, ``cs.tf``
        becomes ``tf`` too.  Samples more than ``cache_time`` older than the
        newest are dropped when a newer one arrives, and a sample that old on
        arrival is not recorded.  A rejected call changes nothing.

        Returns
        -------
        bool
            True when the sample was recorded, False when it was too old.

        Raises
        ------
        ValueError
            A bad ``tf``, a NaN or infinite ``stamp``, or a WCS handle.
        """
        cdef double m[16]
        cdef int where = 0
        if self.node is None:
            raise ValueError("cannot record samples on a WCS handle: the world does not move")
        coordsys_traits(self).tf_to_c(tf, m, "tf")
        cdef double t = as_stamp(stamp, "stamp")
        cdef pos_history* h = node_history(self.node)
        cdef int rc = pos_history_insert(h, t, m, self._kind, &where)
        if rc != POS_OK:
            raise_status(rc, 0, "set_tf")
        if where == 1:
            node_set_local(self.node, m)
        return where >= 0

    def set_tf_series(self, stamps, tfs):
        """Record the samples ``(stamps[k], tfs[k])``, ``k < T``, in one call.

        The same as ``T`` calls of ``set_tf(tfs[k], stamp=stamps[k])`` in that
        order: samples may come in any order, a later one at a stamp held
        replaces it, a sample more than ``cache_time`` older than the newest
        is not recorded, and ``cs.tf`` follows the newest.  Everything is
        checked before anything is recorded: a rejected call changes nothing.
        An empty series does nothing.

        Parameters
        ----------
        stamps : array_like, shape (T,)
            Finite times in float seconds (integers and floats).
        tfs : array_like, shape (T,) + traits.tf_shape
            Local transforms, each validated as ``cs.tf = tf`` validates it.

        Returns
        -------
        int
            The number of samples recorded (those not too old on arrival).

        Raises
        ------
        ValueError
            A WCS handle, shapes that do not match, or the first index ``k``
            whose stamp is NaN or infinite or whose transform is refused (the
            message names ``stamps[k]`` or ``tfs[k]``).
        TypeError
            Non-numeric stamps or transforms.
        """
        cdef Traits tr = coordsys_traits(self)
        if self.node is None:
            raise ValueError("cannot record samples on a WCS handle: the world does not move")
        arrays = _series_arrays(tr, stamps, tfs)
        if arrays is None:
            return 0
        st, full = arrays
        cdef Py_ssize_t T = (<cnp.ndarray>st).shape[0]
        cdef const double* t = <const double*>cnp.PyArray_DATA(<cnp.ndarray>st)
        cdef double* d = <double*>cnp.PyArray_DATA(<cnp.ndarray>full)
        cdef Py_ssize_t newest = T - 1, recorded = T, end
        # Room first (more capacity changes nothing seen).  A series that only
        # appends (the common case: a log, a bag) is checked straight into the
        # slots it will fill, stamp, transform and interpolation key written
        # while the transform is in cache, then joins the history at once.
        cdef pos_history* h = node_history(self.node)
        cdef int rc = pos_history_reserve_n(h, T)
        if rc != POS_OK:
            raise_status(rc, 0, "set_tf_series")
        if pos_series_appends(h, t, T):
            end = h.start + h.n
            _series_check(tr, t, d, T, h.stamps + end, h.tfs + 16 * end,
                          h.keys + POS_KEY_WIDTH * end)
            pos_history_append_reserved(h, T, tr.kind)
        else:
            _series_check(tr, t, d, T, NULL, NULL, NULL)
            rc = pos_history_insert_series(h, t, d, NULL, T, tr.kind, &newest, &recorded)
            if rc != POS_OK:
                raise_status(rc, 0, "set_tf_series")
        if newest >= 0:
            node_set_local(self.node, d + 16 * newest)
        return recorded

    @property
    def cache_time(self):
        """Seconds of history kept behind the newest sample (default 10.0,
        as tf2; ``float("inf")`` keeps every sample, 0 only the newest).

        Setting it drops at once the samples it no longer covers; NaN or a
        negative value raises ``ValueError``.  A WCS handle keeps no history.
        """
        if self.node is None or self.node.c.history == NULL:
            return POS_HISTORY_DEFAULT_CACHE_TIME
        return self.node.c.history.cache_time

    @cache_time.setter
    def cache_time(self, value):
        if self.node is None:
            raise ValueError("a WCS handle keeps no history")
        cdef double v = as_cache_time(value)
        cdef pos_history* h = node_history(self.node)
        h.cache_time = v
        pos_history_prune(h)

    def history(self):
        """The samples held: ``(stamps, tfs)``, copies, stamps ascending
        ``(n,)``, ``tfs`` of shape ``(n,) + traits.tf_shape``."""
        cdef pos_history* h = self.node.c.history if self.node is not None else NULL
        cdef Py_ssize_t n = h.n if h != NULL else 0
        cdef cnp.ndarray stamps = np.empty(n, dtype=np.float64)
        if n:
            memcpy(cnp.PyArray_DATA(stamps), h.stamps + h.start, n * sizeof(double))
            return stamps, tfs_from_c(self._kind, h.tfs + 16 * h.start, n, None)
        return stamps, tfs_from_c(self._kind, NULL, 0, None)

    def clear_history(self):
        """Drop every sample; ``cs.tf`` and ``cache_time`` are unchanged."""
        if self.node is not None and self.node.c.history != NULL:
            pos_history_clear(self.node.c.history)

    def tf_at(self, stamp):
        """The local transform (this -> parent) at ``stamp``.

        A node with no samples is static: its ``tf`` at any time.  At a
        sample, that sample exactly; between two, interpolated: Rigid3
        translation linear and rotation by slerp on the shorter path, Rigid2
        the angle the shorter way round, Offset3 linear, Affine3 entry by
        entry.  A single sample answers only its own stamp.

        Raises
        ------
        ExtrapolationError
            ``stamp`` is outside ``[oldest, newest]`` of the samples held.
        ValueError
            ``stamp`` is NaN or infinite.
        """
        cdef double m[16]
        cdef double t = as_stamp(stamp, "stamp")
        cdef pos_history* h
        if self.node is None:
            tf_identity(m)
        elif node_tf_at(&self.node.c, t, m) != POS_OK:
            h = self.node.c.history
            raise_extrapolation("tf_at", self.node.name, t, h.stamps[h.start],
                                h.stamps[h.start + h.n - 1])
        return coordsys_traits(self).tf_from_c(m, None)

    @property
    def name(self):
        """Optional name stored in the backend (None for a WCS handle)."""
        return self.node.name if self.node is not None else None

    @name.setter
    def name(self, value):
        if self.node is None:
            raise ValueError("a WCS handle has no backend to hold a name")
        if value is not None and not isinstance(value, str):
            raise TypeError(f"name must be a str or None, got {type(value).__name__}")
        self.node.name = value

    @property
    def traits(self):
        """The backend's traits (``Rigid3``, ``Affine3``, ``Offset3``, ``Rigid2``)."""
        return coordsys_traits(self)

    @property
    def is_wcs(self):
        """True for a WCS handle (no backend)."""
        return self.node is None

    @property
    def depth(self):
        """Number of nodes from this coordinate system up to the world (0 for WCS)."""
        return node_depth(&self.node.c) if self.node is not None else 0

    # -- values ------------------------------------------------------------------------

    def point(self, q=None, *, stamp=None):
        """A point in this coordinate system (``CoordValue``), measured at
        ``stamp`` (None: the present)."""
        return _value_classes[0](self, q, stamp=stamp)

    def vector(self, v=None, *, stamp=None):
        """A free vector in this coordinate system (``CoordValue``, rotated but
        never translated when mapped), measured at ``stamp``."""
        return _value_classes[0](self, v, vector=True, stamp=stamp)

    def cloud(self, array, *, vector=False, stamp=None):
        """N points (or free vectors) in this coordinate system (``CoordCloud``),
        measured at ``stamp``; the ``(N, d)`` float32/float64 array is kept
        without a copy."""
        return _value_classes[1](self, array, vector=vector, stamp=stamp)

    def __repr__(self):
        cdef str tname = coordsys_traits(self).name
        if self.node is None:
            return f"<Coordsys WCS {tname}>"
        n = self.node
        parent = n.parent
        if parent is None:
            pname = "WCS"
        elif parent.name is not None:
            pname = repr(parent.name)
        else:
            pname = "<unnamed>"
        label = repr(n.name) if n.name is not None else "<unnamed>"
        state = "locked" if n.c.locked else "unlocked"
        return f"<Coordsys {label} parent={pname} {tname} {state}>"


class WCS_t(Coordsys):
    """Type of ``WCS``, the world coordinate system.

    ``WCS`` is a WCS handle in every respect (no backend: ``tf_to_WCS()`` is
    the identity, ``WCS.point(q)``, ``WCS.cloud(a)``, ``WCS.depth == 0``,
    ``WCS.tf = ...`` raises ``ValueError``) and takes no new attributes.  Where
    a coordinate system is expected, ``WCS`` stands for the world of the other
    operand's traits (Rigid3 when there is none), so ``mapCS(rigid2_cs, WCS)``
    works; on its own it is a Rigid3 WCS handle.  It equals every WCS handle.
    ``WCS_t()`` returns ``WCS``.
    """

    __slots__ = ()
    _instance = None

    def __new__(cls):
        if WCS_t._instance is None:
            WCS_t._instance = Coordsys.__new__(WCS_t)
        return WCS_t._instance

    def __init__(self):
        pass

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self

    def __reduce__(self):
        return "WCS"

    def __repr__(self):
        return "WCS"


WCS = WCS_t()


def _restore_handle(cls, int kind, list chain):
    """Unpickle a handle: link the chain's nodes (root first) and wrap the leaf."""
    cdef Node parent = None
    cdef Node n
    # ``kind`` indexes the traits table unchecked later: refuse a corrupt one
    # here rather than read out of bounds.
    if kind < POS_RIGID3 or kind > POS_RIGID2 or not isinstance(cls, type) \
            or not issubclass(cls, Coordsys):
        raise ValueError("corrupt pickled ninpos handle")
    for n in chain:
        if n.c.kind != kind:
            raise ValueError("corrupt pickled ninpos chain: mixed traits")
        if n.c.parent == NULL and n.parent is None:
            node_attach(n, parent)   # nodes are new: no cycle possible
        elif n.parent is not parent:
            raise ValueError("corrupt pickled ninpos chain")
        parent = n
    cdef Coordsys cs = Coordsys.__new__(cls)
    cs.node = parent
    cs._kind = kind
    return cs
