# cython: language_level=3
"""Transforms between two coordinate systems: ``mapCS`` and ``CoordTf``."""

cimport cython
cimport numpy as cnp
from cpython.exc cimport PyErr_CheckSignals
from cpython.mem cimport PyMem_RawFree, PyMem_RawMalloc
from libc.math cimport isfinite
from libc.string cimport memcpy

import numpy as np

from ninpos._coordsys cimport (
    Coordsys,
    as_coordsys,
    as_end,
    coordsys_from_node,
    coordsys_check_kinds,
    coordsys_map,
    coordsys_map_at,
    coordsys_traits,
    hop_extrapolation,
    tfs_from_c,
)
from ninpos._node cimport (
    POS_HOP_BLOCK,
    POS_KEY_WIDTH,
    Node,
    node_path,
    pos_hop,
    pos_node,
    pos_path_climb_block,
    pos_simd_level,
    pos_stamps_upper,
)
from ninpos._kernels cimport (
    POS_AFFINE3,
    POS_ERR_EXTRAPOLATION,
    POS_ERR_NOMEM,
    POS_ERR_NONFINITE,
    POS_OK,
    POS_RIGID3,
    tf_apply_point,
    tf_apply_vector,
    tf_compose,
    tf_copy,
    tf_invert,
)
from ninpos._cloud cimport cloud_input, cloud_map
from ninpos._status cimport (
    POS_NO_HOP_LIMIT,
    POS_OFFSET_DEFAULT_HOP_LIMIT,
    as_hop_limit,
    raise_status,
)
from ninpos.traits cimport (Traits, as_real_f64, check_out_f64, check_same_traits, new_f64,
                            traits_of_kind)

from copy import deepcopy

from ninpos._coordsys import WCS
from ninpos._dask import is_dask, map_dask

cnp.import_array()

__all__ = ["mapCS", "CoordTf", "Mapping", "tf_series"]

cdef object _matmul_error(object other):
    """What ``t @ x`` says when it is not ``CoordTf @ CoordTf``."""
    if isinstance(other, Mapping):
        return TypeError("only CoordTf snapshots compose: take bridge.snapshot() first")
    return TypeError("a mapping is not a matrix: use t(x) to map quantities, arrays, "
                     "values or clouds, or t.tf for the matrix (np.asarray(t) also gives it)")


#: mapCS's default ``hop_limit`` object, recognised by identity (no conversion).
cdef object _DEFAULT_HOP_LIMIT = POS_OFFSET_DEFAULT_HOP_LIMIT


def mapCS(a, b, *, hop_limit=_DEFAULT_HOP_LIMIT, stamp=None, src_stamp=None,
          fixed=None):
    """The transform from ``a`` to ``b``, computed now (a snapshot).

    Walks both coordinate systems up only to their lowest common ancestor
    (as tf2 does: fewer operations, and no precision lost to a far-away
    world origin).  Each side counts its own hops up to the ancestor, or to a
    locked node below it, which ends that side's walk at its cached world
    transform.

    Parameters
    ----------
    a, b : Coordsys or WCS
        Source and destination; they must share traits.
    hop_limit : int, optional
        Most hops allowed on each side (keyword only, as every
        ``hop_limit``).
    stamp : float or "latest", optional
        None (default): the present.  A time in float seconds: each node on
        the path contributes its transform at that time (``cs.tf_at``) and
        locks are not used (a lock caches the present).  ``"latest"``: the
        newest time at which every node with samples on the path has data
        (tf2's time 0); on a path without samples, the nodes' present
        transforms, with ``stamp`` None in the result.
    src_stamp, fixed : optional
        Time travel (tf2's advanced look-up), given together with ``stamp``:
        ``mapCS(fixed, b, stamp=stamp) @ mapCS(a, fixed, stamp=src_stamp)``,
        through a frame ``fixed`` that does not move between the two times.

    Returns
    -------
    CoordTf
        Maps coordinates in ``a`` to coordinates in ``b``; its ``stamp`` is
        the time used (the resolved number for ``"latest"``), its
        ``src_stamp`` the time at ``a``'s end.

    Raises
    ------
    TypeError
        ``a`` and ``b`` have different traits, or are not coordinate systems;
        ``src_stamp``/``fixed`` without the other or without ``stamp``.
    HopLimitExceededError
        A side needed more than ``hop_limit`` hops.
    ExtrapolationError
        A node on the path holds no data at the stamp, or, for ``"latest"``,
        the histories on the path share no time.
    ValueError
        A NaN or infinite stamp.

    Examples
    --------
    >>> from ninpos import Coordsys, WCS, mapCS, transforms
    >>> base = Coordsys(WCS, transforms.translation([5.0, 0.0, 0.0]))
    >>> left = Coordsys(base, transforms.translation([0.0, 1.0, 0.0]))
    >>> right = Coordsys(base, transforms.translation([0.0, -1.0, 0.0]))
    >>> mapCS(left, right)([0.0, 0.0, 0.0])
    array([0., 2., 0.])
    """
    # No tuple and no Python method calls on this path: at small depths the
    # call overhead, not the walk, is the cost.
    # Plain handles without a call (as_end's own first case).
    cdef Coordsys src = <Coordsys>a if type(a) is Coordsys else as_end(a, b, "a")
    cdef Coordsys dst = <Coordsys>b if type(b) is Coordsys else as_end(b, a, "b")
    cdef CoordTf t = CoordTf.__new__(CoordTf)
    if stamp is None and src_stamp is None and fixed is None:
        coordsys_map(src, dst, POS_OFFSET_DEFAULT_HOP_LIMIT if hop_limit is _DEFAULT_HOP_LIMIT
                     else as_hop_limit(hop_limit), t.m)
    elif src_stamp is None and fixed is None:
        t._stamp = coordsys_map_at(src, dst, as_hop_limit(hop_limit), stamp, "mapCS", t.m)
        t._src_stamp = t._stamp
    else:
        _time_travel(t, src, dst, as_hop_limit(hop_limit), stamp, src_stamp, fixed, src._kind)
    t.set_ends(src, dst)
    return t


