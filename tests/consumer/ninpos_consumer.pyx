# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""A downstream extension using ninpos's C API the way a user would.

Built by ``tests/test_cython_api.py`` in a temporary folder with
``include_path=[ninpos.get_include()]``; every function walks or maps inside
``with nogil:`` and returns plain Python data for comparison with the Python
API.
"""

from cython.parallel cimport prange
from libc.limits cimport LONG_MAX

from ninpos cimport capi

import numpy as np

cdef extern from *:
    """
    #ifdef _OPENMP
    #define CONSUMER_OPENMP 1
    #else
    #define CONSUMER_OPENMP 0
    #endif
    """
    const int CONSUMER_OPENMP

#: True when this module was compiled with OpenMP (prange runs in parallel).
HAVE_OPENMP = bool(CONSUMER_OPENMP)
CAPI_VERSION = capi.POS_CAPI_VERSION


cdef list _rows(const double* m):
    return [[m[4 * i + j] for j in range(4)] for i in range(4)]


cdef int _check(int rc, long hop_limit, const char* what) except -1:
    if rc != capi.POS_OK:
        capi.pos_raise_status(rc, hop_limit, what)
    return 0


def status_codes():
    """The status codes and kinds, as a dict (to compare with the documentation)."""
    return dict(POS_OK=capi.POS_OK, POS_ERR_HOP_LIMIT=capi.POS_ERR_HOP_LIMIT,
                POS_ERR_SINGULAR=capi.POS_ERR_SINGULAR, POS_ERR_NONFINITE=capi.POS_ERR_NONFINITE,
                POS_ERR_LAST_ROW=capi.POS_ERR_LAST_ROW,
                POS_ERR_NOT_ORTHONORMAL=capi.POS_ERR_NOT_ORTHONORMAL,
                POS_ERR_REFLECTION=capi.POS_ERR_REFLECTION,
                POS_ERR_NOT_PLANAR=capi.POS_ERR_NOT_PLANAR, POS_ERR_NOMEM=capi.POS_ERR_NOMEM,
                POS_ERR_KIND=capi.POS_ERR_KIND, POS_ERR_ARG=capi.POS_ERR_ARG,
                POS_RIGID3=capi.POS_RIGID3, POS_AFFINE3=capi.POS_AFFINE3,
                POS_OFFSET3=capi.POS_OFFSET3, POS_RIGID2=capi.POS_RIGID2)


def default_hop_limit():
    return capi.pos_default_hop_limit()


def is_null(cs):
    """True when ``cs`` has no node (a WCS handle)."""
    return capi.pos_coordsys_node(cs) == NULL


def walk(cs, long hop_limit=-1):
    """(status, 4x4 rows or None): ``pos_walk`` without the GIL."""
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    cdef double m[16]
    cdef int rc
    if hop_limit == -1:
        hop_limit = capi.pos_default_hop_limit()
    with nogil:
        rc = capi.pos_walk(n, hop_limit, m)
    return rc, (_rows(m) if rc == capi.POS_OK else None)


def walk_checked(cs, long hop_limit):
    """4x4 rows from ``pos_walk_checked`` (raises like ``tf_to_WCS``)."""
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    cdef double m[16]
    with nogil:
        capi.pos_walk_checked(n, hop_limit, m)
    return _rows(m)


def map_cs(a, b, long hop_limit=-1):
    """(status, 4x4 rows or None): ``pos_map`` from ``a`` to ``b`` without the GIL."""
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef double m[16]
    cdef int rc
    if hop_limit == -1:
        hop_limit = capi.pos_default_hop_limit()
    with nogil:
        rc = capi.pos_map(na, nb, hop_limit, m)
    return rc, (_rows(m) if rc == capi.POS_OK else None)


def map_checked(a, b, long hop_limit):
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef double m[16]
    with nogil:
        capi.pos_map_checked(na, nb, hop_limit, m)
    return _rows(m)


def map_points(a, b, pts, bint vector=False):
    """Map an (N, 3) C-contiguous float32 or float64 array from ``a`` to ``b``
    in place: the transform and the loop both without the GIL."""
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef double m[16]
    cdef int rc
    cdef double[:, ::1] d
    cdef float[:, ::1] f
    cdef long lim = capi.pos_default_hop_limit()
    if pts.dtype.itemsize == 8:
        d = pts
        with nogil:
            rc = capi.pos_map(na, nb, lim, m)
            if rc == capi.POS_OK:
                rc = capi.pos_map_points_d(&d[0, 0], &d[0, 0], d.shape[0], m, vector)
    else:
        f = pts
        with nogil:
            rc = capi.pos_map(na, nb, lim, m)
            if rc == capi.POS_OK:
                rc = capi.pos_map_points_f(&f[0, 0], &f[0, 0], f.shape[0], m, vector)
    _check(rc, lim, "map_points")
    return pts


def map_points_status(pts_in, pts_out, m, Py_ssize_t n, bint vector=False):
    """Raw ``pos_map_points_d`` on caller-given buffers and count (for bad-n tests)."""
    cdef const double[:, ::1] i = pts_in
    cdef double[:, ::1] o = pts_out
    cdef const double[:, ::1] mm = m
    with nogil:
        rc = capi.pos_map_points_d(&i[0, 0], &o[0, 0], n, &mm[0, 0], vector)
    return rc


def walk_prange(list handles, long hop_limit=-1):
    """Walk every handle from a ``prange`` loop (OpenMP threads, no GIL):
    (statuses (k,) int32, transforms (k, 4, 4) float64)."""
    cdef Py_ssize_t k = len(handles), i
    out_arr = np.zeros((k, 16))
    rc_arr = np.zeros(k, dtype=np.int32)
    ptr_arr = np.zeros(k, dtype=np.uintp)
    cdef double[:, ::1] out = out_arr
    cdef int[::1] rcs = rc_arr
    cdef size_t[::1] ptrs = ptr_arr
    if hop_limit == -1:
        hop_limit = capi.pos_default_hop_limit()
    # Node pointers in a C array: ``handles`` keeps the nodes alive meanwhile.
    for i in range(k):
        ptrs[i] = <size_t>capi.pos_coordsys_node(handles[i])
    for i in prange(k, nogil=True, schedule="static"):
        rcs[i] = capi.pos_walk(<capi.pos_node_t*>ptrs[i], hop_limit, &out[i, 0])
    return rc_arr, out_arr.reshape(k, 4, 4)


def walk_many(cs, long n_iter):
    """Repeat the walk of ``cs`` to the world ``n_iter`` times without the GIL
    and return the last result (4x4 rows): the timing hook of the benchmarks."""
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    cdef double m[16]
    cdef long _it
    cdef int rc = capi.POS_OK
    cdef long lim = LONG_MAX          # no limit: ninpos's POS_NO_HOP_LIMIT
    capi.pos_walk(n, lim, m)
    with nogil:
        for _it in range(n_iter):
            rc = capi.pos_walk(n, lim, m)
            if rc != capi.POS_OK:
                break
    _check(rc, lim, "walk_many")
    return _rows(m)


cdef inline void _plain_compose(double* out, const double* a, const double* b) noexcept nogil:
    # out = a @ b with the last row 0 0 0 1 (36 multiplies): a plain C loop.
    cdef double r[12]
    cdef double x, y, z
    cdef int i
    for i in range(3):
        x = a[4 * i]
        y = a[4 * i + 1]
        z = a[4 * i + 2]
        r[4 * i] = x * b[0] + y * b[4] + z * b[8]
        r[4 * i + 1] = x * b[1] + y * b[5] + z * b[9]
        r[4 * i + 2] = x * b[2] + y * b[6] + z * b[10]
        r[4 * i + 3] = x * b[3] + y * b[7] + z * b[11] + a[4 * i + 3]
    for i in range(12):
        out[i] = r[i]


def plain_chain_many(locals_, long n_iter):
    """Baseline for ``walk_many``: a plain C loop composing a C-contiguous
    (depth, 16) array of local transforms (leaf first) up to the root,
    ``n_iter`` times; the last result."""
    cdef const double[:, ::1] L = locals_
    cdef Py_ssize_t d = L.shape[0], h
    cdef const double* p = &L[0, 0]
    cdef double acc[16]
    cdef long _it
    cdef int j
    for j in range(16):
        acc[j] = p[j]
    with nogil:
        for _it in range(n_iter):
            for j in range(16):
                acc[j] = p[j]
            for h in range(1, d):
                _plain_compose(acc, p + 16 * h, acc)
    return _rows(acc)


def compose(a, b):
    cdef const double[:, ::1] A = a
    cdef const double[:, ::1] B = b
    cdef double m[16]
    with nogil:
        capi.pos_compose(m, &A[0, 0], &B[0, 0])
    return _rows(m)


def invert(a, int kind):
    cdef const double[:, ::1] A = a
    cdef double m[16]
    cdef int rc
    with nogil:
        rc = capi.pos_invert(m, &A[0, 0], kind)
    return rc, (_rows(m) if rc == capi.POS_OK else None)


def check(a, int kind):
    cdef const double[:, ::1] A = a
    with nogil:
        rc = capi.pos_check(&A[0, 0], kind)
    return rc


def get_local(cs):
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    cdef double m[16]
    with nogil:
        rc = capi.pos_get_local(n, m)
    return rc, (_rows(m) if rc == capi.POS_OK else None)


def set_local(cs, a):
    """``pos_set_local`` without the GIL: the status."""
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    cdef const double[:, ::1] A = a
    with nogil:
        rc = capi.pos_set_local(n, &A[0, 0])
    return rc


def lock(cs, long hop_limit):
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    with nogil:
        rc = capi.pos_lock(n, hop_limit)
    return rc


def unlock(cs):
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    with nogil:
        rc = capi.pos_unlock(n)
    return rc


def state(cs):
    """dict of the node's read-only state through the C API."""
    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)
    cdef capi.pos_node_t* p
    with nogil:
        p = capi.pos_parent(n)
    return dict(version=capi.pos_version(n), epoch=capi.pos_epoch(),
                depth=capi.pos_depth(n), kind=capi.pos_kind(n),
                locked=capi.pos_is_locked(n), coordsys_kind=capi.pos_coordsys_kind(cs),
                parent_is_null=p == NULL)


def parent_is(cs, parent):
    """True when the C parent of ``cs``'s node is ``parent``'s node."""
    return capi.pos_parent(capi.pos_coordsys_node(cs)) == capi.pos_coordsys_node(parent)


def raise_status(int status, long hop_limit=7):
    capi.pos_raise_status(status, hop_limit, "consumer")


def frames_poses(fr, Py_ssize_t n=-1):
    """``fr.poses()`` through the C API, inside ``with nogil`` (``n``: the
    count given; -1 asks the registry first); (status, poses or None)."""
    cdef capi.pos_frames_t* h = capi.pos_frames_handle(fr)
    cdef Py_ssize_t count
    with nogil:
        count = capi.pos_frames_count(h)
    if n < 0:
        n = count
    out = np.zeros((max(n, 0), 4, 4))
    cdef double[:, :, ::1] o = out
    cdef int rc
    with nogil:
        rc = capi.pos_frames_poses(h, &o[0, 0, 0] if n > 0 else NULL, n)
    return rc, (out if rc == capi.POS_OK else None)


def model_control_loop(model, q_rows):
    """A controller's loop without the GIL: for each row of ``q_rows``, set
    the joints from a ``double*`` and read every link's pose; returns
    (statuses, poses (B, n, 4, 4))."""
    cdef capi.pos_frames_t* h = capi.pos_frames_handle(model)
    cdef double[:, ::1] Q = np.ascontiguousarray(q_rows, dtype=np.float64)
    cdef Py_ssize_t B = Q.shape[0], nq = Q.shape[1], n, b
    with nogil:
        n = capi.pos_frames_count(h)
    out = np.zeros((B, n, 4, 4))
    status = np.zeros((B, 2), dtype=np.intc)
    cdef double[:, :, :, ::1] o = out
    cdef int[:, ::1] st = status
    with nogil:
        for b in range(B):
            st[b, 0] = capi.pos_model_set_q(h, &Q[b, 0] if nq > 0 else NULL, nq)
            st[b, 1] = capi.pos_frames_poses(h, &o[b, 0, 0, 0], n)
    return status, out