cdef int _time_travel(CoordTf t, Coordsys src, Coordsys dst, long limit, object stamp,
                      object src_stamp, object fixed, int kind) except -1:
    """tf2's advanced look-up: a -> fixed at src_stamp, then fixed -> b at stamp."""
    if stamp is None or src_stamp is None or fixed is None:
        raise TypeError("time travel takes stamp=, src_stamp= and fixed= together")
    cdef Coordsys f = as_coordsys(fixed, "fixed", kind)
    cdef double m1[16]
    cdef double m2[16]
    t._src_stamp = coordsys_map_at(src, f, limit, src_stamp, "mapCS", m1)
    t._stamp = coordsys_map_at(f, dst, limit, stamp, "mapCS", m2)
    tf_compose(t.m, m2, m1)
    return 0


cdef object _stamps_array(object stamps):
    """``stamps`` as a new C-contiguous 1-D float64 array of finite values.

    The dtype rule is the one of every array input (``traits.as_real_f64``):
    integers, float32 and float64; float16, long double, complex, bool,
    object, strings and datetimes raise ``TypeError``, as does a masked
    array (its mask would be dropped: a masked stamp is no time).  Not 1-D,
    NaN or inf raise ``ValueError``.
    """
    if isinstance(stamps, np.ma.MaskedArray):
        raise TypeError("stamps must be a plain array, got a masked array (its mask would "
                        "be ignored): pass stamps.compressed() or the stamps to use")
    arr = as_real_f64(stamps, "stamps")
    if arr.ndim != 1:
        raise ValueError(f"stamps must be a 1-D array of finite floats, got "
                         f"{arr.ndim}-D {arr.dtype}")
    if arr is stamps:
        arr = arr.copy()   # a copy of its own: read without the GIL
    if not np.isfinite(arr).all():
        raise ValueError("stamps must be finite (no NaN or inf)")
    return arr