def model_jacobians(model, Py_ssize_t k, q_rows, int frame):
    """The Jacobian of frame ``k`` for each row of ``q_rows`` (None: one,
    of the present q), without the GIL; returns (statuses, (B, 6, nq)).
    The model has nq > 0 joint values."""
    cdef capi.pos_frames_t* h = capi.pos_frames_handle(model)
    cdef Py_ssize_t nq, b, B
    with nogil:
        nq = capi.pos_model_nq(h)
    cdef double[:, ::1] Q = np.ascontiguousarray(
        np.zeros((1, max(nq, 0))) if q_rows is None else q_rows, dtype=np.float64)
    B = Q.shape[0]
    out = np.full((B, 6, max(nq, 0)), -7.0)
    status = np.zeros(B, dtype=np.intc)
    cdef double[:, :, ::1] o = out
    cdef int[::1] st = status
    cdef bint present = q_rows is None
    cdef Py_ssize_t nqq = Q.shape[1]
    with nogil:
        for b in range(B):
            st[b] = capi.pos_model_jacobian(h, k, NULL if present else &Q[b, 0], nqq, frame,
                                            &o[b, 0, 0])
    return status, out


def jacobian_frames():
    return (capi.POS_JACOBIAN_WORLD, capi.POS_JACOBIAN_LOCAL, capi.POS_JACOBIAN_ALIGNED)


def model_nq(fr):
    cdef capi.pos_frames_t* h = capi.pos_frames_handle(fr)
    cdef Py_ssize_t nq
    with nogil:
        nq = capi.pos_model_nq(h)
    return nq


# -- stamped walks ----------------------------------------------------------------------

def extrapolation_code():
    return capi.POS_ERR_EXTRAPOLATION


def map_at(a, b, double t, long hop_limit=-1):
    """(status, 4x4 rows): ``pos_map_at`` without the GIL, into a buffer of 7s
    (so that an untouched buffer shows)."""
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef double m[16]
    cdef int rc, i
    for i in range(16):
        m[i] = 7.0
    if hop_limit == -1:
        hop_limit = capi.pos_default_hop_limit()
    with nogil:
        rc = capi.pos_map_at(na, nb, t, hop_limit, m)
    return rc, _rows(m)


def map_at_checked(a, b, double t):
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef double m[16]
    with nogil:
        capi.pos_map_at_checked(na, nb, t, capi.pos_default_hop_limit(), m)
    return _rows(m)


def tf_series(a, b, double[::1] stamps, double[:, :, ::1] out):
    """Status of ``pos_tf_series`` from ``a`` to ``b`` into ``out`` ((T, 4, 4)),
    called without the GIL."""
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef Py_ssize_t T = stamps.shape[0]
    cdef int rc
    if out.shape[0] < T or out.shape[1] != 4 or out.shape[2] != 4:
        raise ValueError("out must be (T, 4, 4)")
    with nogil:
        rc = capi.pos_tf_series(na, nb, &stamps[0] if T else NULL, T,
                                &out[0, 0, 0] if T else NULL)
    return rc


def tf_series_raw(a, b, Py_ssize_t T):
    """Status of ``pos_tf_series`` with NULL stamps and out (argument checks)."""
    cdef capi.pos_node_t* na = capi.pos_coordsys_node(a)
    cdef capi.pos_node_t* nb = capi.pos_coordsys_node(b)
    cdef int rc
    with nogil:
        rc = capi.pos_tf_series(na, nb, NULL, T, NULL)
    return rc