cdef int series_plan(pos_series* s, const pos_node* src, const pos_node* dst, int kind,
                     const double* t, Py_ssize_t T, long hop_limit, Py_ssize_t* failed,
                     double* stamp) noexcept:
    """Plan a series (declared, with its contract, in _transform.pxd)."""
    cdef Py_ssize_t i, k, lo, hi, size
    cdef double tmin = 0.0, tmax = 0.0
    cdef double* p
    cdef pos_hop* hp
    s.hops = NULL
    s.na = s.nb = 0
    s.kind = kind
    s.store = NULL
    for k in range(T):
        if not isfinite(t[k]):
            failed[0] = k
            return POS_ERR_NONFINITE
        if k == 0 or t[k] < tmin:
            tmin = t[k]
        if k == 0 or t[k] > tmax:
            tmax = t[k]
    # NULL, 0: the hops are always a new array (or NULL for an empty path)
    cdef int rc = node_path(src, dst, hop_limit, NULL, 0, &s.hops,
                            &s.na, &s.nb)
    if rc != POS_OK:
        return rc
    # Check every hop covers [tmin, tmax] (so that the run cannot fail half
    # way), then copy what the walks read.
    size = 0
    for i in range(s.na + s.nb):
        hp = s.hops + i
        size += 16
        if hp.n == 0 or T == 0:
            continue
        if tmin < hp.oldest or tmax > hp.newest:
            failed[0] = i
            stamp[0] = tmin if tmin < hp.oldest else tmax
            return POS_ERR_EXTRAPOLATION
        lo = pos_stamps_upper(hp.stamps, hp.n, tmin) - 1
        hi = min(hp.n, pos_stamps_upper(hp.stamps, hp.n, tmax) + 1)
        size += (17 + POS_KEY_WIDTH) * (hi - lo)
    s.store = <double*>PyMem_RawMalloc(max(size, 1) * sizeof(double))
    if s.store == NULL:
        return POS_ERR_NOMEM
    p = s.store
    for i in range(s.na + s.nb):
        hp = s.hops + i
        memcpy(p, hp.local, 16 * sizeof(double))
        hp.local = p
        p += 16
        if hp.n == 0 or T == 0:
            hp.n = 0
            continue
        lo = pos_stamps_upper(hp.stamps, hp.n, tmin) - 1
        hi = min(hp.n, pos_stamps_upper(hp.stamps, hp.n, tmax) + 1)
        memcpy(p, hp.stamps + lo, (hi - lo) * sizeof(double))
        hp.stamps = p
        p += hi - lo
        memcpy(p, hp.tfs + 16 * lo, (hi - lo) * 16 * sizeof(double))
        hp.tfs = p
        p += 16 * (hi - lo)
        memcpy(p, hp.keys + POS_KEY_WIDTH * lo, (hi - lo) * POS_KEY_WIDTH * sizeof(double))
        hp.keys = p
        p += POS_KEY_WIDTH * (hi - lo)
        hp.n = hi - lo
        hp.cursor = 0
    return POS_OK


cdef int series_run(pos_series* s, const double* t, Py_ssize_t T, double* out,
                    Py_ssize_t* failed) noexcept nogil:
    """Run a planned series (declared, with its contract, in _transform.pxd):
    node_map_at at each stamp, POS_HOP_BLOCK stamps at a time, bit for bit."""
    cdef double ma[16 * POS_HOP_BLOCK]
    cdef double mb[16 * POS_HOP_BLOCK]
    cdef double scratch[16 * POS_HOP_BLOCK]
    cdef Py_ssize_t start, n, j, hop = 0, bad = 0
    cdef int simd = pos_simd_level()
    cdef int rc
    start = 0
    while start < T:
        n = min(POS_HOP_BLOCK, T - start)
        rc = pos_path_climb_block(s.hops, s.na, s.nb, t + start, n, s.kind, simd, ma, mb,
                                  scratch, &hop, &bad)
        if rc != POS_OK:
            failed[0] = start + bad
            return rc
        for j in range(n):
            if s.nb == 0:
                tf_copy(out + 16 * (start + j), ma + 16 * j)
                continue
            rc = tf_invert(mb + 16 * j, mb + 16 * j, s.kind)
            if rc != POS_OK:
                failed[0] = start + j
                return rc
            tf_compose(out + 16 * (start + j), mb + 16 * j, ma + 16 * j)
        start += n
    return POS_OK


cdef void series_free(pos_series* s) noexcept nogil:
    PyMem_RawFree(s.store)
    PyMem_RawFree(s.hops)
    s.store = NULL
    s.hops = NULL


# Hop evaluations (stamps times hops) per piece of a tf_series run: about
# 10 to 50 ms of work, after which the GIL is taken to check for signals
# (Ctrl-C), whatever the depth of the path.
cdef Py_ssize_t _SERIES_PIECE = 1 << 20


def tf_series(a, b, stamps, *, out=None, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT):
    """The transforms from ``a`` to ``b`` at each of ``stamps``, in one call.

    ``tf_series(a, b, ts)[k]`` is ``mapCS(a, b, stamp=ts[k]).tf``: each node
    on the path contributes its transform at that time, locks are not used.
    The samples of the path that the stamps need are copied under the GIL;
    the walks then run in C without it, in pieces of about 10 to 50 ms
    between which the call checks for signals: Ctrl-C (``KeyboardInterrupt``)
    stops it within a piece.  With ascending stamps each node's history is
    walked forward, not searched again.

    Parameters
    ----------
    a, b : Coordsys or WCS
        Source and destination; they must share traits.
    stamps : array_like, shape (T,)
        Finite times in float seconds, any order.
    out : ndarray, optional
        C-contiguous writeable float64 array of shape ``(T,) + tf_shape``.
    hop_limit : int, optional
        Hops allowed to each side of the path (keyword only; default
        ``ninpos.pos_offset_default_hop_limit``, ``ninpos.NO_HOP_LIMIT``
        for none).

    Returns
    -------
    ndarray
        ``(T,) + traits.tf_shape`` (``out`` if given).

    Raises
    ------
    ValueError
        ``stamps`` is not a 1-D array of finite numbers, or ``out`` has
        another shape or dtype, is read-only or not C-contiguous.
    TypeError
        ``stamps`` of a dtype transforms refuse (float16, longdouble,
        complex, object, ...) or a masked array, or ``out`` is not an
        ndarray.
    ExtrapolationError
        A stamp is outside the samples of a node on the path; nothing is
        written into ``out``.
    HopLimitExceededError
        A side of the path needs more than ``hop_limit`` hops.
    KeyboardInterrupt
        Ctrl-C (or another signal handler's exception) during the run: the
        tree is unchanged, but ``out``, if given, may be partly written.
    """
    cdef Coordsys src = as_end(a, b, "a")
    cdef Coordsys dst = as_end(b, a, "b")
    coordsys_check_kinds(src, dst)
    cdef int kind = src._kind
    cdef cnp.ndarray ts = _stamps_array(stamps)
    cdef Py_ssize_t T = ts.shape[0]
    cdef tuple shape = (T,) + coordsys_traits(src).tf_shape
    if out is not None:
        check_out_f64(out, shape, "out")
    cdef pos_node* pa = &src.node.c if src.node is not None else NULL
    cdef pos_node* pb = &dst.node.c if dst.node is not None else NULL
    cdef const double* t = <const double*>cnp.PyArray_DATA(ts)
    cdef pos_series plan
    cdef Py_ssize_t failed = 0, start, piece
    cdef double stamp = 0.0
    cdef double* dest
    cdef cnp.ndarray tmp = None
    cdef bint direct
    cdef long limit = as_hop_limit(hop_limit)
    cdef int rc = series_plan(&plan, pa, pb, kind, t, T, limit, &failed, &stamp)
    try:
        if rc == POS_ERR_EXTRAPOLATION:
            hop_extrapolation(src, dst, plan.na, failed, plan.hops, stamp, "tf_series")
        if rc == POS_ERR_NOMEM:
            raise MemoryError("tf_series")
        if rc != POS_OK:
            raise_status(rc, limit, "tf_series")
        # Straight into the result when it is 4x4 and cannot fail half way
        # (an interpolated Affine3 transform may be singular).
        direct = (kind == POS_RIGID3 or (kind == POS_AFFINE3 and out is None))
        if direct:
            if out is None:
                out = np.empty(shape, dtype=np.float64)
            dest = <double*>cnp.PyArray_DATA(<cnp.ndarray>out)
        else:
            tmp = np.empty((T, 16), dtype=np.float64)
            dest = <double*>cnp.PyArray_DATA(tmp)
        piece = max(POS_HOP_BLOCK, _SERIES_PIECE // max(1, plan.na + plan.nb))
        start = 0
        while start < T:
            with nogil:
                rc = series_run(&plan, t + start, min(piece, T - start), dest + 16 * start,
                                &failed)
            if rc != POS_OK:
                raise_status(rc, POS_OFFSET_DEFAULT_HOP_LIMIT, "tf_series")
            start += piece
            PyErr_CheckSignals()
    finally:
        series_free(&plan)
    if direct:
        return out
    return tfs_from_c(kind, dest, T, out)


cdef CoordTf coordtf_new(Coordsys src, Coordsys dst, const double* m):
    cdef CoordTf t = CoordTf.__new__(CoordTf)
    memcpy(t.m, m, 16 * sizeof(double))
    t.set_ends(src, dst)
    return t


@cython.freelist(8)
cdef class Mapping:
    """Base of ``CoordTf`` and ``Bridge``: a transform from ``src`` to ``dst``.

    Subclasses decide what "the transform" is through ``current()``: a
    snapshot returns it as computed, a bridge first brings it up to date.
    """

    def __cinit__(self):
        # ``__new__`` alone skips every constructor: that object is a valid
        # identity from the world to the world of Rigid3 (ends None, kind 0).
        # A new object's memory is zeroed (tp_alloc, and Cython's freelist),
        # so the diagonal is all that is left to write.
        self.m[0] = self.m[5] = self.m[10] = self.m[15] = 1.0

    cdef void set_ends(self, Coordsys src, Coordsys dst) noexcept:
        # Plain handles are made again at first use of ``src``/``dst``, which
        # most uses never ask for; a subclass handle is copied now, keeping
        # its type.
        self._src_node = src.node
        self._dst_node = dst.node
        self._kind = src._kind
        self._src = None if type(src) is Coordsys else src.linked_copy()
        self._dst = None if type(dst) is Coordsys else dst.linked_copy()

    cdef Coordsys src_handle(self):
        if self._src is None:
            self._src = coordsys_from_node(self._src_node, self._kind)
        return self._src

    cdef Coordsys dst_handle(self):
        if self._dst is None:
            self._dst = coordsys_from_node(self._dst_node, self._kind)
        return self._dst

    cdef const double* current(self) except NULL:
        return self.m

    # NumPy defers its operators to this class, so ``t @ ndarray`` and
    # ``ndarray @ t`` reach ``__matmul__``/``__rmatmul__`` below and raise a
    # message saying what to do; ``np.asarray(t)`` still gives the matrix.
    __array_ufunc__ = None

    def __matmul__(self, other):
        raise _matmul_error(other)

    def __rmatmul__(self, other):
        raise _matmul_error(other)

    @property
    def tf(self):
        """The transform, as the traits' ``tf_data_type`` (a new array)."""
        cdef const double* m = self.current()
        cdef Py_ssize_t dims[2]
        if self._kind == POS_RIGID3 or self._kind == POS_AFFINE3:
            # The 4x4 kinds (``Traits.tf_from_c``'s first case), without the
            # look-up and dispatch: at depth 1 this read is half of
            # ``mapCS(a, b).tf``.
            dims[0] = dims[1] = 4
            a = new_f64(2, dims)
            memcpy(cnp.PyArray_DATA(<cnp.ndarray>a), m, 16 * sizeof(double))
            return a
        return traits_of_kind(self._kind).tf_from_c(m, None)

    @property
    def src(self):
        """The source coordinate system (a linked copy)."""
        return self.src_handle()

    @property
    def dst(self):
        """The destination coordinate system (a linked copy)."""
        return self.dst_handle()

    @property
    def traits(self):
        return traits_of_kind(self._kind)

    def __array__(self, dtype=None, copy=None):
        a = self.tf
        return a if dtype is None else a.astype(dtype, copy=False)

    def _history_on_path(self):
        """A frame on the path from ``src`` to ``dst`` (each end up to their
        lowest common ancestor, locks ignored: the nodes a stamped walk reads)
        that holds samples, as its label (``'name'`` or ``<unnamed>``), or
        None when none does: a static path, whose transform is the same at
        every time.  What decides whether a present-time mapping may map a
        stamped value (``ninpos.values``)."""
        cdef pos_node* pa = &self._src_node.c if self._src_node is not None else NULL
        cdef pos_node* pb = &self._dst_node.c if self._dst_node is not None else NULL
        cdef pos_hop buf[32]
        cdef pos_hop* hops = buf
        cdef Py_ssize_t na = 0, nb = 0, i, found = -1
        cdef int rc = node_path(pa, pb, POS_NO_HOP_LIMIT, buf, 32, &hops, &na, &nb)
        if rc != POS_OK:
            raise_status(rc, POS_NO_HOP_LIMIT, "the path of a mapping")
        for i in range(na + nb):
            if hops[i].n > 0:
                found = i
                break
        if hops != buf:
            PyMem_RawFree(hops)
        if found < 0:
            return None
        cdef Node n = self._src_node if found < na else self._dst_node
        i = found if found < na else found - na
        while i > 0:          # hop i of node_path: i parents up from its end
            n = n.parent
            i -= 1
        return repr(n.name) if n.name is not None else "<unnamed>"

    def __call__(self, x, *, vector=False, out=None):
        """Map ``x`` from ``src`` to ``dst``.

        Parameters
        ----------
        x : array_like, CoordValue or CoordCloud
            A raw quantity of the traits' ``quantity_shape``, a raw ``(N, d)``
            array of them (float32 or float64, any strides; integers are
            converted to float64), or a ``CoordValue`` or ``CoordCloud`` in
            ``src`` (which carries its own kind).  A ``dask.array.Array`` of
            shape ``(N, d)`` (or a cloud holding one) maps lazily: see
            ``ninpos._dask``.
        vector : bool, optional
            For raw input: map free vectors (rotation only, no translation).
        out : ndarray, optional
            For arrays and clouds: an ``(N, d)`` writeable array of the input's
            dtype to write into (any strides); it may be the input array itself
            (in place).  A large cloud is mapped in chunks of ``2**20`` rows,
            checking for Ctrl-C between them: an interrupted map raises
            ``KeyboardInterrupt`` with ``out`` (or the input, in place) partly
            written; no tree is changed.

        Returns
        -------
        ndarray, CoordValue or CoordCloud
            Same kind as ``x``, expressed in ``dst``; an array result has the
            input's dtype.

        Raises
        ------
        ValueError
            ``x`` is a value or cloud in another coordinate system than
            ``src``, has the wrong shape, or ``out`` is unsuitable (read-only,
            wrong dtype or shape, overlapping the input without being it);
            ``x`` is a stamped value or cloud and the mapping is of another
            time, or of the present (a ``Bridge``, a ``CoordTf`` of stamp
            None) while a frame on the path holds samples: map it with
            ``x.to(dst)`` or ``mapCS(src, dst, stamp=x.stamp)``.  A static
            path maps a stamped value at any time, which keeps its stamp.
        TypeError
            ``x`` has an unsupported dtype, or ``vector=`` was given with a
            value or cloud.
        KeyboardInterrupt
            Ctrl-C during the map of a large cloud (see ``out``).
        """
        cdef const double* m = self.current()
        cdef Traits tr = traits_of_kind(self._kind)
        # A 2-D array (or a sequence of sequences) is a cloud; anything else is
        # one quantity (checked without converting it twice).  Values and
        # clouds map themselves through ``t`` (see ninpos.values): the core
        # knows only the name of that method.
        if isinstance(x, np.ndarray):
            if (<object>x).ndim == 2:
                return cloud_map(m, self._kind, cloud_input(x, tr.qdim, "x"), vector, out)
        elif isinstance(x, (list, tuple)):
            if len(x) > 0 and isinstance(x[0], (list, tuple, np.ndarray)):
                return cloud_map(m, self._kind, cloud_input(x, tr.qdim, "x"), vector, out)
        elif is_dask(x):
            # Lazily, block by block, through a snapshot taken now.
            return map_dask(coordtf_new(self.src_handle(), self.dst_handle(), m), x,
                            vector, out)
        else:
            mapped_by = getattr(x, "_mapped_by", None)
            if mapped_by is not None:
                return mapped_by(self, vector, out)
            if isinstance(x, Coordsys):
                raise TypeError("a transform maps quantities and values, not coordinate "
                                "systems")
        if out is not None:
            raise TypeError("out= applies to (N, d) arrays and clouds, not to a single "
                            "quantity")
        cdef double p[3]
        tr.q_to_c(x, p, "x")
        if vector:
            tf_apply_vector(p, m, p)
        else:
            tf_apply_point(p, m, p)
        return tr.q_from_c(p)


cdef class CoordTf(Mapping):
    """A snapshot of the transform from ``src`` to ``dst`` (see ``mapCS``).

    ``t(x)`` maps a raw quantity, a raw ``(N, d)`` array, or a ``CoordValue``
    or ``CoordCloud`` in ``src``, to ``dst``;
    ``t.inverse()`` maps back; ``t_bc @ t_ab`` composes.

    A ``CoordTf`` pickles to its matrix and two stand-ins for its ends, never
    their trees, so a snapshot of a 10,000-deep chain pickles to a few hundred
    bytes.  An unpickled ``CoordTf`` maps exactly as the original; its ends
    are detached stand-ins: each a new coordinate system directly under the
    world, at the end's world pose when pickled, with its name and traits
    (``WCS`` stays ``WCS``).  They belong to that transform alone, so two
    transforms unpickled together no longer compose by their ends (compose
    first, then pickle).  ``copy.deepcopy`` keeps the ends linked to the
    cloned trees instead.
    """

    def __init__(self, *args, **kwargs):
        raise TypeError("CoordTf is made by mapCS(a, b) or Bridge.snapshot()")

    @property
    def stamp(self):
        """The time of a stamped ``mapCS`` (the resolved number for
        ``"latest"``), None for a present-time snapshot.  After time travel,
        the time at ``dst``'s end."""
        return self._stamp

    @property
    def src_stamp(self):
        """The time at ``src``'s end: ``stamp``, except after time travel."""
        return self._src_stamp

    def inverse(self):
        """The transform from ``dst`` to ``src`` (the stamps swap ends)."""
        cdef double m[16]
        if tf_invert(m, self.m, self._kind) != POS_OK:
            raise ValueError("CoordTf.inverse: the transform is singular")
        cdef CoordTf r = coordtf_new(self.dst_handle(), self.src_handle(), m)
        r._stamp = self._src_stamp
        r._src_stamp = self._stamp
        return r

    def __matmul__(self, other):
        """``t_bc @ t_ab`` is the transform from a to c."""
        if not isinstance(other, CoordTf):
            raise _matmul_error(other)
        cdef CoordTf ab = <CoordTf>other
        if ab._dst_node is not self._src_node:
            raise ValueError(f"cannot compose: the right operand maps to {ab.dst_handle()!r}, "
                             f"the left one maps from {self.src_handle()!r}")
        check_same_traits(self._kind, ab._kind, "cannot compose")
        cdef double m[16]
        tf_compose(m, self.m, ab.m)
        cdef CoordTf r = coordtf_new(ab.src_handle(), self.dst_handle(), m)
        r._stamp = self._stamp
        r._src_stamp = ab._src_stamp
        return r

    def __rmatmul__(self, other):
        raise _matmul_error(other)

    def __reduce__(self):
        # The matrix, its stamps and two small stand-ins for the ends, never
        # their trees: see _restore_coordtf.
        return (_restore_coordtf, (self._kind, self.tf, _standin(self.src_handle()),
                                   _standin(self.dst_handle()), self._stamp, self._src_stamp))

    def __copy__(self):
        return self    # immutable

    def __deepcopy__(self, memo):
        # The ends' trees are cloned (memo-aware), as Coordsys deep copies are.
        cdef CoordTf t = coordtf_new(deepcopy(self.src_handle(), memo),
                                     deepcopy(self.dst_handle(), memo), self.m)
        t._stamp = self._stamp
        t._src_stamp = self._src_stamp
        return t

    def __repr__(self):
        at = "" if self._stamp is None else f" at {self._stamp!r}"
        return f"<CoordTf {self.src_handle()!r} -> {self.dst_handle()!r}{at}>"


def _standin(Coordsys cs):
    # An end as (name, world pose now), or None for the world.
    if cs.node is None:
        return None
    return (cs.name, cs.tf_to_WCS(hop_limit=POS_NO_HOP_LIMIT))


def _restore_coordtf(int kind, tf, src, dst, stamp, src_stamp):
    """Unpickle a snapshot: its matrix, its stamps, and detached ends.

    Each end comes back as a new coordinate system directly under the world,
    at the end's world pose when it was pickled, with its name and traits (the
    world stays the world).  Only the matrix maps: a worker mapping blocks
    needs nothing else, and the pickle stays a few hundred bytes however deep
    the trees.  The stand-ins belong to this transform alone.
    """
    if kind < 0 or kind > 3:
        raise ValueError("corrupt pickled ninpos CoordTf")
    cdef Traits tr = traits_of_kind(kind)
    ends = [Coordsys(WCS, e[1], traits=tr, name=e[0]) if e is not None
            else Coordsys(WCS, traits=tr) for e in (src, dst)]
    cdef double m[16]
    tr.tf_to_c(tf, m, "tf")
    cdef CoordTf t = coordtf_new(ends[0], ends[1], m)
    t._stamp = None if stamp is None else float(stamp)
    t._src_stamp = None if src_stamp is None else float(src_stamp)
    return t
